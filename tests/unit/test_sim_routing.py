"""Routing and the correct wiring plan of a topology, and copies for scale. Pure functions."""

from __future__ import annotations

import pytest

from wired.sim.plan import PlannedWire, correct_wiring
from wired.sim.protocol import Leg, Pallet, Side
from wired.sim.routing import Layout, next_plotter, route
from wired.sim.scale import replicate
from wired.sim.topology import default_topology_path, load_topology, pallet_routes_of

N, E, S, W = Side.NORTH, Side.EAST, Side.SOUTH, Side.WEST


@pytest.fixture(scope="module")
def default() -> object:
    """The default topology."""
    return load_topology(default_topology_path())


def test_route_to_plotter3_crosses_both_turntables_and_comes_back(default: object) -> None:
    """plotter3: turntable1 WEST->EAST, turntable2 WEST->NORTH, then NORTH->EAST to output."""
    routes = pallet_routes_of(default)  # type: ignore[arg-type]
    assert routes[("input1", "plotter3")] == (
        Leg("turntable1", W, E),
        Leg("turntable2", W, N),
        Leg("turntable2", N, E),
    )
    assert routes[("input1", "plotter1")] == (
        Leg("turntable1", W, N),
        Leg("turntable1", N, E),
        Leg("turntable2", W, E),
    )


def test_route_finds_the_shortest_path_over_three_turntables() -> None:
    """Breadth-first: from a's WEST to c's SOUTH via b, entering each at the linked side."""
    layout = Layout.of(
        {
            "a": {W: "in", E: "b/WEST"},
            "b": {W: "a/EAST", N: "c/SOUTH"},
            "c": {S: "b/NORTH", E: "p"},
        }
    )
    assert route(layout, ("a", W), ("c", E)) == (Leg("a", W, E), Leg("b", W, N), Leg("c", S, E))
    with pytest.raises(ValueError, match="no turntable path"):
        route(Layout.of({"a": {W: "in"}, "z": {N: "p"}}), ("a", W), ("z", N))


def test_layout_says_who_faces_whom(default: object) -> None:
    """Positions face each other both ways; an empty side faces nothing."""
    layout = Layout.of(default.layout)  # type: ignore[attr-defined]
    assert layout.facing("plotter3") == "turntable2/NORTH"
    assert layout.facing("turntable2/NORTH") == "plotter3"
    assert layout.facing("turntable1/EAST") == "turntable2/WEST"
    assert layout.facing("nowhere/NORTH") is None


def test_pallet_knows_its_next_exit_per_leg() -> None:
    """A pallet leaves a turntable by its current leg's exit, only if it entered as planned."""
    pallet = Pallet("x", "plotter3", (Leg("t1", W, E), Leg("t2", W, N)))
    assert pallet.next_exit("t1", W) is E
    assert pallet.next_exit("t1", N) is None
    assert pallet.next_exit("t2", W) is None
    assert pallet.advanced().next_exit("t2", W) is N
    assert pallet.advanced().advanced().next_exit("t2", W) is None


def test_round_robin_cycles_through_the_order() -> None:
    """next_plotter goes round the order and starts at the first one."""
    order = ["p1", "p2", "p3"]
    assert next_plotter(order, None) == "p1"
    assert [next_plotter(order, p) for p in order] == ["p2", "p3", "p1"]
    assert next_plotter(order, "gone") == "p1"


def test_correct_plan_wires_every_faced_side(default: object) -> None:
    """Eight wires: each side to its machine's SyncServer, the link both ways to _SERVERs."""
    plan = correct_wiring(default)  # type: ignore[arg-type]
    assert len(plan) == 8
    assert PlannedWire("turntable1", "EAST_CLIENT", "turntable2", "WEST_SERVER") in plan
    assert PlannedWire("turntable2", "WEST_CLIENT", "turntable1", "EAST_SERVER") in plan
    assert PlannedWire("turntable1", "WEST_CLIENT", "input1", "SyncServer") in plan
    assert PlannedWire("turntable2", "EAST_CLIENT", "output1", "SyncServer") in plan
    assert str(plan[0]) == "turntable1.NORTH_CLIENT -> plotter1.SyncServer"


def test_replicas_have_distinct_ids_and_port_blocks(default: object) -> None:
    """Copies prefix every id, keep their own layout and take consecutive blocks of ports."""
    one, two = replicate(default, 2, base_port=10000)  # type: ignore[arg-type]
    assert one.machines[0].id == "c000-input1"
    assert two.layout["c001-turntable1"][E] == "c001-turntable2/WEST"
    ports = [m.port for m in (*one.machines, *two.machines)]
    assert ports == list(range(10000, 10016))
    assert two.plotter_order[0] == "c001-plotter1"
    assert replicate(default, 1)[0].machines[0].port is None  # type: ignore[arg-type]
