"""Micro-benchmark of the pure planner (a measurement, not a test): cost per change, not per fleet.

    PYTHONPATH=. .venv/bin/python bench/planner.py [--copies 25,250,1250]

Cells are copies of the lab cell, built without servers: each copy is 8 servers (an input
and an output station, 4 plotters with MaxWirings 1, 2 turntables with 4 sides each, every
side a required ``*_CLIENT`` and an exclusive provided ``*_SERVER``, the turntables with a
Wiring endpoint) and the 8 wires of ``config/factory-in-a-box.yaml``; prune is on. The
discovered ``Cell`` is read into an ``Actual`` by ``actual_from_cell`` as the daemon does.

For each size: ``actual_from_cell``; ``plan`` of commissioning from zero (nothing wired);
``judge`` and ``advise`` of that plan; ``plan`` of the converged cell; and the incremental
case, one turntable side's wire removed in the converged cell, planned for the whole cell
and for its component only (``wired.model.keys``: the index is built once per cell, the
component's plan is what a repair costs). Each figure is the best of repeated runs (at
least 3, for about a second), garbage collection on, the discovered cell alive as in the
daemon.
Ratios are against a baseline measured in the same run: the one-copy lab cell (8 servers),
per server, so that 1.0 means "linear in the cell" whatever the machine's speed.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from collections.abc import Callable

from wired.contract import Dialect
from wired.model.actual import Actual, actual_from_cell
from wired.model.advice import advise
from wired.model.cell import Actor, Capability, Cell, Server, Summary, WiringEndpoint
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.plan import apply, plan
from wired.model.verdict import judge

SYNC = "urn:factory-in-a-box:sync"
NAMESPACES = ("http://opcfoundation.org/UA/", "urn:factory-in-a-box")
SIDES = ("NORTH", "EAST", "SOUTH", "WEST")
LAB_WIRES = (
    ("turntable1/WEST_CLIENT", "input1/SyncServer"),
    ("turntable1/NORTH_CLIENT", "plotter1/SyncServer"),
    ("turntable1/SOUTH_CLIENT", "plotter2/SyncServer"),
    ("turntable1/EAST_CLIENT", "turntable2/WEST_SERVER"),
    ("turntable2/WEST_CLIENT", "turntable1/EAST_SERVER"),
    ("turntable2/NORTH_CLIENT", "plotter3/SyncServer"),
    ("turntable2/SOUTH_CLIENT", "plotter4/SyncServer"),
    ("turntable2/EAST_CLIENT", "output1/SyncServer"),
)


def endpoint(server: str) -> str:
    return f"opc.tcp://{server}.cell.local:4840"


def _capability(server: str, cap: str, *, provided: bool, max_wirings: int | None) -> Capability:
    return Capability(
        id=cap,
        type=SYNC,
        provided=provided,
        max_wirings=max_wirings,
        dialect=Dialect.NATIVE,
        node_id=f"ns=1;s={cap}",
        browse_path=f"/Objects/{server}/Capabilities/{cap}",
        lists_wires=True,
    )


def _server(name: str, capabilities: list[Capability], *, wiring: bool) -> Server:
    endpoint_ = None
    if wiring:
        capabilities = [
            *capabilities,
            Capability(
                id="Wiring",
                type="urn:wired:wiring",
                provided=True,
                dialect=Dialect.NATIVE,
                node_id="ns=1;s=Wiring",
                browse_path=f"/Objects/{name}/Capabilities/Wiring",
            ),
        ]
        endpoint_ = WiringEndpoint(capability_id="Wiring", methods=("ClearWiring", "SetWiring"))
    actor = Actor(
        node_id=f"ns=1;s={name}",
        browse_path=f"/Objects/{name}",
        display_name=name,
        capabilities=tuple(capabilities),
        wiring=endpoint_,
    )
    return Server(endpoint=endpoint(name), reachable=True, actors=(actor,), namespaces=NAMESPACES)


def lab_cells(copies: int) -> tuple[Desired, Cell]:
    """The spec and the discovered cell (nothing wired) of ``copies`` copies of the lab cell."""
    servers: list[Server] = []
    endpoints: dict[str, str] = {}
    wires: list[DesiredWire] = []
    for index in range(copies):
        prefix = f"c{index:04d}-"
        for station in ("input1", "output1"):
            limit = None if station == "input1" else 1
            servers.append(
                _server(
                    prefix + station,
                    [_capability(prefix + station, "SyncServer", provided=True, max_wirings=limit)],
                    wiring=False,
                )
            )
        for i in range(1, 5):
            name = f"{prefix}plotter{i}"
            servers.append(
                _server(
                    name,
                    [_capability(name, "SyncServer", provided=True, max_wirings=1)],
                    wiring=False,
                )
            )
        for t in ("turntable1", "turntable2"):
            name = prefix + t
            sides = []
            for side in SIDES:
                sides.append(_capability(name, f"{side}_CLIENT", provided=False, max_wirings=None))
                sides.append(_capability(name, f"{side}_SERVER", provided=True, max_wirings=1))
            servers.append(_server(name, sides, wiring=True))
        for consumer, provider in LAB_WIRES:
            wires.append(DesiredWire(Ref.parse(prefix + consumer), Ref.parse(prefix + provider)))
    for server in servers:
        endpoints[server.actors[0].display_name] = server.endpoint
    summary = Summary(
        servers=len(servers), reachable=len(servers), actors=0, capabilities=0, wires=0, findings=0
    )
    return Desired(endpoints=endpoints, wires=tuple(wires), prune=True), Cell(
        servers=tuple(servers), summary=summary
    )


def best_ms(run: Callable[[], object], *, budget: float = 1.0, at_least: int = 3) -> float:
    """The least wall time of ``run`` in ms, over ``budget`` seconds and ``at_least`` runs:
    on a shared machine, the run the other processes disturbed least."""
    samples: list[float] = []
    started = time.perf_counter()
    while len(samples) < at_least or (
        time.perf_counter() - started < budget and len(samples) < 200
    ):
        t = time.perf_counter()
        run()
        samples.append(time.perf_counter() - t)
    return min(samples) * 1000


def fresh(actual: Actual) -> Actual:
    """The same wiring in a new ``Actual``: no index is built yet, as after a discovery."""
    return Actual(
        capabilities=dict(actual.capabilities),
        wires=dict(actual.wires),
        down=actual.down,
        remembered=actual.remembered,
    )


def converge(desired: Desired, actual: Actual) -> Actual:
    for action in plan(desired, actual).actions:
        actual = apply(actual, action)
    return fresh(actual)


def measure(copies: int, keys: bool) -> dict[str, float]:
    desired, cell = lab_cells(copies)
    row: dict[str, float] = {"servers": len(cell.servers)}
    row["actual_from_cell"] = best_ms(lambda: actual_from_cell(cell, desired))
    zero = actual_from_cell(cell, desired)
    row["plan"] = best_ms(lambda: plan(desired, fresh(zero)))
    commissioning = plan(desired, zero)
    row["actions"] = len(commissioning.actions)
    row["judge"] = best_ms(lambda: judge(desired, zero, commissioning))
    row["advise"] = best_ms(lambda: advise(desired, zero, commissioning))
    converged = converge(desired, zero)
    row["plan_converged"] = best_ms(lambda: plan(desired, fresh(converged)))
    broken_ref = Ref(f"c{copies // 2:04d}-turntable1", "NORTH_CLIENT")
    broken = fresh(converged.with_wires(broken_ref, ()))
    row["incremental_whole"] = best_ms(lambda: plan(desired, fresh(broken)))
    if keys:
        from wired.model.keys import component_index, plan_component

        row["component_index"] = best_ms(lambda: component_index(desired, fresh(broken)))
        index = component_index(desired, broken)
        refs = index.of(broken_ref)
        row["component_size"] = len(refs)
        row["incremental_component"] = best_ms(
            lambda: plan_component(desired, broken, refs, context=index.context)
        )
        row["refresh_changed"], row["refresh_whole"] = refresh_after_one_scan(desired, cell)
    return row


def refresh_after_one_scan(desired: Desired, cell: Cell) -> tuple[float, float]:
    """The controller cache's refresh after one server's scan landed (ms): as it is made
    (what changed: that server's share, the components it reaches), and derived whole
    (``actual_from_cell`` and ``component_index``, which every refresh cost before)."""
    from wired.controller.cache import CellCache
    from wired.model.keys import component_index

    cache = CellCache()
    cache.set_desired(desired)
    names = list(desired.endpoints)
    for name, server in zip(names, cell.servers, strict=True):
        cache.update(name, server)
    cache.refresh()
    scanned = names[len(names) // 2]
    again = cell.servers[len(names) // 2]

    def changed() -> None:
        cache.update(scanned, again.model_copy())  # a new scan: another object, same content
        cache.refresh()

    def whole() -> None:
        component_index(desired, actual_from_cell(cell, desired))

    return best_ms(changed), best_ms(whole)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--copies", default="25,250,1250", help="sizes, in copies of 8 servers")
    args = parser.parse_args()
    keys = importlib.util.find_spec("wired.model.keys") is not None
    baseline = measure(1, keys)
    per_server = baseline["plan"] / baseline["servers"]
    print(
        f"baseline: the lab cell (8 servers): plan {baseline['plan']:.2f} ms"
        f" ({per_server * 1000:.0f} us/server)"
    )
    header = (
        "| servers | actual_from_cell ms | plan from zero ms (actions) | per-server ratio"
        " | judge ms | advise ms | plan converged ms | one wire removed: whole-cell plan ms"
        " | component index ms | component plan ms (refs)"
        " | cache refresh after one scan ms (derived whole) |"
    )
    print(header)
    print("|" + "---|" * header.count(" | ") + "---|")
    for copies in (int(c) for c in args.copies.split(",")):
        row = measure(copies, keys)
        ratio = (row["plan"] / row["servers"]) / per_server
        component = (
            f"{row['component_index']:.1f} | {row['incremental_component']:.2f}"
            f" ({row['component_size']:.0f})"
            f" | {row['refresh_changed']:.2f} ({row['refresh_whole']:.1f})"
            if keys
            else "n/a | n/a | n/a"
        )
        print(
            f"| {row['servers']:.0f} | {row['actual_from_cell']:.1f}"
            f" | {row['plan']:.1f} ({row['actions']:.0f}) | {ratio:.2f}"
            f" | {row['judge']:.1f} | {row['advise']:.1f} | {row['plan_converged']:.1f}"
            f" | {row['incremental_whole']:.1f} | {component} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
