"""Many cells at once: N copies of a topology spread over several OS processes.

Each copy gets its own machines (ids prefixed ``c007-``), its own pair of turntables and,
with a base port, its own block of ports. Copies are dealt round robin to worker
processes (``spawn``: a fresh interpreter each), which start their cells one after another
and report how long that took and how much memory they hold. For benchmarks of hundreds of
servers on a small machine; see ``bench/sim_scale.py``.
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing
import time
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from wired.sim.cell import PortMode, start_cell
from wired.sim.runner import ServerFactory
from wired.sim.topology import Topology, topology_from_data


def replicate(topology: Topology, copies: int, *, base_port: int | None = None) -> list[Topology]:
    """``copies`` independent copies of ``topology`` with distinct ids (and ports)."""
    if copies < 1:
        raise ValueError("copies must be at least 1")
    width = len(topology.machines)
    made = []
    for index in range(copies):
        prefix = f"c{index:03d}-"

        def rename(name: str, prefix: str = prefix) -> str:
            machine, slash, side = name.partition("/")
            return f"{prefix}{machine}{slash}{side}"

        data = topology.model_dump(mode="json")
        data["name"] = f"{topology.name}-{index:03d}"
        for offset, machine in enumerate(data["machines"]):
            machine["id"] = rename(machine["id"])
            machine["port"] = None if base_port is None else base_port + index * width + offset
        data["layout"] = {
            rename(turntable): {side: rename(n) for side, n in sides.items()}
            for turntable, sides in data["layout"].items()
        }
        if data["routing"]["plotters"] is not None:
            data["routing"]["plotters"] = [rename(p) for p in data["routing"]["plotters"]]
        made.append(topology_from_data(data, source=data["name"]))
    return made


@dataclass(frozen=True, slots=True)
class WorkerReport:
    """What one worker process says once its cells are up."""

    pid: int
    cells: int
    servers: int
    seconds: float
    """Time from the worker's first cell start to its last cell up."""
    rss_before: int
    """Resident memory (bytes) before the first server started."""
    rss_after: int
    endpoints: dict[str, str]


@dataclass(frozen=True, slots=True)
class FleetReport:
    """The whole fleet once up."""

    seconds: float
    """Wall time from starting the processes until every worker reported."""
    workers: tuple[WorkerReport, ...]

    @property
    def servers(self) -> int:
        """How many OPC UA servers run."""
        return sum(w.servers for w in self.workers)

    @property
    def rss(self) -> int:
        """Resident memory of all workers (bytes)."""
        return sum(w.rss_after for w in self.workers)

    @property
    def rss_per_server(self) -> float:
        """Memory each server adds, beyond the empty interpreters (bytes)."""
        added = sum(w.rss_after - w.rss_before for w in self.workers)
        return added / max(1, self.servers)

    @property
    def endpoints(self) -> dict[str, str]:
        """Every machine's endpoint."""
        return {k: v for w in self.workers for k, v in w.endpoints.items()}


class Fleet:
    """N copies of a cell over P worker processes. Use as a context manager."""

    def __init__(
        self,
        topology: Topology,
        *,
        copies: int,
        processes: int,
        ports: PortMode = "ephemeral",
        base_port: int | None = None,
        proxies: bool = False,
        niceness: int = 0,
    ) -> None:
        """``niceness``: added to the workers' scheduling niceness (``os.nice``), so that a
        process measured beside the fleet (a daemon under benchmark) gets the cores first."""
        if processes < 1:
            raise ValueError("processes must be at least 1")
        self.cells = replicate(topology, copies, base_port=base_port)
        self.processes = min(processes, copies)
        self.ports: PortMode = "fixed" if base_port is not None else ports
        self.proxies = proxies
        self.niceness = niceness
        self._workers: list[tuple[Any, Connection]] = []

    def start(self, *, within: float = 300.0) -> FleetReport:
        """Start the workers and wait until every cell is up."""
        context = multiprocessing.get_context("spawn")
        began = time.monotonic()
        for index in range(self.processes):
            share = [t.model_dump(mode="json") for t in self.cells[index :: self.processes]]
            parent, child = context.Pipe()
            process = context.Process(
                target=_worker,
                args=(share, self.ports, self.proxies, child, self.niceness),
                daemon=True,
            )
            process.start()
            child.close()
            self._workers.append((process, parent))
        reports = []
        for process, pipe in self._workers:
            remaining = within - (time.monotonic() - began)
            if not pipe.poll(max(0.0, remaining)):
                raise TimeoutError(f"worker {process.pid} not up within {within}s")
            message = pipe.recv()
            if "error" in message:
                raise RuntimeError(f"worker {process.pid} failed: {message['error']}")
            reports.append(WorkerReport(**message))
        return FleetReport(time.monotonic() - began, tuple(reports))

    def stop(self, *, within: float = 10.0) -> None:
        """Tell every worker to stop its cells, and wait for the processes to end."""
        for _, pipe in self._workers:
            with contextlib.suppress(OSError):
                pipe.send("stop")
        for process, pipe in self._workers:
            process.join(within)
            if process.is_alive():
                process.kill()
                process.join()
            pipe.close()
        self._workers.clear()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _worker(
    share: list[dict[str, Any]],
    ports: PortMode,
    proxies: bool,
    pipe: Connection,
    niceness: int = 0,
) -> None:
    """A worker process: start its cells, report, wait for "stop", stop them."""
    import logging
    import os

    if niceness:
        os.nice(niceness)
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)
    try:
        asyncio.run(_serve(share, ports, proxies, pipe))
    except Exception as exc:  # report it: the parent is waiting for this process's answer
        with contextlib.suppress(OSError):
            pipe.send({"error": f"{type(exc).__name__}: {exc}"})


async def _serve(
    share: list[dict[str, Any]], ports: PortMode, proxies: bool, pipe: Connection
) -> None:
    topologies = [topology_from_data(data, source=data["name"]) for data in share]
    factory = ServerFactory()
    rss_before = _rss()
    began = time.monotonic()
    async with contextlib.AsyncExitStack() as stack:
        endpoints: dict[str, str] = {}
        servers = 0
        for topology in topologies:
            cell = await stack.enter_async_context(
                start_cell(topology, ports=ports, proxies=proxies, factory=factory)
            )
            servers += len(cell.machines)
            endpoints.update(
                {machine_id: cell.endpoint(machine_id) for machine_id in cell.machines}
            )
        report = WorkerReport(
            pid=multiprocessing.current_process().pid or 0,
            cells=len(topologies),
            servers=servers,
            seconds=time.monotonic() - began,
            rss_before=rss_before,
            rss_after=_rss(),
            endpoints=endpoints,
        )
        pipe.send(_as_dict(report))
        await asyncio.to_thread(_wait_for_stop, pipe)


def _wait_for_stop(pipe: Connection) -> None:
    with contextlib.suppress(EOFError, OSError):
        while pipe.recv() != "stop":
            pass


def _as_dict(report: WorkerReport) -> dict[str, Any]:
    return {name: getattr(report, name) for name in report.__dataclass_fields__}


def _rss() -> int:
    """This process's resident memory in bytes (Linux)."""
    for line in _lines(Path("/proc/self/status")):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


def _lines(path: Path) -> Iterator[str]:
    with contextlib.suppress(OSError):
        yield from path.read_text().splitlines()
