"""Running ``wired`` as a process against a simulated cell, for the end-to-end tests.

``spec_for(cell)`` writes the desired wiring of a running cell (its ephemeral endpoints);
``running_daemon(spec)`` starts ``wired run`` on a free loopback port, collects its JSON
events from stderr, waits for ``/readyz``, and always stops it (SIGTERM, then SIGKILL).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import signal
import socket
import sys
import urllib.error
import urllib.request
from collections.abc import AsyncIterator, Callable, Iterable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tests.waits import eventually
from wired.sim.cell import SimulatedCell

WIRED = str(Path(sys.executable).parent / "wired")


def free_port() -> int:
    """A loopback port nobody listens on right now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def wires_of(
    cell: SimulatedCell, *, omit: Iterable[str] = (), swap: dict[str, str] | None = None
) -> list[tuple[str, str]]:
    """The cell's correct wires as (required, provided) refs, minus ``omit`` (required refs)."""
    skipped = set(omit)
    pairs = []
    for planned in cell.plan():
        required = f"{planned.turntable}/{planned.local_capability_id}"
        if required in skipped:
            continue
        remote = (swap or {}).get(planned.remote_machine, planned.remote_machine)
        pairs.append((required, f"{remote}/{planned.remote_capability_id}"))
    return pairs


def spec_text(
    cell: SimulatedCell, wires: list[tuple[str, str]], *, resync: str = "30s", prune: bool = True
) -> str:
    """A spec YAML for the running cell."""
    lines = [
        "apiVersion: wired/v1",
        "kind: WiringSpec",
        "metadata: {name: e2e-cell}",
        "servers:",
    ]
    lines += [f'  {machine}: {{endpoint: "{cell.endpoint(machine)}"}}' for machine in cell.machines]
    lines.append("wires:" if wires else "wires: []")
    lines += [f"  - {{required: {r}, provided: {p}}}" for r, p in wires]
    lines.append(f"policy: {{prune: {'true' if prune else 'false'}, resync: {resync}}}")
    return "\n".join(lines) + "\n"


@dataclass
class Daemon:
    """A running ``wired run`` process."""

    process: asyncio.subprocess.Process
    port: int
    events: list[dict[str, Any]] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)
    args: tuple[str, ...] = ()
    """What followed ``wired run SPEC`` on its command line."""

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def member(self) -> str | None:
        """Its ``--ha-id``, if it was given one."""
        if "--ha-id" not in self.args:
            return None
        return self.args[self.args.index("--ha-id") + 1]

    async def get(self, path: str) -> tuple[int, str]:
        """GET a control endpoint: status code and body."""

        def fetch() -> tuple[int, str]:
            try:
                with urllib.request.urlopen(self.url + path, timeout=5) as response:
                    return int(response.status), response.read().decode()
            except urllib.error.HTTPError as error:
                return int(error.code), error.read().decode()

        return await asyncio.to_thread(fetch)

    async def status(self) -> dict[str, Any]:
        code, body = await self.get("/status")
        assert code == 200, body
        document: dict[str, Any] = json.loads(body)
        return document

    async def page_link(self, *, within: float = 5.0) -> str:
        """The page's link with the edit token, as ``wired run --allow-edit`` printed it."""
        deadline = asyncio.get_running_loop().time() + within
        while asyncio.get_running_loop().time() < deadline:
            for line in self.lines:
                if "#token=" in line:
                    return line.rsplit(" ", 1)[-1]
            await asyncio.sleep(0.05)
        raise AssertionError(f"no page link within {within} s: {self.lines[-10:]}")

    async def scans(self) -> dict[str, float]:
        """``wired_discovery_scans_total`` by server, scraped now: how often each was browsed."""
        totals: dict[str, float] = {}
        for (server, _), count in (await self.scans_by_cause()).items():
            totals[server] = totals.get(server, 0.0) + count
        return totals

    async def scans_by_cause(self) -> dict[tuple[str, str], float]:
        """``wired_discovery_scans_total`` by server and cause, scraped now."""
        code, metrics = await self.get("/metrics")
        assert code == 200, metrics
        found = re.findall(
            r'^wired_discovery_scans_total\{cause="([^"]+)",server="([^"]+)"\} (\S+)$',
            metrics,
            re.M,
        )
        return {(server, cause): float(value) for cause, server, value in found}

    async def ready(self, *, within: float, interval: float = 0.1) -> None:
        """Until the daemon's Ready condition is True (bounded), or AssertionError."""

        async def is_ready() -> bool:
            conditions = (await self.status())["conditions"]
            return any(c["type"] == "Ready" and c["status"] == "True" for c in conditions)

        await eventually(is_ready, within=within, interval=interval, what="the daemon Ready")

    async def resyncs(self) -> float:
        """``wired_resyncs_total``, scraped now: how many periodic resyncs were made."""
        code, metrics = await self.get("/metrics")
        assert code == 200, metrics
        found = re.findall(r"^wired_resyncs_total (\S+)$", metrics, re.M)
        assert found, "wired_resyncs_total is not exported"
        return float(found[0])

    def named(self, name: str) -> list[dict[str, Any]]:
        """The events called ``name`` so far."""
        return [e for e in self.events if e.get("event") == name]

    async def wait_for_event(
        self, name: str, *, within: float, where: Callable[[dict[str, Any]], bool] = lambda e: True
    ) -> dict[str, Any]:
        deadline = asyncio.get_running_loop().time() + within
        while asyncio.get_running_loop().time() < deadline:
            for event in self.named(name):
                if where(event):
                    return event
            await asyncio.sleep(0.05)
        raise AssertionError(
            f"no {name} event within {within} s; saw {[e.get('event') for e in self.events][-30:]}"
        )


@asynccontextmanager
async def running_daemon(
    spec: Path, *args: str, ready_within: float = 30.0
) -> AsyncIterator[Daemon]:
    """``wired run SPEC`` as a child process, ready; stopped however the test ends."""
    port = free_port()
    process = await asyncio.create_subprocess_exec(
        WIRED,
        "run",
        str(spec),
        "--port",
        str(port),
        "--log-format",
        "json",
        *args,
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    daemon = Daemon(process, port, args=args)
    reader = asyncio.create_task(_collect(process, daemon))
    try:
        deadline = asyncio.get_running_loop().time() + ready_within
        while True:
            if process.returncode is not None:
                raise AssertionError(f"wired exited {process.returncode}: {daemon.lines[-20:]}")
            with contextlib.suppress(OSError):
                code, _ = await daemon.get("/readyz")
                if code == 200:
                    break
            if asyncio.get_running_loop().time() > deadline:
                raise AssertionError(
                    f"wired not ready within {ready_within} s: {daemon.lines[-20:]}"
                )
            await asyncio.sleep(0.05)
        yield daemon
    finally:
        if process.returncode is None:
            process.send_signal(signal.SIGTERM)
            try:
                await asyncio.wait_for(process.wait(), timeout=15)
            except TimeoutError:
                process.kill()
                await process.wait()
        await reader


async def _collect(process: asyncio.subprocess.Process, daemon: Daemon) -> None:
    assert process.stderr is not None
    async for raw in process.stderr:
        line = raw.decode(errors="replace").rstrip()
        daemon.lines.append(line)
        with contextlib.suppress(ValueError):
            event = json.loads(line)
            if isinstance(event, dict):
                daemon.events.append(event)
