"""The ``wired`` command line: parse, then call one function of ``wired.app``.

wired validate SPEC                 check a spec file (exit 0 valid, 1 errors)
wired plan SPEC [--json] [--detailed-exitcode]
wired apply SPEC [--dry-run] [--yes] [--daemon-url URL]
wired run SPEC [--port N] [--host H] [--allowed-host NAME]... [--dry-run] [--state-dir DIR]
              [--allow-edit [--edit-token-file F]]
              [--ha-etcd URL[,URL...] [--ha-id NAME] [--ha-lease 5s]]
wired status [--url URL] [--json]
wired discover ENDPOINT... | --spec SPEC
wired export ENDPOINT... [--spec SPEC] [-o FILE]   a spec of the wiring as it is
wired conformance ENDPOINT... [--remote E] [--write] [--restart-cmd CMD] [--json] [--junit F]
wired sim [TOPOLOGY]                the simulated production cell
wired demo                          the embedded default: cell + daemon, end to end
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import sys
import urllib.parse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from wired import __version__

if TYPE_CHECKING:  # not a cycle: imported when used, so `wired --help` stays quick
    from wired.ha.elector import HaSettings

DEFAULT_PORT = 9464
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


def parser() -> argparse.ArgumentParser:
    """The argument parser (tested on its own)."""
    top = argparse.ArgumentParser(
        prog="wired", description="Keeps the wiring of a production cell right."
    )
    top.add_argument("--version", action="version", version=f"wired {__version__}")
    commands = top.add_subparsers(dest="command", required=True, metavar="COMMAND")

    validate = commands.add_parser("validate", help="check a spec file")
    validate.add_argument("spec", type=Path)

    plan = commands.add_parser("plan", help="discover and show what apply would do")
    plan.add_argument("spec", type=Path)
    plan.add_argument("--json", action="store_true", help="print the plan as JSON")
    plan.add_argument(
        "--detailed-exitcode", action="store_true", help="exit 0 no changes, 1 error, 2 changes"
    )
    plan.add_argument(
        "--ha-etcd",
        metavar="URL[,URL...]",
        default=None,
        help="also show how the file differs from the cell's spec in etcd (active/standby)",
    )

    apply = commands.add_parser("apply", help="plan, then call the Wiring endpoints")
    apply.add_argument("spec", type=Path)
    apply.add_argument(
        "--dry-run", action="store_true", help="call nothing; say what would be called"
    )
    apply.add_argument(
        "--yes",
        "--auto-approve",
        dest="yes",
        action="store_true",
        help="do not ask before calling (without a terminal, apply never asks)",
    )
    apply.add_argument(
        "--daemon-url",
        default=f"http://127.0.0.1:{DEFAULT_PORT}",
        help="where a daemon that may govern the same cell answers (default: %(default)s)",
    )

    run = commands.add_parser("run", help="the reconciliation daemon")
    run.add_argument("spec", type=Path)
    run.add_argument(
        "--host",
        default="127.0.0.1",
        help="address of /metrics, /status, /healthz (default: %(default)s)",
    )
    run.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help="port of /metrics, /status, /healthz; 0: one the OS picks (default: %(default)s)",
    )
    run.add_argument(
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
    run.add_argument("--dry-run", action="store_true", help="observe and report; call nothing")
    run.add_argument(
        "--log-format",
        choices=["json", "console"],
        default=None,
        help="json for machines, console for people (default: console if stderr is a terminal)",
    )
    run.add_argument(
        "--log-level",
        default="info",
        help="debug, info, warning or error (default: %(default)s)",
    )
    run.add_argument(
        "--no-events",
        action="store_true",
        help="do not subscribe to model-change events; see changes at resync only",
    )
    run.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        help="keep what down servers had when last seen here, across restarts "
        f"(default: ${STATE_DIR_ENV}, else not kept)",
    )
    run.add_argument(
        "--allow-edit",
        action="store_true",
        help="let the page at / write the spec file (wiring by pick; default: off)",
    )
    run.add_argument(
        "--edit-token-file",
        type=Path,
        default=None,
        help="file with the bearer token page edits must carry; required with --allow-edit"
        " when --host is not loopback (default: on loopback, a token made at start and"
        " printed once in the page's link)",
    )

    run.add_argument(
        "--ha-etcd",
        default=None,
        metavar="URL[,URL...]",
        help="active/standby: campaign for leadership on these etcd members; only the leader "
        f"calls (default: ${HA_ETCD_ENV}, else alone, no etcd)",
    )
    run.add_argument(
        "--ha-id",
        default=None,
        help=f"this member's name among the daemons (default: ${HA_ID_ENV}, else the host name)",
    )
    run.add_argument(
        "--ha-lease",
        default=None,
        help=f"the leader's lease, e.g. 5s (default: ${HA_LEASE_ENV}, else 5s)",
    )
    run.add_argument(
        "--ha-etcd-ca",
        type=Path,
        default=None,
        metavar="FILE",
        help="the CA of the etcd members' certificates, for https:// endpoints "
        f"(default: ${HA_TLS_ENV['ca']}, else the system's CA store)",
    )
    run.add_argument(
        "--ha-etcd-cert",
        type=Path,
        default=None,
        metavar="FILE",
        help="this member's client certificate for etcd's --client-cert-auth "
        f"(default: ${HA_TLS_ENV['cert']}, else none); needs --ha-etcd-key",
    )
    run.add_argument(
        "--ha-etcd-key",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"the private key of --ha-etcd-cert (default: ${HA_TLS_ENV['key']}, else none)",
    )

    status = commands.add_parser("status", help="ask a running daemon for its status")
    status.add_argument(
        "--url",
        default=f"http://127.0.0.1:{DEFAULT_PORT}",
        help="where the daemon answers (default: %(default)s)",
    )
    status.add_argument("--json", action="store_true", help="print the status document as JSON")

    commands.add_parser("discover", help="recover a cell's architecture", add_help=False)
    commands.add_parser("export", help="write a spec of the wiring as it is", add_help=False)
    commands.add_parser(
        "conformance", help="check a server against the wiring model", add_help=False
    )
    commands.add_parser("sim", help="run the simulated production cell", add_help=False)
    commands.add_parser(
        "certs", help="make a test PKI (CA, certificates, trust list)", add_help=False
    )

    demo = commands.add_parser("demo", help="the embedded default, end to end")
    demo.add_argument("--keep-running", action="store_true", help="do not exit after the demo")
    demo.add_argument(
        "--scenario",
        metavar="NAME",
        help="run one moment of change instead, as `wired sim scenario NAME` does:"
        " replace-plotter, add-turntable, move-plotter, variant-change or maintenance",
    )
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return its exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list and args_list[0] == "discover":
        from wired.app import spec_document, spec_endpoints, spec_settings
        from wired.render.command import discover_main
        from wired.spec import SpecRejected

        try:
            return discover_main(
                args_list[1:],
                spec_endpoints=spec_endpoints,
                spec_settings=spec_settings,
                spec_document=spec_document,
            )
        except SpecRejected as rejection:
            print(rejection)
            return 1
    if args_list and args_list[0] == "export":
        from wired.app import spec_settings
        from wired.render.export_command import export_main

        return export_main(args_list[1:], spec_settings=spec_settings)
    if args_list and args_list[0] == "conformance":
        from wired.render.conformance_command import conformance_main

        return conformance_main(args_list[1:])
    if args_list and args_list[0] == "certs":
        from wired.certs import certs_main

        return certs_main(args_list[1:])
    if args_list and args_list[0] == "sim":
        from wired.sim.cli import main as sim_main

        return sim_main(args_list[1:])
    args = parser().parse_args(args_list)
    from wired import app

    if args.command == "validate":
        return app.validate(args.spec)
    if args.command == "plan":
        etcd = [u.strip() for u in (args.ha_etcd or "").split(",") if u.strip()]
        return asyncio.run(
            app.plan_once(
                args.spec,
                as_json=args.json,
                detailed_exitcode=args.detailed_exitcode,
                cell_spec_from=tuple(etcd),
            )
        )
    if args.command == "apply":
        approval = app.Approval(
            yes=args.yes, interactive=sys.stdin.isatty(), daemon_url=args.daemon_url
        )
        return asyncio.run(app.apply_once(args.spec, dry_run=args.dry_run, approval=approval))
    if args.command == "run":
        options = app.RunOptions(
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
        return asyncio.run(app.run_daemon(options))
    if args.command == "status":
        return app.status_command(args.url, as_json=args.json)
    if args.command == "demo":
        from wired.demo import run_demo

        return asyncio.run(run_demo(keep_running=args.keep_running, scenario=args.scenario))
    raise AssertionError(f"unhandled command {args.command}")


def allowed_hosts(
    given: Sequence[str] | None, *, environ: Mapping[str, str] = os.environ
) -> tuple[str, ...]:
    """The ``--allowed-host`` names, else ``$WIRED_ALLOWED_HOSTS`` (comma-separated); one that
    is not ``NAME`` or ``NAME:PORT`` exits with one line naming the option."""
    names = list(given or [])
    if not names:
        names = [n.strip() for n in environ.get(ALLOWED_HOSTS_ENV, "").split(",") if n.strip()]
    from wired.observability.guard import BadHost, allowed_host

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
    from wired.ha.elector import HaSettings
    from wired.spec import parse_duration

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
    import ssl

    from wired.ha.etcd import tls_context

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


if __name__ == "__main__":
    sys.exit(main())
