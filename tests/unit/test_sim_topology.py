"""Topology files: the default one loads; every kind of mistake names its field and line."""

from __future__ import annotations

from pathlib import Path

import pytest

from wired.sim.topology import (
    Kind,
    TopologyError,
    default_topology_path,
    load_topology,
    parse_topology,
)

VALID = """\
name: small
machines:
  - {id: in1, kind: input_station, port: 4840}
  - {id: p1, kind: plotter, port: 4841}
  - {id: out1, kind: output_station, port: 4842}
  - {id: t1, kind: turntable, port: 4843}
layout:
  t1:
    WEST: in1
    NORTH: p1
    EAST: out1
"""


def error_of(text: str) -> str:
    """The message of the TopologyError that parsing ``text`` raises."""
    with pytest.raises(TopologyError) as caught:
        parse_topology(text, source="t.yaml")
    return str(caught.value)


def test_default_topology_is_the_papers_cell() -> None:
    """The shipped default has two turntables, four plotters and one station of each kind."""
    topology = load_topology(default_topology_path())
    kinds = [machine.kind for machine in topology.machines]
    assert kinds.count(Kind.TURNTABLE) == 2
    assert kinds.count(Kind.PLOTTER) == 4
    assert kinds.count(Kind.INPUT_STATION) == kinds.count(Kind.OUTPUT_STATION) == 1
    assert topology.layout["turntable1"]["EAST"] == "turntable2/WEST"
    assert all(machine.port is not None and machine.port < 32768 for machine in topology.machines)


def test_small_topology_parses_with_defaults() -> None:
    """Timing and routing get their defaults; the plotter order is the file order."""
    topology = parse_topology(VALID)
    assert topology.timing.plot == 0.2
    assert topology.plotter_order == ["p1"]


def test_unknown_field_is_named_with_its_line() -> None:
    """An unknown key is refused (extra fields are forbidden), with its path and line."""
    text = VALID.replace(
        "  - {id: p1, kind: plotter, port: 4841}", "  - {id: p1, kind: plotter, colour: red}"
    )
    assert "t.yaml: machines[1].colour (line 4): Extra inputs are not permitted" in error_of(text)


def test_unknown_kind_is_named() -> None:
    """A machine kind that does not exist names machines[i].kind."""
    assert "machines[0].kind (line 3)" in error_of(VALID.replace("input_station", "robot"))


def test_bad_side_is_named() -> None:
    """A side that is not NORTH, EAST, SOUTH or WEST names the layout entry."""
    assert "layout.t1.UP" in error_of(VALID.replace("NORTH: p1", "UP: p1"))


def test_unknown_neighbour_is_named() -> None:
    """A neighbour that is not a machine of the file names layout.<turntable>.<side>."""
    message = error_of(VALID.replace("NORTH: p1", "NORTH: p9"))
    assert "layout.t1.NORTH (line 10): 'p9' is not a machine" in message


def test_duplicate_ids_and_ports_are_named() -> None:
    """Two machines with one id, or one port, are both refused at the second machine."""
    message = error_of(
        VALID.replace("{id: p1, kind: plotter, port: 4841}", "{id: in1, kind: plotter, port: 4840}")
    )
    assert "machines[1].id" in message
    assert "machines[1].port" in message


def test_unplaced_machine_is_named() -> None:
    """A plotter that stands at no turntable side is refused."""
    message = error_of(VALID.replace("    NORTH: p1\n", ""))
    assert "machines[1].id (line 4): p1 stands at no turntable side" in message


def test_one_sided_turntable_link_is_refused() -> None:
    """A turntable link must be written on both turntables, facing each other."""
    text = VALID + "    SOUTH: t2/NORTH\n" + "  t2: {}\n"
    text = text.replace("  - {id: t1,", "  - {id: t2, kind: turntable}\n  - {id: t1,")
    assert "layout.t1.SOUTH" in error_of(text)
    assert "must face t1/SOUTH back" in error_of(text)


def test_unreachable_plotter_is_refused() -> None:
    """A plotter on a turntable that no link joins to the stations has no route."""
    text = (
        VALID.replace(
            "  - {id: t1,",
            "  - {id: p2, kind: plotter}\n  - {id: t2, kind: turntable}\n  - {id: t1,",
        )
        + "  t2:\n    NORTH: p2\n"
    )
    message = error_of(text)
    assert "layout (line 9): p2 from in1: no turntable path from t1 to t2" in message


def test_routing_must_name_plotters() -> None:
    """routing.plotters may only list plotters of the file."""
    message = error_of(VALID + "routing:\n  plotters: [p1, t1]\n")
    assert "routing.plotters[1] (line 13): 't1' is not a plotter" in message


def test_invalid_yaml_and_missing_file_are_errors(tmp_path: Path) -> None:
    """Broken YAML and an unreadable file are TopologyErrors too."""
    assert "not valid YAML" in error_of("machines: [")
    with pytest.raises(TopologyError, match="cannot read"):
        load_topology(tmp_path / "absent.yaml")
