"""wired.sim.changes: the edits of a live cell's topology and what they mean. Pure."""

from __future__ import annotations

import pytest

from wired.sim import changes
from wired.sim.protocol import Side
from wired.sim.topology import (
    Kind,
    Topology,
    TopologyError,
    default_topology_path,
    load_topology,
    topology_from_data,
)


@pytest.fixture
def lab() -> Topology:
    """The shipped lab cell."""
    return load_topology(default_topology_path())


def test_same_topology_is_no_change(lab: Topology) -> None:
    """A topology compared with itself changes nothing."""
    found = changes.diff(lab, lab)
    assert not found
    assert found.lines(lab) == []


def test_added_plotter_stands_on_the_free_side_and_joins_the_order(lab: Topology) -> None:
    """A plotter added at a free side stands there and is last in the round robin."""
    without = changes.removed(lab, "plotter4")
    new = changes.added(without, "plotter5", Kind.PLOTTER, at="turntable2/SOUTH", port=4848)
    assert new.layout["turntable2"][Side.SOUTH] == "plotter5"
    assert new.plotter_order[-1] == "plotter5"
    assert new.machine("plotter5").port == 4848
    found = changes.diff(without, new)
    assert found.added == ("plotter5",)
    assert found.relinked
    assert found.lines(new) == ["added plotter5 (plotter) at turntable2/SOUTH"]


def test_added_turntable_is_linked_both_ways(lab: Topology) -> None:
    """A turntable added facing another's free side: both sides name each other."""
    without = changes.removed(lab, "plotter2")
    new = changes.added(without, "turntable3", Kind.TURNTABLE, sides={"NORTH": "turntable1/SOUTH"})
    assert new.layout["turntable3"][Side.NORTH] == "turntable1/SOUTH"
    assert new.layout["turntable1"][Side.SOUTH] == "turntable3/NORTH"
    assert changes.place(new, "turntable3") == "NORTH facing turntable1/SOUTH"


def test_adding_at_an_occupied_side_is_refused(lab: Topology) -> None:
    """Two machines cannot stand at one side: the edit names the side and who is there."""
    with pytest.raises(TopologyError, match="plotter2 stands there"):
        changes.added(lab, "plotter5", Kind.PLOTTER, at="turntable1/SOUTH")


def test_removed_plotter_leaves_its_side_and_the_order(lab: Topology) -> None:
    """A removed plotter is off the layout and out of the round robin."""
    new = changes.removed(lab, "plotter2")
    assert Side.SOUTH not in new.layout["turntable1"]
    assert "plotter2" not in new.plotter_order
    found = changes.diff(lab, new)
    assert found.removed == ("plotter2",)
    assert found.added == ()
    assert found.lines(new) == ["removed plotter2"]


def test_removing_an_unknown_machine_raises(lab: Topology) -> None:
    """Removing a machine the cell does not have is an error, not a no-op."""
    with pytest.raises(KeyError):
        changes.removed(lab, "plotter9")


def test_replaced_machine_takes_the_old_ones_place_and_turn(lab: Topology) -> None:
    """The new id stands where the old one stood, in its round-robin slot, on its own port."""
    new = changes.replaced(lab, "plotter2", "plotter5", port=4848)
    assert new.layout["turntable1"][Side.SOUTH] == "plotter5"
    assert new.plotter_order.index("plotter5") == lab.plotter_order.index("plotter2")
    assert new.machine("plotter5").port == 4848
    found = changes.diff(lab, new)
    assert (found.added, found.removed, found.moved) == (("plotter5",), ("plotter2",), ())


def test_replaced_turntable_keeps_its_links(lab: Topology) -> None:
    """A replaced turntable's sides, and its neighbours' links to it, name the new id."""
    new = changes.replaced(lab, "turntable2", "turntable9")
    assert new.layout["turntable9"][Side.WEST] == "turntable1/EAST"
    assert new.layout["turntable1"][Side.EAST] == "turntable9/WEST"
    assert "turntable2" not in new.layout


def test_moved_plotter_is_a_move_not_a_replacement(lab: Topology) -> None:
    """A plotter carried to a free side is moved (restarted), neither added nor removed."""
    without = changes.removed(lab, "plotter4")
    new = changes.moved(without, "plotter2", "turntable2/SOUTH")
    assert new.layout["turntable2"][Side.SOUTH] == "plotter2"
    assert Side.SOUTH not in new.layout["turntable1"]
    found = changes.diff(without, new)
    assert found.moved == ("plotter2",)
    assert found.restarted == ("plotter2",)
    assert not found.added
    assert not found.removed
    assert found.lines(new) == ["moved plotter2 to turntable2/SOUTH"]


def test_a_turntable_cannot_be_moved(lab: Topology) -> None:
    """Moving a turntable is refused: remove and add it instead."""
    with pytest.raises(TopologyError, match="remove and add"):
        changes.moved(lab, "turntable1", "turntable2/SOUTH")


def test_variant_is_a_restart_with_the_new_type(lab: Topology) -> None:
    """A new sync type is a variant change: restarted once, nothing moves."""
    new = changes.with_variant(lab, "plotter3", "pallet-sync:2")
    assert new.machine("plotter3").sync == "pallet-sync:2"
    found = changes.diff(lab, new)
    assert found.variants == ("plotter3",)
    assert found.restarted == ("plotter3",)
    assert not found.relinked
    assert found.lines(new) == ["plotter3 is now pallet-sync:2"]


def test_moved_and_changed_variant_restarts_once(lab: Topology) -> None:
    """A machine both moved and of a new variant is restarted once."""
    without = changes.removed(lab, "plotter4")
    new = changes.with_variant(
        changes.moved(without, "plotter2", "turntable2/SOUTH"), "plotter2", "pallet-sync:2"
    )
    assert changes.diff(without, new).restarted == ("plotter2",)


def test_a_machine_cannot_change_its_kind(lab: Topology) -> None:
    """The same id as another kind is refused: a replacement needs a new id."""
    data = lab.model_dump(mode="json", exclude_none=True)
    for entry in data["machines"]:
        if entry["id"] == "plotter1":
            entry["kind"] = Kind.OUTPUT_STATION.value
    data["routing"]["plotters"].remove("plotter1")
    other = topology_from_data(data, source="test")
    with pytest.raises(TopologyError, match="replace it under a new id"):
        changes.diff(lab, other)


def test_layout_only_change_says_so(lab: Topology) -> None:
    """A change of links alone (no machine added, removed or moved) is one line."""
    found = changes.Diff(relinked=True)
    assert found
    assert found.lines(lab) == ["the layout changed"]
