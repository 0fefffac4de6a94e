"""``wired run SPEC``: the reconciliation daemon, assembled in ``run_daemon`` top to bottom.

``run_daemon`` is the composition root: settings, registry, logger, the informer, the
controller and its queue, the publisher, the daemon, the HTTP port and, with ``--ha-etcd``,
the coordinator, each built once here and passed down. The daemon runs until SIGTERM or
SIGINT (a second one forces); SIGHUP reloads the spec. A start-up mistake (a spec that
cannot be read, a port in use, a bad option) is one line on stderr and exit 1.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import socket
import ssl
import sys
import time
import urllib.parse
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from prometheus_client import CollectorRegistry, disable_created_metrics

from wired import __version__
from wired.commands.arguments import DEFAULT_PORT, command_parser
from wired.commands.connections import connection_settings, identities_of
from wired.controller.cache import CellCache
from wired.controller.daemon import Daemon, DaemonSettings
from wired.controller.locator import Locator
from wired.controller.memory import MemoryStore
from wired.controller.publisher import StatusPublisher, View
from wired.controller.reconciler import Memory
from wired.controller.report import Reporter
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.controller.throttle import Throttle
from wired.controller.workers import Controller
from wired.controller.workqueue import WorkQueue
from wired.ha.coordinator import Coordinator
from wired.ha.elector import HaSettings, Leadership
from wired.ha.etcd import tls_context
from wired.ha.holds import SharedRetryBook
from wired.ha.memory import EtcdMemory
from wired.ha.spec import SharedSpec
from wired.model.addressing import normalise_endpoint
from wired.model.cell import Server as CellServer
from wired.model.plan import DriftKind, Plan
from wired.observability.events import EventLog
from wired.observability.guard import BadHost, allowed_host
from wired.observability.http import CannotListen, ControlServer
from wired.observability.logging import configure_logging, get_logger
from wired.observability.metrics import Metrics
from wired.observability.sdnotify import Notifier
from wired.opcua.actuator import Actuator
from wired.opcua.informer import Informer, Scanned
from wired.opcua.lds import ask_all as ask_discovery_servers
from wired.spec import SpecRejected, load_spec, parse_duration
from wired.spec.placement import Placement
from wired.spec.schema import WiringSpec
from wired.web import (
    LAYOUTS_FILE,
    CellSource,
    EditSetupError,
    LatestPlan,
    LayoutFile,
    LayoutStore,
    RecentEvents,
    edit_policy,
    page_link,
    page_routes,
)

EXIT_OK, EXIT_ERROR = 0, 1
STATE_DIR_ENV = "WIRED_STATE_DIR"
ALLOWED_HOSTS_ENV = "WIRED_ALLOWED_HOSTS"
HA_ETCD_ENV = "WIRED_HA_ETCD"
HA_ID_ENV = "WIRED_HA_ID"
HA_LEASE_ENV = "WIRED_HA_LEASE"
HA_TLS_ENV = {
    "ca": "WIRED_HA_ETCD_CA",
    "cert": "WIRED_HA_ETCD_CERT",
    "key": "WIRED_HA_ETCD_KEY",
}
"""The files of TLS to etcd, by option (``--ha-etcd-ca`` and so on)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``wired run``."""
    parser.add_argument("spec", type=Path)
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address of /metrics, /status, /healthz (default: %(default)s)",
    )
    parser.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help="port of /metrics, /status, /healthz; 0: one the OS picks (default: %(default)s)",
    )
    parser.add_argument(
        "--allowed-host",
        dest="allowed_hosts",
        action="append",
        default=None,
        metavar="NAME[:PORT]",
        help="a name people and proxies reach the page and API by (repeatable; without a port,"
        " any); other names are refused (default: "
        f"${ALLOWED_HOSTS_ENV}, comma-separated, else the listen address and, on loopback,"
        " localhost, 127.0.0.1 and [::1])",
    )
    parser.add_argument("--dry-run", action="store_true", help="observe and report; call nothing")
    parser.add_argument(
        "--log-format",
        choices=["json", "console"],
        default=None,
        help="json for machines, console for people (default: console if stderr is a terminal)",
    )
    parser.add_argument(
        "--log-level",
        default="info",
        help="debug, info, warning or error (default: %(default)s)",
    )
    parser.add_argument(
        "--no-events",
        action="store_true",
        help="do not subscribe to model-change events; see changes at resync only",
    )
    parser.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        help="keep what down servers had when last seen here, across restarts "
        f"(default: ${STATE_DIR_ENV}, else not kept)",
    )
    parser.add_argument(
        "--allow-edit",
        action="store_true",
        help="let the page at / write the spec file (wiring by pick; default: off)",
    )
    parser.add_argument(
        "--edit-token-file",
        type=Path,
        default=None,
        help="file with the bearer token page edits must carry; required with --allow-edit"
        " when --host is not loopback (default: on loopback, a token made at start and"
        " printed once in the page's link)",
    )

    parser.add_argument(
        "--ha-etcd",
        default=None,
        metavar="URL[,URL...]",
        help="active/standby: campaign for leadership on these etcd members; only the leader "
        f"calls (default: ${HA_ETCD_ENV}, else alone, no etcd)",
    )
    parser.add_argument(
        "--ha-id",
        default=None,
        help=f"this member's name among the daemons (default: ${HA_ID_ENV}, else the host name)",
    )
    parser.add_argument(
        "--ha-lease",
        default=None,
        help=f"the leader's lease, e.g. 5s (default: ${HA_LEASE_ENV}, else 5s)",
    )
    parser.add_argument(
        "--ha-etcd-ca",
        type=Path,
        default=None,
        metavar="FILE",
        help="the CA of the etcd members' certificates, for https:// endpoints "
        f"(default: ${HA_TLS_ENV['ca']}, else the system's CA store)",
    )
    parser.add_argument(
        "--ha-etcd-cert",
        type=Path,
        default=None,
        metavar="FILE",
        help="this member's client certificate for etcd's --client-cert-auth "
        f"(default: ${HA_TLS_ENV['cert']}, else none); needs --ha-etcd-key",
    )
    parser.add_argument(
        "--ha-etcd-key",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"the private key of --ha-etcd-cert (default: ${HA_TLS_ENV['key']}, else none)",
    )


def main(argv: Sequence[str]) -> int:
    """Run ``wired run`` with ``argv`` (without the command name); the exit code."""
    args = command_parser("run", add_arguments).parse_args(argv)
    options = RunOptions(
        spec_path=args.spec,
        host=args.host,
        port=args.port,
        dry_run=args.dry_run,
        log_format=args.log_format,
        log_level=args.log_level,
        subscribe=not args.no_events,
        state_dir=args.state_dir or _env_path(STATE_DIR_ENV),
        allow_edit=args.allow_edit,
        edit_token_file=args.edit_token_file,
        allowed_hosts=allowed_hosts(args.allowed_hosts),
        ha=ha_settings(
            args.ha_etcd,
            args.ha_id,
            args.ha_lease,
            tls={"ca": args.ha_etcd_ca, "cert": args.ha_etcd_cert, "key": args.ha_etcd_key},
        ),
    )
    return asyncio.run(run_daemon(options))


@dataclass(frozen=True, slots=True)
class RunOptions:
    """``wired run`` options."""

    spec_path: Path
    host: str = "127.0.0.1"
    port: int = 9464
    dry_run: bool = False
    log_format: str | None = None
    log_level: str = "info"
    subscribe: bool = True
    """Subscribe to the servers' model-change events; without, changes are seen at resync."""
    state_dir: Path | None = None
    """Where what down servers had when last seen outlives a restart (None: not kept)."""
    allow_edit: bool = False
    """The page may write the spec file (wiring by pick); off by default."""
    edit_token_file: Path | None = None
    """A file holding the bearer token edits must carry (required off loopback; without,
    the daemon makes one at start and prints the page's link with it)."""
    allowed_hosts: tuple[str, ...] = ()
    """Names the page and API answer to beyond the listen address (``--allowed-host``)."""
    ha: HaSettings | None = None
    """Active/standby on etcd (``--ha-etcd``): only the leader calls (None: alone, no etcd)."""


async def run_daemon(options: RunOptions) -> int:
    """``wired run``: the daemon, until SIGTERM or SIGINT (a second one forces).

    1, with one line on stderr, when the spec file cannot be read or the port cannot be
    bound: a start-up mistake is said, not logged as a traceback. (A spec that can be read
    but does not validate is reported and waited on: it can be fixed while the daemon runs.)
    """
    unreadable = _unreadable(options.spec_path)
    if unreadable is not None:
        print(f"wired run: {unreadable}", file=sys.stderr)
        return EXIT_ERROR
    try:
        policy = edit_policy(
            host=options.host, allow_edit=options.allow_edit, token_file=options.edit_token_file
        )
    except EditSetupError as exc:
        print(f"wired run: {exc}", file=sys.stderr)
        return EXIT_ERROR
    configure_logging(
        json={"json": True, "console": False}.get(options.log_format or ""), level=options.log_level
    )
    log = get_logger("wired")
    # *_created series double every counter's series for no use in dashboards.
    disable_created_metrics()  # type: ignore[no-untyped-call]
    registry = CollectorRegistry()
    metrics = Metrics(
        registry=registry, drift_kinds=[str(k) for k in DriftKind], version=__version__
    )
    recent = RecentEvents()  # the page's list of events: what the EventLog writes
    events = EventLog(log=recent.wrap(log))
    initial = _initial_spec(options.spec_path)
    status = StatusBook(name=initial.metadata.name if initial else "unknown")
    reporter = Reporter(metrics=metrics, events=events, status=status)
    in_force = SpecInForce(initial, fallback=status.name)
    # Servers see who is connected: "wired box-a" when one of several, else "wired <host>".
    member = options.ha.member if options.ha is not None else socket.gethostname()
    memory: Memory | None = None
    if options.state_dir is not None:
        memory = MemoryStore(options.state_dir, spec=in_force.name, log=log)
    # Alone, the retry book lives in this process; with others, in etcd as well.
    retries = RetryBook(clock=time.monotonic)
    coordinator = None
    share: SharedSpec | None = None
    if options.ha is not None:
        retries = shared = SharedRetryBook(clock=time.monotonic)
        coordinator = Coordinator(
            settings=options.ha, spec=in_force.name, registry=registry, log=log
        )
        memory = EtcdMemory(elector=coordinator.elector, spec=in_force.name, log=log, queue=shared)
        share = SharedSpec(elector=coordinator.elector, spec=in_force.name, log=log, events=events)
        coordinator.share(share)
    # With others, the leader looks at its lease once more right before each call leaves.
    actuator = Actuator(fence=coordinator.fence if coordinator is not None else None)
    informer = Informer(
        subscribe=options.subscribe, client_name=f"wired {member}", actuator=actuator
    )
    cache = CellCache()
    controller = Controller(
        cache=cache,
        effector=informer,
        retries=retries,
        queue=WorkQueue(clock=time.monotonic, observer=reporter),
        throttle=Throttle(clock=time.monotonic),
        gate=coordinator.gate if coordinator is not None else None,
        dry_run=options.dry_run,
        on_step=reporter.step,
        on_plan=lambda reconcile_id, the_plan, component: reporter.planned(
            reconcile_id, the_plan, within=component
        ),
        on_key=lambda result: reporter.key_done(
            result=result.result, duration=result.duration, failed=result.result != "success"
        ),
        on_server=lambda name, server: reporter.server_changed(name, server, cache.desired),
    )
    latest = LatestPlan()

    def planned(reconcile_id: str, the_plan: Plan) -> None:
        reporter.planned(reconcile_id, the_plan)
        latest.planned(reconcile_id, the_plan)  # the page shows the drift of the cell

    def viewed(view: View) -> None:
        assert cache.desired is not None, "no view is made without a spec"
        reporter.pass_done(
            view.report,
            cache.desired,
            generation=controller.generation,
            trigger="view",
            working=view.working,
        )

    locator = Locator(ask=ask_discovery_servers)
    publisher = StatusPublisher(
        cache=cache, controller=controller, on_view=viewed, on_plan=planned, memory=memory
    )
    daemon = Daemon(
        settings=DaemonSettings(spec_path=options.spec_path, dry_run=options.dry_run),
        informer=informer,
        controller=controller,
        publisher=publisher,
        reporter=reporter,
        notifier=Notifier.from_environment(),
        follow=lambda placement: in_force.follow(placement, informer),
        memory=memory,
        share=share,
        locator=locator,
    )
    # The parts that answer each other, joined now that each exists.
    controller.on_change = publisher.poke
    locator.on_change = daemon.relocated

    def observed(name: str, server: CellServer, scanned: Scanned) -> None:
        if scanned.requests:
            reporter.scanned(name, scanned.requests, cause=scanned.cause)
        controller.server_changed(name, server)
        placement = daemon.placement
        if not server.reachable and placement is not None and name in placement.located:
            locator.ask_soon()  # it may have come back elsewhere: ask the discovery servers

    informer.on_server = observed
    if coordinator is not None:
        coordinator.on_change = lambda state: leadership(state, events=events, daemon=daemon)
    metrics.longest_running.set_function(controller.queue.longest_running)
    metrics.queue_depth.set_function(lambda: len(controller.queue))
    metrics.queue_delayed.set_function(controller.queue.delayed)
    metrics.unfinished_work.set_function(controller.queue.unfinished_work)
    layouts, layout_file = LayoutStore(), None
    if options.state_dir is not None:  # the pages' layouts outlive a restart
        layout_file = LayoutFile(options.state_dir / LAYOUTS_FILE, log=log)
        # up to 256 layouts, each checked again: off the loop, as the spec is read
        await asyncio.to_thread(layout_file.load_into, layouts)
    control = ControlServer(
        registry=registry,
        health=daemon.healthy,
        ready=daemon.ready,
        status=lambda: _with_leadership(
            {**status.document(), "events": events.summary()}, coordinator
        ),
        host=options.host,
        port=options.port,
        log=log,
        allowed_hosts=options.allowed_hosts,
        routes=page_routes(
            source=CellSource(
                status=lambda: _with_leadership(status.document(), coordinator),
                report=lambda: daemon.last_report,
                desired=lambda: daemon.desired,
                loaded=lambda: daemon.loaded,
                generation=lambda: daemon.generation,
                recent=recent,
                latest=latest,
            ),
            policy=policy,
            spec_path=options.spec_path,
            emit=events.emit,
            layouts=layouts,
            layout_file=layout_file,
        ),
    )
    try:
        await control.start()
    except CannotListen as exc:
        print(f"wired run: {exc} (another wired run? choose one with --port)", file=sys.stderr)
        return EXIT_ERROR
    events.emit(
        "daemon.started",
        key="daemon",
        version=__version__,
        port=control.port,
        spec=str(options.spec_path),
        page=f"http://{options.host}:{control.port}/",
        edit="allowed" if policy.allowed else "off",
    )
    if policy.generated:  # said once, on stderr only: never an event (the page lists those)
        link = page_link(host=options.host, port=control.port, policy=policy)
        print(f"The page, with the token its edits need: {link}", file=sys.stderr, flush=True)
    loop = asyncio.get_running_loop()
    signals = {"count": 0}

    def stop() -> None:
        signals["count"] += 1
        if signals["count"] > 1:
            log.warning("second signal: exiting now")
            sys.exit(130)
        daemon.request_stop()

    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop)
    loop.add_signal_handler(signal.SIGHUP, daemon.request_reload)
    try:
        async with asyncio.TaskGroup() as group:
            if coordinator is not None:
                group.create_task(coordinator.run())
            try:
                await daemon.run()
            finally:
                if coordinator is not None:
                    coordinator.stop()  # resign: a standby takes over at once
    finally:
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            loop.remove_signal_handler(sig)
        await control.stop()
        events.emit("daemon.stopped", key="daemon")
    return EXIT_OK


def _with_leadership(document: dict[str, Any], coordinator: Coordinator | None) -> dict[str, Any]:
    """The status document, with the leadership when the daemon is one of several."""
    return coordinator.status(document) if coordinator is not None else document


def _unreadable(path: Path) -> str | None:
    """Why the spec file cannot be read (missing, a folder, no permission); None if it can."""
    try:
        with path.open("rb"):
            return None
    except OSError as exc:
        return f"cannot read the spec {path}: {exc.strerror or exc}"


class SpecInForce:
    """The spec the daemon follows now: its name (the memory's file and etcd key are named
    after it) and the connection settings the informer uses."""

    def __init__(self, initial: WiringSpec | None, *, fallback: str) -> None:
        self.spec = initial
        self.fallback = fallback

    def name(self) -> str:
        """``metadata.name`` of the spec in force (the first readable one until then)."""
        return self.spec.metadata.name if self.spec is not None else self.fallback

    def follow(self, placement: Placement, informer: Informer) -> None:
        """``placement`` is in force: the informer governs its servers that are at an
        endpoint (given, or found through discovery), with their settings."""
        self.spec = placement.spec
        servers = placement.reachable
        informer.follow(
            {name: normalise_endpoint(s.located) for name, s in servers.items()},
            settings={name: connection_settings(s) for name, s in servers.items()},
            timeouts={name: parse_duration(s.timeout) for name, s in servers.items()},
            identities={n: u for n, u in identities_of(placement.spec).items() if n in servers},
        )


def leadership(state: Leadership, *, events: EventLog, daemon: Daemon) -> None:
    """A change of leadership: an event; a new leader takes the saved memory and looks at
    every key."""
    events.emit(
        "ha.leadership",
        key="ha",
        leading=state.leading,
        leader=state.leader,
        reason=state.reason,
        etcd_up=state.coordination_up,
    )
    if state.leading:
        daemon.take_lead()


def _initial_spec(path: Path) -> WiringSpec | None:
    with contextlib.suppress(SpecRejected):
        return load_spec(path).spec
    return None


def allowed_hosts(
    given: Sequence[str] | None, *, environ: Mapping[str, str] = os.environ
) -> tuple[str, ...]:
    """The ``--allowed-host`` names, else ``$WIRED_ALLOWED_HOSTS`` (comma-separated); one that
    is not ``NAME`` or ``NAME:PORT`` exits with one line naming the option."""
    names = list(given or [])
    if not names:
        names = [n.strip() for n in environ.get(ALLOWED_HOSTS_ENV, "").split(",") if n.strip()]
    for name in names:
        try:
            allowed_host(name)
        except BadHost as exc:
            raise SystemExit(f"wired run: --allowed-host: {exc}") from None
    return tuple(names)


def ha_settings(
    etcd: str | None,
    member: str | None,
    lease: str | None,
    *,
    tls: Mapping[str, Path | None] | None = None,
    environ: Mapping[str, str] = os.environ,
) -> HaSettings | None:
    """The ``--ha-*`` options, each falling back to its environment variable; None (no
    coordination) when no etcd endpoint is given. ``tls``: ``--ha-etcd-ca``, ``-cert`` and
    ``-key`` by ``HA_TLS_ENV``'s keys. A bad value exits with one line naming the option."""
    urls = [u.strip() for u in (etcd or environ.get(HA_ETCD_ENV, "")).split(",") if u.strip()]
    if not urls:
        return None
    for url in urls:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.hostname or parts.port is None:
            raise SystemExit(
                f"wired run: --ha-etcd: {url!r} is not an etcd client URL"
                " (http://host:2379 or https://host:2379)"
            )
    files = {
        option: (tls or {}).get(option) or _env_path(variable, environ)
        for option, variable in HA_TLS_ENV.items()
    }
    _check_tls(files)

    name = member or environ.get(HA_ID_ENV, "") or socket.gethostname()
    try:
        seconds = parse_duration(lease or environ.get(HA_LEASE_ENV, "") or "5s")
    except ValueError as exc:
        raise SystemExit(f"wired run: --ha-lease: {exc}") from None
    if seconds < 2:
        raise SystemExit("wired run: --ha-lease must be at least 2s (etcd's shortest lease)")
    return HaSettings(
        endpoints=tuple(urls),
        member=name,
        lease=seconds,
        ca_file=files["ca"],
        cert_file=files["cert"],
        key_file=files["key"],
    )


def _check_tls(files: Mapping[str, Path | None]) -> None:
    """Exit with one line when the TLS files to etcd cannot make a client's TLS settings."""
    if not any(files.values()):
        return
    try:
        tls_context(ca_file=files["ca"], cert_file=files["cert"], key_file=files["key"])
    except ValueError:
        given, missing = ("cert", "key") if files["cert"] else ("key", "cert")
        raise SystemExit(f"wired run: --ha-etcd-{given} needs --ha-etcd-{missing}") from None
    except (OSError, ssl.SSLError) as exc:
        named = ", ".join(f"--ha-etcd-{o} {p}" for o, p in files.items() if p is not None)
        raise SystemExit(f"wired run: TLS to etcd ({named}): {exc}") from None


def _env_path(name: str, environ: Mapping[str, str] = os.environ) -> Path | None:
    """The path in environment variable ``name``; None when unset or empty."""
    value = environ.get(name, "")
    return Path(value) if value else None
