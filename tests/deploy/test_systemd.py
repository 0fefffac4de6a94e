"""deploy/systemd: systemd's own checks of wired.service and wired@.service, their hardening,
and sd_notify for real."""

from __future__ import annotations

import re
import shlex
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from tests.deploy.live import DEPLOY, REPO, WIRED, running_daemon, tool
from wired.cli import parser

UNIT = DEPLOY / "systemd" / "wired.service"
TEMPLATE = DEPLOY / "systemd" / "wired@.service"
PER_CELL = {"Description", "ExecStart", "StateDirectory", "CacheDirectory", "SyslogIdentifier"}
"""What the template sets per cell; everything else is wired.service's."""
INSTALLED_WIRED = "/opt/wired/bin/wired"
SYSTEMD_ANALYZE = tool("systemd-analyze")
needs_systemd = pytest.mark.skipif(
    SYSTEMD_ANALYZE is None, reason="systemd-analyze not installed (Debian package systemd)"
)


def unit_entries(text: str) -> list[tuple[str, str, str]]:
    """(section, key, value) in file order; systemd allows a key more than once."""
    entries = []
    section = ""
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", ";")):
            continue
        if line.startswith("[") and line.endswith("]"):
            section = line[1:-1]
            continue
        key, _, value = line.partition("=")
        entries.append((section, key.strip(), value.strip()))
    return entries


def values(key: str, section: str = "Service", *, unit: Path = UNIT) -> list[str]:
    """Every value ``key`` has in ``section`` of the unit."""
    return [v for s, k, v in unit_entries(unit.read_text()) if s == section and k == key]


def runnable_copy(directory: Path, unit: Path = UNIT) -> Path:
    """The unit with ExecStart pointing at this checkout's wired, so verify finds the binary."""
    text = unit.read_text()
    assert INSTALLED_WIRED in text
    copy = directory / unit.name
    copy.write_text(text.replace(INSTALLED_WIRED, WIRED))
    return copy


@needs_systemd
def test_unit_passes_systemd_analyze_verify(tmp_path: Path) -> None:
    """`systemd-analyze verify` accepts the unit, with no complaint about it."""
    assert SYSTEMD_ANALYZE is not None
    result = subprocess.run(
        [SYSTEMD_ANALYZE, "verify", str(runnable_copy(tmp_path))],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "wired.service" not in result.stdout + result.stderr


@needs_systemd
def test_template_passes_systemd_analyze_verify_for_an_instance(tmp_path: Path) -> None:
    """`systemd-analyze verify wired@cell-a.service` accepts the template, with no complaint."""
    assert SYSTEMD_ANALYZE is not None
    runnable_copy(tmp_path, TEMPLATE)
    result = subprocess.run(
        [SYSTEMD_ANALYZE, "verify", str(tmp_path / "wired@cell-a.service")],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "wired@" not in result.stdout + result.stderr


def test_template_gives_each_cell_its_spec_port_state_and_user() -> None:
    """wired@CELL runs /etc/wired/CELL.yaml on WIRED_PORT from CELL.env, state in wired/CELL."""
    assert values("EnvironmentFile", unit=TEMPLATE) == ["/etc/wired/%i.env"]  # required: no "-"
    assert values("StateDirectory", unit=TEMPLATE) == ["wired/%i"]
    assert values("User", unit=TEMPLATE) == ["wired-%i"]  # not one dynamic user for all cells
    [exec_start] = values("ExecStart", unit=TEMPLATE)
    program, *argv = shlex.split(exec_start.replace("${WIRED_PORT}", "9465"))
    assert program == INSTALLED_WIRED
    args = parser().parse_args(argv)
    assert (args.command, str(args.spec), args.host, args.port, str(args.state_dir)) == (
        "run",
        "/etc/wired/%i.yaml",
        "127.0.0.1",
        9465,
        "/var/lib/wired/%i",
    )


def test_template_is_the_unit_but_for_the_cell() -> None:
    """Every setting of wired.service is in the template, but those it makes per cell."""
    template = set(unit_entries(TEMPLATE.read_text()))
    missing = [
        entry
        for entry in unit_entries(UNIT.read_text())
        if entry not in template
        and entry[1] not in PER_CELL
        and not entry[2].startswith("XDG_CACHE_HOME=")
    ]
    assert missing == []


@needs_systemd
def test_exposure_score_is_the_documented_one_or_better(tmp_path: Path) -> None:
    """`systemd-analyze security --offline` scores the unit no worse than docs/operations.md."""
    assert SYSTEMD_ANALYZE is not None
    result = subprocess.run(
        [SYSTEMD_ANALYZE, "security", "--offline=yes", str(runnable_copy(tmp_path))],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    found = re.search(r"Overall exposure level for wired\.service: (\d+\.\d+)", result.stdout)
    assert found, result.stdout + result.stderr
    documented = re.search(
        r"exposure level of \*\*(\d+\.\d+)\*\*", (REPO / "docs" / "operations.md").read_text()
    )
    assert documented, "docs/operations.md states the exposure level as **N.N**"
    assert float(found[1]) <= float(documented[1])


def test_unit_is_notify_type_with_watchdog_reload_and_restart() -> None:
    """Type=notify with a watchdog, SIGHUP as reload, and restart on failure with a delay."""
    assert values("Type") == ["notify"]
    assert values("NotifyAccess") == ["main"]
    assert values("WatchdogSec")
    assert values("WatchdogSec")[0] != "0"
    assert values("ExecReload") == ["/bin/kill -HUP $MAINPID"]
    assert values("Restart") == ["on-failure"]
    assert values("RestartSec")
    assert values("StartLimitBurst", "Unit")
    assert values("StartLimitIntervalSec", "Unit")


def test_unit_is_hardened() -> None:
    """The sandboxing keys the issue asks for are set, and no capability is kept."""
    expected = {
        "DynamicUser": "yes",
        "ProtectSystem": "strict",
        "StateDirectory": "wired",
        "NoNewPrivileges": "yes",
        "ProtectHome": "yes",
        "PrivateTmp": "yes",
        "PrivateDevices": "yes",
        "ProtectKernelTunables": "yes",
        "ProtectKernelModules": "yes",
        "ProtectControlGroups": "yes",
        "RestrictNamespaces": "yes",
        "RestrictSUIDSGID": "yes",
        "LockPersonality": "yes",
        "MemoryDenyWriteExecute": "yes",
        "CapabilityBoundingSet": "",
        "SystemCallArchitectures": "native",
    }
    for key, value in expected.items():
        assert values(key) == [value], key
    assert values("RestrictAddressFamilies") == ["AF_INET AF_INET6 AF_UNIX"]
    assert "@system-service" in values("SystemCallFilter")
    assert "/etc/wired" in values("ReadOnlyPaths")


def test_exec_start_is_a_valid_wired_run_on_loopback() -> None:
    """ExecStart parses with wired's own CLI: run the spec in /etc/wired, on 127.0.0.1."""
    [exec_start] = values("ExecStart")
    program, *argv = shlex.split(exec_start)
    assert program == INSTALLED_WIRED
    args = parser().parse_args(argv)
    assert args.command == "run"
    assert str(args.spec).startswith("/etc/wired/")
    assert args.host == "127.0.0.1"
    assert args.port == 9464
    assert args.log_format == "json"


def _states(datagram: bytes) -> list[str]:
    return datagram.decode().split("\n")


def _receive_until(
    sock: socket.socket, wanted: str, seen: list[str], *, within: float
) -> list[str]:
    """Datagrams until one carries ``wanted``; every state is appended to ``seen``."""
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            states = _states(sock.recv(4096))
        except TimeoutError:
            break
        seen.extend(states)
        if wanted in states:
            return states
    raise AssertionError(f"no {wanted} within {within} s; received {seen}")


def test_daemon_speaks_sd_notify_in_order(cell_spec: Path, tmp_path: Path) -> None:
    """Under a real NOTIFY_SOCKET: READY, WATCHDOG, RELOADING on SIGHUP, STOPPING on SIGTERM."""
    address = str(tmp_path / "notify.sock")
    assert len(address) < 100, "AF_UNIX paths are limited to 108 bytes"
    env = {"NOTIFY_SOCKET": address, "WATCHDOG_USEC": "1000000"}  # a ping every 0.5 s
    seen: list[str] = []
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind(address)
        with running_daemon(cell_spec, tmp_path / "wired.log", env=env) as daemon:
            _receive_until(sock, "READY=1", seen, within=30)
            ready_at = len(seen)
            _receive_until(sock, "WATCHDOG=1", seen, within=5)
            daemon.process.send_signal(signal.SIGHUP)
            reloading = _receive_until(sock, "RELOADING=1", seen, within=5)
            reload_at = len(seen)
            _receive_until(sock, "READY=1", seen, within=5)
            daemon.process.send_signal(signal.SIGTERM)
            _receive_until(sock, "STOPPING=1", seen, within=15)
            assert daemon.process.wait(timeout=15) == 0, daemon.tail()
        sock.setblocking(False)
        for _ in range(100):  # whatever came after STOPPING (nothing should)
            try:
                seen.extend(_states(sock.recv(4096)))
            except BlockingIOError:
                break
    assert any(s.startswith("MONOTONIC_USEC=") for s in reloading)
    assert "RELOADING=1" not in seen[:ready_at]
    assert "WATCHDOG=1" in seen[ready_at:reload_at]
    assert "READY=1" in seen[reload_at:]
    assert seen.count("RELOADING=1") == 1
    assert seen.count("STOPPING=1") == 1
    assert seen[-1] == "STOPPING=1", seen
