"""Routing and the correct wiring plan of a topology, and copies for scale. Pure functions."""

from __future__ import annotations

import pytest

from wired.sim.deck import Reservation
from wired.sim.incidents import IncidentLog
from wired.sim.link import Link
from wired.sim.physics import Physics
from wired.sim.protocol import Leg, Pallet, Side
from wired.sim.right_wiring import PlannedWire, correct_wiring
from wired.sim.routing import Layout, WiredSide, next_plotter, onward_route, route, wired_layout
from wired.sim.scale import replicate
from wired.sim.topology import Timing, default_topology_path, load_topology, pallet_routes_of
from wired.sim.transport import Network, Transport
from wired.sim.turntable import Turntable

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


def _wired(*pairs: tuple[str, Side, str, str]) -> list[WiredSide]:
    return [WiredSide(*pair) for pair in pairs]


DEFAULT_WIRES = _wired(
    ("turntable1", W, "input1", "SyncServer"),
    ("turntable1", N, "plotter1", "SyncServer"),
    ("turntable1", S, "plotter2", "SyncServer"),
    ("turntable1", E, "turntable2", "WEST_SERVER"),
    ("turntable2", N, "plotter3", "SyncServer"),
    ("turntable2", E, "output1", "SyncServer"),
)
OCCUPIED = frozenset(f"{t}/{s.value}" for t in ("turntable1", "turntable2") for s in (N, E, S, W))
TURNTABLES = frozenset({"turntable1", "turntable2"})


def test_wired_layout_places_machines_where_their_wires_lead() -> None:
    """A side leads to what its wire names; one wire of a link serves both directions."""
    layout = wired_layout(DEFAULT_WIRES, turntables=TURNTABLES, occupied=OCCUPIED)
    assert layout.places["plotter2"] == ("turntable1", S)
    assert "plotter4" not in layout.places  # nobody wired it
    assert layout.links[("turntable2", W)] == ("turntable1", E)


def test_a_side_where_nothing_stands_routes_nowhere() -> None:
    """A wire from a side whose presence sensor sees nothing there is not a way."""
    occupied = OCCUPIED - {"turntable1/SOUTH"}
    layout = wired_layout(DEFAULT_WIRES, turntables=TURNTABLES, occupied=occupied)
    assert "plotter2" not in layout.places


def test_onward_route_follows_the_wires_not_the_file() -> None:
    """plotter2 wired at turntable2/SOUTH instead: the route to it crosses both turntables."""
    wires = [w for w in DEFAULT_WIRES if w.remote_machine != "plotter2"]
    wires.append(WiredSide("turntable2", S, "plotter2", "SyncServer"))
    layout = wired_layout(wires, turntables=TURNTABLES, occupied=OCCUPIED)
    assert onward_route(layout, ("turntable1", W), "plotter2", ["output1"]) == (
        Leg("turntable1", W, E),
        Leg("turntable2", W, S),
        Leg("turntable2", S, E),
    )
    with pytest.raises(ValueError, match="no wired way to plotter4"):
        onward_route(layout, ("turntable1", W), "plotter4", ["output1"])


def _transport(wires: list[WiredSide]) -> Transport:
    network = Network(
        wired=wires,
        turntables=TURNTABLES,
        occupied=OCCUPIED,
        plotters=["plotter1", "plotter2", "plotter3", "plotter4"],
        outputs=["output1"],
    )
    return Transport(lambda: network)


def test_an_unwired_plotter_gets_no_work() -> None:
    """Only plotters with a wired way there and back are reachable from the input station."""
    transport = _transport(DEFAULT_WIRES)
    assert transport.reachable("input1") == ["plotter1", "plotter2", "plotter3"]
    assert transport.plan("input1", "plotter4") is None


def test_a_pallet_whose_plotter_is_out_of_reach_goes_to_the_next_one() -> None:
    """At a turntable an undrawn pallet for an unwired plotter is routed to the next plotter."""
    transport = _transport(DEFAULT_WIRES)
    pallet = Pallet("input1-00001", "plotter4", ())
    routed = transport.onward("turntable1", W, pallet)
    assert routed is not None
    assert (routed.plotter, routed.leg) == ("plotter1", 0)
    assert routed.next_exit("turntable1", W) is N
    drawn = Pallet("input1-00002", "plotter2", (), drawn=True)
    back = transport.onward("turntable1", S, drawn)
    assert back is not None
    assert back.route == (Leg("turntable1", S, E), Leg("turntable2", W, E))


def test_every_way_on_is_offered_the_preferred_first() -> None:
    """Options of an undrawn pallet: its own plotter first, then each reachable one in turn."""
    transport = _transport(DEFAULT_WIRES)
    pallet = Pallet("input1-00001", "plotter2", ())
    ways = list(transport.options("turntable1", W, pallet))
    assert [w.plotter for w in ways] == ["plotter2", "plotter3", "plotter1"]
    assert [w.route[0].exit for w in ways] == [S, E, N]
    drawn = Pallet("input1-00002", "plotter2", (), drawn=True)
    assert len(list(transport.options("turntable1", S, drawn))) == 1


def _deck_with_a_pallet_for_removed_plotter2(
    accepting: set[Side],
) -> tuple[Turntable, list[Side], Pallet]:
    """turntable1 holding a pallet for plotter2 (unwired now), its exit SOUTH unreserved;
    each other side's neighbour accepts a LOAD only if in ``accepting``."""
    wires = [w for w in DEFAULT_WIRES if w.remote_machine != "plotter2"]
    turntable = Turntable(
        machine_id="turntable1",
        timing=Timing(),
        physics=Physics(Layout.of({})),
        incidents=IncidentLog(),
        transport=_transport(wires),
    )
    asked: list[Side] = []
    for side in (N, E, S, W):

        async def reserve(pallet: Pallet, side: Side = side) -> Reservation | None:
            asked.append(side)
            if side not in accepting:
                return None
            link = Link(endpoint="opc.tcp://127.0.0.1:1", members={}, timeout=1.0)
            return Reservation(link, f"token-{side.value}", f"turntable1/{side.value}", 0.0)

        turntable.sides[side].reserve = reserve  # type: ignore[method-assign]
    route = (Leg("turntable1", W, S), Leg("turntable1", S, E), Leg("turntable2", W, E))
    pallet = Pallet("input1-00001", "plotter2", route, leg=1)
    turntable.platform.load(pallet, S, None)
    return turntable, asked, pallet


async def test_a_rerouted_pallet_takes_only_a_way_that_accepts_it_now() -> None:
    """The first way on (plotter3, EAST) refuses, so the deck reserves the next (plotter1)."""
    turntable, asked, _ = _deck_with_a_pallet_for_removed_plotter2({N})
    assert await turntable.reroute_deck()
    assert asked == [E, N]
    assert turntable.platform.exit is N
    assert turntable.platform.pallet is not None
    assert turntable.platform.pallet.plotter == "plotter1"
    assert turntable.platform.reservation is not None
    assert turntable.platform.reservation.token == "token-NORTH"


async def test_a_pallet_no_way_accepts_stays_where_it_was_going() -> None:
    """No neighbour accepts it now: the deck keeps its pallet and exit, holds no reservation."""
    turntable, asked, pallet = _deck_with_a_pallet_for_removed_plotter2(set())
    assert not await turntable.reroute_deck()
    assert asked == [E, N]
    assert turntable.platform.pallet is pallet
    assert turntable.platform.exit is S
    assert turntable.platform.reservation is None
