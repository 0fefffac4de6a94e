"""``wired sim``'s choices made before any server starts: ports, and the line for bind errors."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from wired.sim.cli import cannot_listen, fault_lines, parse, ports_of
from wired.sim.topology import default_topology_path, load_topology, parse_topology

WITHOUT_PORTS = """
machines:
  - {id: input1, kind: input_station, port: 4840}
  - {id: output1, kind: output_station}
  - {id: plotter1, kind: plotter, port: 4842}
  - {id: turntable1, kind: turntable, port: 4846}
layout:
  turntable1: {WEST: input1, NORTH: plotter1, EAST: output1}
"""


def test_default_ports_follow_the_topology() -> None:
    """No --ports: the shipped cell's fixed ports; ephemeral when a machine has no port."""
    shipped = load_topology(default_topology_path())
    assert ports_of(parse([]), shipped) == "fixed"
    assert ports_of(parse([]), parse_topology(WITHOUT_PORTS)) == "ephemeral"
    assert ports_of(parse(["--ports", "ephemeral"]), shipped) == "ephemeral"
    assert parse([]).topology == Path(default_topology_path())


def _bind_error(port: int) -> OSError:
    text = f"error while attempting to bind on address ('127.0.0.1', {port}): address in use"
    return OSError(errno.EADDRINUSE, text)


def test_bind_errors_of_several_machines_make_one_line() -> None:
    """Nested groups of asyncio bind errors become one line: every address, the reason once."""
    group = ExceptionGroup(
        "cell", [ExceptionGroup("batch", [_bind_error(4840), _bind_error(4842)])]
    )
    assert cannot_listen(group) == (
        "cannot listen on 127.0.0.1:4840, 127.0.0.1:4842: Address already in use"
    )


def test_an_error_without_an_address_is_said_as_it_is() -> None:
    """An OSError that names no address (no route, no permission) keeps its own text."""
    group = ExceptionGroup("cell", [_bind_error(4840), OSError(errno.EACCES, "no permission")])
    assert cannot_listen(group) == (
        "cannot listen on 127.0.0.1:4840: Address already in use; [Errno 13] no permission"
    )


def test_slow_wiring_and_black_holes_are_parsed_and_told() -> None:
    """--slow-wiring takes seconds or 'hang', --black-hole a port; each gets a status line."""
    options = parse(
        ["--slow-wiring", "turntable2=hang", "--slow-wiring", "turntable1=2.5", "--black-hole", "0"]
    )
    assert options.slow_wiring == (("turntable2", None), ("turntable1", 2.5))
    assert options.black_holes == (0,)
    assert fault_lines(options, ["opc.tcp://127.0.0.1:4848"]) == [
        "  turntable2: Wiring calls hang (never answered)",
        "  turntable1: Wiring calls answer 2.5s late",
        "  black-hole1  opc.tcp://127.0.0.1:4848 (accepts connections, never answers)",
    ]


@pytest.mark.parametrize("value", ["turntable1", "=3", "turntable1=-1", "turntable1=soon", "t=inf"])
def test_a_slow_wiring_that_is_not_machine_equals_seconds_is_a_usage_error(value: str) -> None:
    """A --slow-wiring without a machine, or with a negative or unparsable delay, exits 2."""
    with pytest.raises(SystemExit) as exited:
        parse(["--slow-wiring", value])
    assert exited.value.code == 2
