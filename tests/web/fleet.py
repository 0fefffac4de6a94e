"""A line of lab cells without sockets to the machines, for the page's tests at scale.

``FleetPage`` is the page of ``wired run`` over a fake world (``tests.unit.fake_cell``) of
``copies`` lab cells (input, two turntables, four plotters, output: 8 machines each, named
``c007-turntable1``), each cell a ``group`` in the spec. It reconciles in the test's
loop when told (``settle``), and serves the page on loopback, port 0, as the daemon does.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from prometheus_client import CollectorRegistry

from tests.unit.fake_cell import FakeCapability, FakeServer, FakeWorld, endpoint
from wired.controller.reconciler import PassReport, Reconciler
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.observability.http import ControlServer
from wired.spec import load_spec
from wired.spec.desired import desired_from_loaded
from wired.web import CellSource, EditPolicy, LayoutStore, RecentEvents, page_routes

SIDES = ("NORTH", "SOUTH", "EAST", "WEST")


def lab_wires(prefix: str) -> list[tuple[str, str]]:
    """The lab cell's eight wires, as config/factory-in-a-box.yaml has them."""
    p = prefix
    return [
        (f"{p}turntable1/WEST_CLIENT", f"{p}input1/SyncServer"),
        (f"{p}turntable1/NORTH_CLIENT", f"{p}plotter1/SyncServer"),
        (f"{p}turntable1/SOUTH_CLIENT", f"{p}plotter2/SyncServer"),
        (f"{p}turntable1/EAST_CLIENT", f"{p}turntable2/WEST_SERVER"),
        (f"{p}turntable2/WEST_CLIENT", f"{p}turntable1/EAST_SERVER"),
        (f"{p}turntable2/NORTH_CLIENT", f"{p}plotter3/SyncServer"),
        (f"{p}turntable2/SOUTH_CLIENT", f"{p}plotter4/SyncServer"),
        (f"{p}turntable2/EAST_CLIENT", f"{p}output1/SyncServer"),
    ]


def lab_servers(prefix: str) -> dict[str, FakeServer]:
    """The eight machines of one lab cell, unwired."""
    servers: dict[str, FakeServer] = {}
    for name in ("input1", "output1", "plotter1", "plotter2", "plotter3", "plotter4"):
        sync = {"SyncServer": FakeCapability("SyncServer", provided=True, max_wirings=1)}
        servers[prefix + name] = FakeServer(prefix + name, sync, rewirable=False)
    for name in ("turntable1", "turntable2"):
        caps = {f"{s}_CLIENT": FakeCapability(f"{s}_CLIENT", provided=False) for s in SIDES}
        caps |= {
            f"{s}_SERVER": FakeCapability(f"{s}_SERVER", provided=True, max_wirings=1)
            for s in SIDES
        }
        servers[prefix + name] = FakeServer(prefix + name, caps)
    return servers


def spec_of(
    copies: int, *, groups: bool, positions: Mapping[int, tuple[int, int]] | None = None
) -> str:
    """The spec of ``copies`` lab cells (``c000-`` ...), each cell a group if ``groups``; the
    turntable1 of a cell in ``positions`` (its index: row, column) with that position hint."""
    lines = ["apiVersion: wired/v1", "kind: WiringSpec", "metadata: {name: line}", "servers:"]
    for index in range(copies):
        prefix = f"c{index:03d}-" if copies > 1 else ""
        group = f", group: c{index:03d}" if groups else ""
        for name in lab_servers(prefix):
            hint = ""
            if positions and index in positions and name.endswith("turntable1"):
                row, column = positions[index]
                hint = f", position: {{row: {row}, column: {column}}}"
            lines.append(f'  {name}: {{endpoint: "{endpoint(name)}"{group}{hint}}}')
    lines.append("wires:")
    for index in range(copies):
        prefix = f"c{index:03d}-" if copies > 1 else ""
        lines += [f"  - {{required: {r}, provided: {p}}}" for r, p in lab_wires(prefix)]
    lines.append("policy: {prune: true}")
    return "\n".join(lines) + "\n"


class FleetPage:
    """The page over ``copies`` fake lab cells; ``url`` once started."""

    def __init__(
        self,
        tmp_path: Path,
        *,
        copies: int,
        groups: bool = True,
        positions: Mapping[int, tuple[int, int]] | None = None,
    ) -> None:
        servers: dict[str, FakeServer] = {}
        for index in range(copies):
            servers |= lab_servers(f"c{index:03d}-" if copies > 1 else "")
        self.world = FakeWorld(servers)
        self.spec = tmp_path / "spec.yaml"
        self.spec.write_text(spec_of(copies, groups=groups, positions=positions))
        self.loaded = load_spec(self.spec)
        self.desired = desired_from_loaded(self.loaded)
        self.reconciler = Reconciler(
            observer=self.world, effector=self.world, queue=RetryBook(clock=time.monotonic)
        )
        self.book = StatusBook(name="line")
        self.report: PassReport | None = None
        self.recent = RecentEvents()
        self.layouts = LayoutStore()
        """The layouts the daemon keeps for its pages (cleared: a daemon that kept none)."""
        source = CellSource(
            status=self.status,
            report=lambda: self.report,
            desired=lambda: self.desired,
            loaded=lambda: self.loaded,
            generation=lambda: 1,
            recent=self.recent,
        )
        self.control = ControlServer(
            registry=CollectorRegistry(),
            health=lambda: True,
            ready=lambda: True,
            status=lambda: {},
            port=0,
            routes=page_routes(
                source=source,
                policy=EditPolicy(allowed=False),
                spec_path=self.spec,
                emit=lambda *_, **__: None,
                layouts=self.layouts,
            ),
        )

    def status(self) -> dict[str, Any]:
        """The status document, with every server up unless the fake world says otherwise."""
        document = dict(self.book.document())
        document["servers"] = {
            name: {"endpoint": endpoint(name), "up": server.up}
            for name, server in self.world.servers.items()
        }
        return document

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.control.port}"

    async def settle(self) -> PassReport:
        """One pass: the report and the status the page reads are this pass's."""
        report = await self.reconciler.reconcile(self.desired)
        self.book.record(report, self.desired, now=time.time())
        self.report = report
        for step in report.applied:
            self.recent.record(
                "info",
                "wire.applied",
                {"required": str(step.action.target), "action": step.action.describe()},
            )
        return report

    async def __aenter__(self) -> FleetPage:
        await self.settle()
        await self.settle()
        await self.control.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.control.stop()
