"""Micro-benchmark of the daemon's whole-cell view (a measurement, not a test): CPU per view
after a one-wire change, made from kept parts and made from scratch, in one run.

    PYTHONPATH=. .venv/bin/python bench/view.py [--copies 25,125] [--views 40]

The cell is copies of the lab cell (``bench/planner.py``'s: 8 servers and 8 wires a copy,
prune on), converged: every wire of the spec listed by its consumer, and by its provider
where the provider has a Wiring endpoint. The view is put together as ``wired run`` does
it (``wired.commands.run``): a ``CellCache`` fed server by server, a ``Controller``, a
``StatusPublisher`` whose views go to a ``Reporter`` (events, metrics, status book).

One view is timed after each change: one turntable's NORTH_CLIENT wire is removed (a scan
of that turntable shows it unwired), then put back (a scan shows it wired again), and so on;
each scan is keyed (the cache refreshed, as the controller's keying does) before the view,
untimed. Two views per change, measured alternately on the same cell:

* **parts**: ``StatusPublisher.publish``, as the daemon makes it now;
* **scratch**: the view as it was made before parts were kept: ``plan`` and ``judge`` of the
  whole cell, the cell made afresh, the status, gauges and server events made whole (a
  plain ``PassReport``, which carries no record of what changed).

Then ``--views`` more changes, each followed by a view from parts alone ("in a row"): a view
from scratch walks the whole heap and leaves the next view to start with cold caches, which
the daemon, where no such view runs, does not do.

CPU time (``time.process_time``), not wall time: the machine is shared, and other processes
stretch wall time but not the CPU this process uses; garbage is collected (untimed) before
each timed view, so that neither kind pays for the other's. Median and least of ``--views``
views.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import time
import uuid
from collections.abc import Callable

import structlog
from prometheus_client import CollectorRegistry

from bench.planner import converge, lab_cells
from wired.controller.cache import CellCache
from wired.controller.publisher import StatusPublisher, View
from wired.controller.reconciler import PassReport
from wired.controller.report import Reporter
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.controller.workers import Controller
from wired.controller.workqueue import WorkQueue
from wired.model.actual import actual_from_cell
from wired.model.cell import ListedWire, Server
from wired.model.desired import Desired, Ref
from wired.model.plan import DriftKind, plan
from wired.observability.events import EventLog
from wired.observability.metrics import Metrics


def converged_servers(desired: Desired, copies: int) -> list[Server]:
    """The lab cell's servers with every wire the plan of commissioning makes listed."""
    _, cell = lab_cells(copies)
    wired = converge(desired, actual_from_cell(cell, desired))
    servers = []
    for name, server in zip(desired.endpoints, cell.servers, strict=True):
        actors = []
        for actor in server.actors:
            capabilities = []
            for c in actor.capabilities:
                listed = wired.listed(Ref(name, c.id))
                wires = tuple(
                    ListedWire(
                        remote_capability_id=r.capability_id,
                        remote_endpoint=r.endpoint,
                        remote_node_id=r.node_id,
                        node_id=f"{c.node_id}/w{i}",
                        browse_path=f"{c.browse_path}/Wirings/w{i}",
                    )
                    for i, r in enumerate(listed)
                )
                capabilities.append(c.model_copy(update={"wires": wires}))
            actors.append(actor.model_copy(update={"capabilities": tuple(capabilities)}))
        servers.append(server.model_copy(update={"actors": tuple(actors)}))
    return servers


def unwired(server: Server, capability: str) -> Server:
    """``server`` as a scan shows it once ``capability``'s wire was removed."""
    actor = server.actors[0]
    capabilities = tuple(
        c.model_copy(update={"wires": ()}) if c.id == capability else c for c in actor.capabilities
    )
    return server.model_copy(
        update={"actors": (actor.model_copy(update={"capabilities": capabilities}),)}
    )


class Effector:
    async def execute(self, action: object) -> object:
        raise AssertionError("the bench makes no call")


class Daemon:
    """The view's parts as ``wired run`` puts them together, without the network."""

    def __init__(self, desired: Desired, servers: list[Server]) -> None:
        self.desired = desired
        self.cache = CellCache()
        self.controller = Controller(
            cache=self.cache,
            effector=Effector(),  # type: ignore[arg-type]
            retries=RetryBook(clock=time.monotonic),
            queue=WorkQueue(clock=time.monotonic),
        )
        self.controller.set_desired(desired, generation=1)
        for name, server in zip(desired.endpoints, servers, strict=True):
            self.controller.server_changed(name, server)
        self.controller.key_changes()
        self.reporter = Reporter(
            metrics=Metrics(registry=CollectorRegistry(), drift_kinds=[str(k) for k in DriftKind]),
            events=EventLog(log=structlog.get_logger("bench")),
            status=StatusBook(name="bench"),
        )
        self.publisher = StatusPublisher(
            cache=self.cache,
            controller=self.controller,
            on_view=self.viewed,
            on_plan=lambda reconcile_id, the_plan: self.reporter.planned(reconcile_id, the_plan),
        )

    def viewed(self, view: View) -> None:
        self.reporter.pass_done(
            view.report, self.desired, generation=1, trigger="view", working=view.working
        )

    def scanned(self, name: str, server: Server) -> None:
        """A scan of ``name`` landed and was keyed (untimed)."""
        self.controller.server_changed(name, server.model_copy())  # a new scan, a new object
        self.controller.key_changes()

    def from_scratch(self) -> None:
        """The view as the publisher made it before parts were kept."""
        desired, actual = self.desired, self.cache.actual
        reconcile_id = uuid.uuid4().hex[:12]
        the_plan = plan(desired, actual)
        self.reporter.planned(reconcile_id, the_plan)
        report = PassReport(
            reconcile_id=reconcile_id,
            started=time.time(),
            duration=0.0,
            discovery_duration=0.0,
            cell=self.cache.cell(),
            actual=actual,
            plan=the_plan,
            after=actual,
        )
        if hasattr(self.reporter, "_servers_seen"):
            self.reporter._servers_seen = None  # every server said again, as before
        self.reporter.pass_done(
            report, desired, generation=1, trigger="view", working=self.controller.working()
        )


def cpu_ms(run: Callable[[], object]) -> float:
    """CPU ms of ``run``, after a collection (untimed): the garbage of the other kind of
    view, made just before, is not counted against this one."""
    gc.collect()
    began = time.process_time()
    run()
    return (time.process_time() - began) * 1000


def measure(copies: int, views: int) -> dict[str, float]:
    desired, _ = lab_cells(copies)
    servers = converged_servers(desired, copies)
    names = list(desired.endpoints)
    turntable = names.index(f"c{copies // 2:04d}-turntable1")
    shapes = (unwired(servers[turntable], "NORTH_CLIENT"), servers[turntable])
    daemon = Daemon(desired, servers)
    daemon.publisher.publish()  # the first view, whole
    parts: list[float] = []
    scratch: list[float] = []
    for i in range(views):
        daemon.scanned(names[turntable], shapes[i % 2])
        if i % 4 < 2:  # alternately first, so that neither always follows the other
            parts.append(cpu_ms(daemon.publisher.publish))
            scratch.append(cpu_ms(daemon.from_scratch))
        else:
            scratch.append(cpu_ms(daemon.from_scratch))
            parts.append(cpu_ms(daemon.publisher.publish))
        last = daemon.publisher.last
        assert last is not None
        assert last.report.plan == plan(desired, daemon.cache.actual), "parts: another plan"
    alone: list[float] = []  # no view from scratch between: the heap as the daemon keeps it
    for i in range(views):
        daemon.scanned(names[turntable], shapes[i % 2])
        alone.append(cpu_ms(daemon.publisher.publish))
    made = getattr(daemon.publisher, "parts", None)
    return {
        "alone": statistics.median(alone),
        "alone_min": min(alone),
        "servers": len(names),
        "parts": statistics.median(parts),
        "parts_min": min(parts),
        "scratch": statistics.median(scratch),
        "scratch_min": min(scratch),
        "remade": float(made.remade) if made is not None else float("nan"),
        "whole_views": float(made.made["whole"]) if made is not None else float("nan"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--copies", default="25,125", help="sizes, in copies of 8 servers")
    parser.add_argument("--views", type=int, default=40, help="views timed per size and kind")
    args = parser.parse_args()
    structlog.configure(logger_factory=structlog.ReturnLoggerFactory())
    print(
        "| servers | view from parts, CPU ms (median, least) | view from scratch, CPU ms"
        " (median, least) | ratio | from parts, in a row (median, least)"
        " | components planned again | views made whole |"
    )
    print("|---|---|---|---|---|---|---|")
    for copies in (int(c) for c in args.copies.split(",")):
        row = measure(copies, args.views)
        print(
            f"| {row['servers']:,.0f} | {row['parts']:.2f} ({row['parts_min']:.2f})"
            f" | {row['scratch']:.1f} ({row['scratch_min']:.1f})"
            f" | x{row['scratch'] / row['parts']:.1f}"
            f" | {row['alone']:.2f} ({row['alone_min']:.2f}) | {row['remade']:.0f}"
            f" | {row['whole_views']:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
