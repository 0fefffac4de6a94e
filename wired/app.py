"""Wiring-up: build settings, registry, logger, sessions and controller, and run a command.

Every command of the CLI is one function here taking plain values, so the parsing in
``wired.cli`` is tested on its own and these can be called from Python. Nothing below
this module builds its own collaborators: they are passed down explicitly.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import socket
import sys
import time
import urllib.request
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from prometheus_client import CollectorRegistry, disable_created_metrics

from wired import __version__
from wired.controller.cache import CellCache
from wired.controller.daemon import Daemon, DaemonSettings
from wired.controller.memory import MemoryStore
from wired.controller.publisher import StatusPublisher, View
from wired.controller.reconciler import Memory, Reconciler, Step
from wired.controller.report import Reporter
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.controller.throttle import Throttle
from wired.controller.workers import Controller
from wired.controller.workqueue import WorkQueue
from wired.ha.coordinator import Coordinator
from wired.ha.elector import HaSettings, Leadership
from wired.ha.etcd import EtcdUnavailable
from wired.ha.holds import SharedRetryBook
from wired.ha.memory import EtcdMemory
from wired.ha.spec import SharedSpec, compare_with_cell
from wired.model.actual import actual_from_cell
from wired.model.addressing import normalise_endpoint
from wired.model.advice import advise
from wired.model.cell import Cell
from wired.model.cell import Server as CellServer
from wired.model.desired import Desired
from wired.model.plan import DriftKind, Plan, plan
from wired.model.verdict import judge
from wired.observability.events import EventLog
from wired.observability.http import CannotListen, ControlServer
from wired.observability.logging import configure_logging, get_logger
from wired.observability.metrics import Metrics
from wired.observability.sdnotify import Notifier
from wired.opcua.actuator import Actuator
from wired.opcua.discovery import Discoverer
from wired.opcua.edges import OpcuaEdges
from wired.opcua.informer import Informer
from wired.opcua.pool import SessionPool
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions
from wired.render.plan_text import Silent, plan_json, plan_text
from wired.render.status_text import no_daemon, status_text
from wired.spec import LoadedSpec, SpecRejected, load_spec, parse_duration
from wired.spec.desired import desired_from_loaded
from wired.spec.schema import Server, WiringSpec
from wired.web import (
    CellSource,
    EditSetupError,
    LatestPlan,
    RecentEvents,
    edit_policy,
    page_link,
    page_routes,
)

EXIT_OK, EXIT_ERROR, EXIT_CHANGES = 0, 1, 2

ASYNCUA_POLICY = {
    "Basic256Sha256": "Basic256Sha256",
    "Aes128_Sha256_RsaOaep": "Aes128Sha256RsaOaep",
    "Aes256_Sha256_RsaPss": "Aes256Sha256RsaPss",
}
"""The spec's policy names (the OPC UA specification's) to asyncua's security-string names."""


def connection_settings(server: Server) -> ConnectionSettings:
    """The session settings of one spec server (secrets stay references)."""
    security = server.security
    credentials = server.credentials
    password_ref = None
    if credentials is not None:
        if credentials.password_file is not None:
            password_ref = f"file:{credentials.password_file}"
        elif credentials.password_env is not None:
            password_ref = f"env:{credentials.password_env}"
    return ConnectionSettings(
        security=None
        if security.policy == "None"
        else f"{ASYNCUA_POLICY[security.policy]},{security.mode}",
        certificate=Path(security.certificate) if security.certificate else None,
        private_key=Path(security.private_key) if security.private_key else None,
        server_certificate=Path(security.server_certificate)
        if security.server_certificate
        else None,
        trust_list=Path(security.trust_list) if security.trust_list else None,
        username=credentials.username if credentials else None,
        password_ref=password_ref,
    )


def settings_by_endpoint(spec: WiringSpec) -> dict[str, ConnectionSettings]:
    """Connection settings keyed by endpoint, for discovery."""
    return {s.endpoint: connection_settings(s) for s in spec.servers.values()}


def spec_endpoints(path: str) -> list[str]:
    """The endpoints a spec lists (for ``wired discover --spec``); SpecRejected if invalid."""
    return [server.endpoint for server in load_spec(Path(path)).spec.servers.values()]


def spec_settings(path: str) -> dict[str, ConnectionSettings]:
    """Each listed endpoint's session settings (for ``wired discover --spec``)."""
    return settings_by_endpoint(load_spec(Path(path)).spec)


def spec_document(path: str) -> WiringSpec:
    """The spec itself (for ``wired discover --spec``: its names and compatibility)."""
    return load_spec(Path(path)).spec


# --------------------------------------------------------------------------- validate


def validate(path: Path, *, out: TextIO | None = None) -> int:
    """``wired validate``: 0 when the spec is valid, 1 with its errors."""
    out = out or sys.stdout
    try:
        loaded = load_spec(path)
    except SpecRejected as rejection:
        print(rejection, file=out)
        return EXIT_ERROR
    spec = loaded.spec
    print(f"{path}: valid ({len(spec.servers)} servers, {len(spec.wires)} wires)", file=out)
    return EXIT_OK


# --------------------------------------------------------------------------- plan / apply


@dataclass(frozen=True, slots=True)
class Target:
    """A loaded spec in the terms the commands need."""

    loaded: LoadedSpec
    desired: Desired

    @property
    def name(self) -> str:
        return self.loaded.spec.metadata.name


def _target(path: Path, out: TextIO) -> Target | None:
    try:
        loaded = load_spec(path)
    except SpecRejected as rejection:
        print(rejection, file=out)
        return None
    return Target(loaded, desired_from_loaded(loaded))


def _discoverer(spec: WiringSpec) -> Discoverer:
    timeout = max(parse_duration(s.timeout) for s in spec.servers.values())
    identities = identities_of(spec)
    return Discoverer(
        options=DiscoveryOptions(timeout=timeout),
        settings=settings_by_endpoint(spec),
        identities={spec.servers[name].endpoint: uri for name, uri in identities.items()},
    )


def identities_of(spec: WiringSpec) -> dict[str, str]:
    """The ApplicationUri each server of the spec must state, where the spec pins one."""
    return {name: s.application_uri for name, s in spec.servers.items() if s.application_uri}


def silent_servers(cell: Cell, desired: Desired) -> list[Silent]:
    """The spec's servers, not suspended, that did not answer, with discovery's cause."""
    silent = []
    seen = set()
    for server in cell.servers:
        name = desired.server_of(normalise_endpoint(server.endpoint))
        if name is None or server.reachable or name in desired.suspended_servers:
            continue
        seen.add(name)
        silent.append(Silent(name, server.endpoint, server.error or "did not answer"))
    for name, endpoint in desired.endpoints.items():
        if name in seen or name in desired.suspended_servers:
            continue
        if not any(normalise_endpoint(s.endpoint) == endpoint for s in cell.servers):
            silent.append(Silent(name, endpoint, "not discovered"))
    return sorted(silent, key=lambda s: s.name)


async def plan_once(
    path: Path,
    *,
    as_json: bool = False,
    detailed_exitcode: bool = False,
    cell_spec_from: tuple[str, ...] = (),
    out: TextIO | None = None,
) -> int:
    """``wired plan``: discover, plan, print the verdict.

    Exit 0 when the cell matches (without ``--detailed-exitcode``: when nothing blocks),
    2 with ``--detailed-exitcode`` when the calls would make it match, 1 when some drift no
    call repairs, a name of the spec does not resolve, or a server does not answer.
    ``cell_spec_from``: etcd endpoints (``--ha-etcd``): the file is first compared with the
    cell's spec there (what active/standby members follow), and the difference shown.
    """
    out = out or sys.stdout
    target = _target(path, out)
    if target is None:
        return EXIT_ERROR
    if cell_spec_from:
        try:
            compared = await compare_with_cell(
                cell_spec_from, name=target.loaded.spec.metadata.name, loaded=target.loaded
            )
        except EtcdUnavailable as exc:
            print(f"wired plan: etcd does not answer: {exc}", file=out)
            return EXIT_ERROR
        print(compared, file=out if not as_json else sys.stderr)
    cell = await _discoverer(target.loaded.spec).discover(list(target.desired.endpoints.values()))
    actual = actual_from_cell(cell, target.desired)
    the_plan = plan(target.desired, actual)
    verdict = judge(target.desired, actual, the_plan)
    silent = silent_servers(cell, target.desired)
    advice = advise(target.desired, actual, the_plan)
    code = verdict.exit_code(detailed=detailed_exitcode)
    if as_json:
        text = plan_json(
            the_plan,
            name=target.name,
            generation=1,
            verdict=verdict,
            silent=silent,
            exit_code=code,
            advice=advice,
        )
        print(text, file=out)
    else:
        title = (
            f"wired plan: {target.name} ({len(cell.servers)} servers, {len(silent)} unreachable)"
        )
        text = plan_text(the_plan, title=title, verdict=verdict, silent=silent, advice=advice)
        print(text, file=out)
    return code


DEFAULT_DAEMON_URL = "http://127.0.0.1:9464"
QUESTION = (
    "Do you want to perform these actions?\n"
    "  Only 'yes' will be accepted to approve.\n\n"
    "  Enter a value: "
)


@dataclass(frozen=True, slots=True)
class Approval:
    """How ``apply`` gets its go-ahead: asked on a terminal, or given up front."""

    yes: bool = False
    """``--yes``/``--auto-approve``: do not ask."""
    interactive: bool = False
    """stdin is a terminal: ask (unless ``yes``)."""
    answer: Callable[[str], str] = input
    daemon_url: str = DEFAULT_DAEMON_URL


def governing_daemon(url: str, name: str, *, timeout: float = 1.0) -> str | None:
    """A sentence about the daemon at ``url`` if it governs the spec named ``name``."""
    try:
        with urllib.request.urlopen(f"{url.rstrip('/')}/status", timeout=timeout) as response:
            document = json.loads(response.read())
    except (OSError, ValueError):
        return None
    if not isinstance(document, dict) or document.get("metadata", {}).get("name") != name:
        return None
    return (
        f"A wired daemon at {url} governs this cell ({name}, generation"
        f" {document.get('observedGeneration')}): it reconciles to its own spec file and"
        " will undo what differs from it."
    )


async def apply_once(
    path: Path,
    *,
    dry_run: bool = False,
    passes: int = 5,
    approval: Approval | None = None,
    out: TextIO | None = None,
) -> int:
    """``wired apply``: show the plan, ask on a terminal, then call pass after pass.

    Exit 0 when the cell matches, 1 when a call failed, some drift no call repairs or a
    server does not answer (after doing what it safely can), or the plan was not approved.
    """
    out = out or sys.stdout
    approval = approval or Approval()
    target = _target(path, out)
    if target is None:
        return EXIT_ERROR
    spec = target.loaded.spec

    def show(step: Step) -> None:
        if step.hold is not None and step.hold.reason == "DryRun":
            return
        if step.outcome is not None:
            verdict = (
                "ok"
                if step.outcome.ok
                else f"FAILED {step.outcome.status} {step.outcome.message}".rstrip()
            )
        else:
            verdict = f"skipped: {step.hold.reason if step.hold else ''}"
        print(f"  {step.action.describe()} ... {verdict}", file=out, flush=True)

    edges = _edges(spec, on_change=lambda name: None)
    reconciler = Reconciler(
        observer=edges, effector=edges, queue=RetryBook(clock=time.monotonic), on_step=show
    )
    failed = False
    try:
        report = await reconciler.reconcile(target.desired, dry_run=True)
        first = judge(target.desired, report.actual, report.plan)
        silent = silent_servers(report.cell, target.desired)
        servers = len(report.cell.servers)
        title = f"wired apply: {target.name} ({servers} servers, {len(silent)} unreachable)"
        print(plan_text(report.plan, title=title, verdict=first, silent=silent), file=out)
        if not report.plan.actions:
            return first.exit_code(detailed=False)
        if dry_run:
            print(f"Dry run: {len(report.plan.actions)} call(s) would be made; none was.", file=out)
            return EXIT_ERROR if first.blocked else EXIT_CHANGES
        if not _approved(approval, target.name, out):
            print("Apply cancelled.", file=out)
            return EXIT_ERROR
        print("", file=out)
        for _ in range(passes):
            report = await reconciler.reconcile(target.desired)
            if not report.steps:
                break
            failed = bool(report.failed)
            if failed:
                break
    finally:
        await edges.close()
    last = judge(target.desired, report.actual, report.plan)
    silent = silent_servers(report.cell, target.desired)
    for server in silent:
        print(f"  ! {server.name} at {server.endpoint}: {server.cause}", file=out)
    for drift in last.unrepairable:
        print(f"  ! {drift.ref}: {drift.kind}: {drift.message}", file=out)
    if failed:
        print("Apply failed: a call failed.", file=out)
        return EXIT_ERROR
    if last.blocked:
        print(f"Apply incomplete. {last.summary()}", file=out)
        return EXIT_ERROR
    print("Apply complete. The cell matches the spec.", file=out)
    return EXIT_OK


def _approved(approval: Approval, name: str, out: TextIO) -> bool:
    """Say who else governs the cell; ask on a terminal unless told yes up front."""
    daemon = governing_daemon(approval.daemon_url, name)
    if daemon is not None:
        print(f"\nWarning: {daemon}", file=out)
    if approval.yes or not approval.interactive:
        return True
    out.flush()
    try:
        answer = approval.answer("\n" + QUESTION)
    except EOFError:
        return False
    return answer.strip() == "yes"


OnChange = Callable[[str], None]


def _edges(
    spec: WiringSpec, *, on_change: OnChange, subscribe: bool = True, client_name: str = "wired"
) -> OpcuaEdges:
    settings = {name: connection_settings(s) for name, s in spec.servers.items()}
    timeouts = {name: parse_duration(s.timeout) for name, s in spec.servers.items()}
    pool = SessionPool(
        settings=lambda name: settings.get(name, ConnectionSettings()),
        timeout=lambda name: timeouts.get(name, 5.0),
        on_change=on_change,
        subscribe=subscribe,
        client_name=client_name,
    )
    return OpcuaEdges(pool=pool, discoverer=_discoverer(spec), actuator=Actuator())


# --------------------------------------------------------------------------- run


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
    informer = Informer(subscribe=options.subscribe, client_name=f"wired {member}")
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
        follow=lambda loaded: in_force.follow(loaded, informer),
        memory=memory,
        share=share,
    )
    # The parts that answer each other, joined now that each exists.
    controller.on_change = publisher.poke

    def observed(name: str, server: CellServer, requests: int) -> None:
        if requests:
            reporter.scanned(name, requests)
        controller.server_changed(name, server)

    informer.on_server = observed
    if coordinator is not None:
        coordinator.on_change = lambda state: leadership(state, events=events, daemon=daemon)
    metrics.longest_running.set_function(controller.queue.longest_running)
    metrics.queue_depth.set_function(lambda: len(controller.queue))
    metrics.queue_delayed.set_function(controller.queue.delayed)
    metrics.unfinished_work.set_function(controller.queue.unfinished_work)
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

    def follow(self, loaded: LoadedSpec, informer: Informer) -> None:
        """``loaded`` is in force: the informer governs its servers, with their settings."""
        spec = self.spec = loaded.spec
        informer.follow(
            {name: normalise_endpoint(s.endpoint) for name, s in spec.servers.items()},
            settings={name: connection_settings(s) for name, s in spec.servers.items()},
            timeouts={name: parse_duration(s.timeout) for name, s in spec.servers.items()},
            identities=identities_of(spec),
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


# --------------------------------------------------------------------------- status


def status_command(url: str, *, as_json: bool = False, out: TextIO | None = None) -> int:
    """``wired status``: ask a running daemon; 0 when Ready, 2 when not, 1 if unreachable."""
    out = out or sys.stdout
    try:
        with urllib.request.urlopen(f"{url.rstrip('/')}/status", timeout=5) as response:
            document: dict[str, Any] = json.loads(response.read())
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "reason", None) or exc
        if isinstance(reason, OSError) and reason.strerror:
            reason = reason.strerror.lower()
        print(no_daemon(url, str(reason)), file=out)
        return EXIT_ERROR
    print(
        json.dumps(document, indent=2, sort_keys=True) if as_json else status_text(document),
        file=out,
    )
    ready = any(
        c.get("type") == "Ready" and c.get("status") == "True"
        for c in document.get("conditions", [])
    )
    return EXIT_OK if ready else EXIT_CHANGES
