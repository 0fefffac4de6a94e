"""Real processes for the deploy checks: the SDK cell, and ``wired run`` governing it.

Everything listens on 127.0.0.1. Every wait has a deadline, and every process is stopped in a
``finally`` (SIGTERM, then SIGKILL), however the test ends.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
WIRED = str(Path(sys.executable).parent / "wired")
LOG_JSON = ("--log-format", "json")


def tool(name: str) -> str | None:
    """A command-line tool from the venv (pip-installed linters) or from PATH."""
    beside = Path(sys.executable).parent / name
    if beside.exists():
        return str(beside)
    return shutil.which(name)


def free_port() -> int:
    """A loopback port nobody listens on right now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def get(port: int, path: str, *, timeout: float = 5.0) -> tuple[int, str]:
    """GET http://127.0.0.1:PORT/PATH: status code and body (4xx/5xx included)."""
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=timeout) as answer:
            return int(answer.status), answer.read().decode()
    except urllib.error.HTTPError as error:
        return int(error.code), error.read().decode()


def stop(process: subprocess.Popen[bytes], *, grace: float = 15.0) -> int:
    """SIGTERM, wait up to ``grace`` seconds, then SIGKILL; the exit code."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            return process.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            process.kill()
    return process.wait(timeout=10)


@contextlib.contextmanager
def sdk_cell(*, within: float = 20.0) -> Iterator[dict[str, str]]:
    """The gripper and robot servers in a child process; their endpoints by server name."""
    process = subprocess.Popen(
        [sys.executable, "-m", "tests.deploy.cell"],
        cwd=REPO,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    try:
        assert process.stdout is not None
        # One line, then the cell runs; readline is bounded by the timeout below.
        with _alarm(within):
            line = process.stdout.readline()
        if not line:
            raise AssertionError(f"the cell exited ({process.wait(timeout=10)}) before serving")
        endpoints: dict[str, str] = json.loads(line)
        yield endpoints
    finally:
        if process.stdin is not None:
            process.stdin.close()
        stop(process, grace=10.0)


@contextlib.contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    """Raise TimeoutError if the block takes longer than ``seconds`` (main thread only)."""

    def expired(signum: int, frame: object) -> None:
        raise TimeoutError(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def spec_text(endpoints: Mapping[str, str], *, name: str = "deploy-cell") -> str:
    """A spec for the SDK cell: the robot's GripperClient wired to the gripper's GripServer."""
    return (
        "apiVersion: wired/v1\n"
        "kind: WiringSpec\n"
        f"metadata: {{name: {name}}}\n"
        "servers:\n"
        f'  gripper: {{endpoint: "{endpoints["gripper"]}", timeout: 2s}}\n'
        f'  robot: {{endpoint: "{endpoints["robot"]}", timeout: 2s}}\n'
        "wires:\n"
        "  - {required: robot/GripperClient, provided: gripper/GripServer}\n"
        "policy: {prune: true, resync: 30s}\n"
    )


@dataclass
class Daemon:
    """A running ``wired run`` and where it listens."""

    process: subprocess.Popen[bytes]
    port: int
    log: Path

    def get(self, path: str) -> tuple[int, str]:
        """GET one of the daemon's routes."""
        return get(self.port, path)

    def wait_ready(self, *, within: float = 30.0) -> None:
        """Until /readyz answers 200; AssertionError with the log's tail if not in time."""
        deadline = time.monotonic() + within
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise AssertionError(f"wired exited {self.process.returncode}: {self.tail()}")
            with contextlib.suppress(OSError):
                if self.get("/readyz")[0] == 200:
                    return
            time.sleep(0.05)
        raise AssertionError(f"wired not ready within {within} s: {self.tail()}")

    def tail(self, lines: int = 20) -> str:
        """The last lines of the daemon's log."""
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])


@contextlib.contextmanager
def running_daemon(
    spec: Path, log: Path, *, env: Mapping[str, str] | None = None
) -> Iterator[Daemon]:
    """``wired run SPEC`` on a free loopback port, its JSON log in ``log``; always stopped."""
    port = free_port()
    environ = {k: v for k, v in os.environ.items() if not k.startswith(("NOTIFY_", "WATCHDOG_"))}
    environ.update(env or {})
    with log.open("wb") as sink:
        process = subprocess.Popen(
            [WIRED, "run", str(spec), "--host", "127.0.0.1", "--port", str(port), *LOG_JSON],
            stdin=subprocess.DEVNULL,
            stdout=sink,
            stderr=subprocess.STDOUT,
            env=environ,
        )
    try:
        yield Daemon(process, port, log)
    finally:
        stop(process)


@dataclass(frozen=True)
class Scrape:
    """What a live daemon answered: its /metrics text and the status code of each route."""

    metrics: str
    routes: Mapping[str, int]

    def sample_names(self) -> set[str]:
        """Every sample name in the exposition (``x_bucket``, ``x_sum``... included)."""
        names = set()
        for line in self.metrics.splitlines():
            if line and not line.startswith("#"):
                names.add(line.split("{", 1)[0].split(" ", 1)[0])
        return names

    def families(self) -> dict[str, str]:
        """Metric family name -> type, from the ``# TYPE`` lines."""
        types = {}
        for line in self.metrics.splitlines():
            if line.startswith("# TYPE "):
                _, _, name, kind = line.split(" ", 3)
                types[name] = kind
        return types
