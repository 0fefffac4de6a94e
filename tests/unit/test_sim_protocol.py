"""The pallet-sync messages, incident aggregation and the status text. Pure."""

from __future__ import annotations

import pytest

from wired.sim.cli import parse
from wired.sim.incidents import IncidentKind, IncidentLog
from wired.sim.protocol import SYNC, Leg, Pallet, Reason, Reply, ReplyStatus, Side, machine_of
from wired.sim.status import CellView, MachineView, SideView, render


def test_sync_capability_defines_state_initiate_and_start() -> None:
    """The capability definition names the three members a consumer needs."""
    assert [(m.browse_name, m.kind.value) for m in SYNC.members] == [
        ("State", "Variable"),
        ("Initiate", "Method"),
        ("Start", "Method"),
    ]


def test_pallet_and_reply_survive_json() -> None:
    """A pallet record and a result decode to what was encoded."""
    pallet = Pallet("in-1", "p3", (Leg("t1", Side.WEST, Side.EAST),), leg=1, drawn=True)
    assert Pallet.decode(pallet.encode()) == pallet
    reply = Reply(ReplyStatus.READY, token="p3-7", pallet=pallet)
    assert Reply.decode(reply.encode()) == reply
    refused = Reply.refused(Reason.CONFLICT, "two robots")
    assert Reply.decode(refused.encode()) == refused
    assert not refused.waiting
    assert Reply.refused(Reason.BUSY, "later").waiting


@pytest.mark.parametrize(
    "text",
    [
        "",
        "[]",
        '{"id": "x"}',
        '{"id": "", "plotter": "p", "route": []}',
        '{"id": "x", "plotter": "p", "route": [["t", "UP", "EAST"]]}',
    ],
)
def test_malformed_pallet_records_are_value_errors(text: str) -> None:
    """Anything that is not a complete pallet record raises ValueError."""
    with pytest.raises(ValueError, match="pallet"):
        Pallet.decode(text)


def test_reply_decoding_rejects_nonsense() -> None:
    """A result without a known status raises ValueError."""
    with pytest.raises(ValueError, match="handover result"):
        Reply.decode('{"status": "MAYBE"}')


def test_machine_of_a_position() -> None:
    """The machine part of a position is what precedes the slash."""
    assert machine_of("turntable1/NORTH") == "turntable1"
    assert machine_of("plotter1") == "plotter1"


def test_incidents_aggregate_repeats() -> None:
    """The same kind, machine and subject count up in one incident; totals count all."""
    log = IncidentLog()
    log.report(IncidentKind.CONFLICT, "p1", "t2/NORTH", "first")
    log.report(IncidentKind.CONFLICT, "p1", "t2/NORTH", "second")
    log.report(IncidentKind.WRONG_WIRE, "p1", "t1/SOUTH", "wrong")
    [conflict] = log.incidents(IncidentKind.CONFLICT)
    assert (conflict.count, conflict.message) == (2, "second")
    assert log.total[IncidentKind.CONFLICT] == 2
    assert len(log.incidents()) == 2
    assert str(conflict) == "conflict at p1: second (x2)"


def test_status_shows_counts_machines_and_side_wires() -> None:
    """The status block has a summary, one line per machine and one per turntable side."""
    view = CellView(
        name="cell",
        machines=(
            MachineView("plotter1", "plotter", True, "BUSY drawing x"),
            MachineView(
                "t1",
                "turntable",
                False,
                "free",
                (SideView("NORTH", "plotter1.SyncServer", "IDLE: ok"),),
            ),
        ),
        started=3,
        in_flight=1,
        finished=2,
        finished_per_plotter={"plotter1": 2},
        rejected=0,
        conflicts=1,
        incidents=("conflict at plotter1: two robots",),
    )
    text = render(view, elapsed=1.0)
    assert "cell: started 3, in flight 1, finished 2 (plotter1=2), rejected 0, conflicts 1" in text
    assert "plotter1  BUSY drawing x" in text
    assert "t1        STOPPED" in text
    assert "NORTH -> plotter1.SyncServer" in text
    assert text.splitlines()[-1] == "  ! conflict at plotter1: two robots"


def test_command_line_parsing() -> None:
    """Options map to fields; ports default to none asked; a bad duration is a usage error."""
    options = parse(["cell.yaml", "--ports", "fixed", "--wire", "--duration", "5"])
    assert (str(options.topology), options.ports, options.wire, options.duration) == (
        "cell.yaml",
        "fixed",
        True,
        5.0,
    )
    assert parse([]).ports is None  # the topology decides (tests/unit/test_sim_cli.py)
    with pytest.raises(SystemExit) as caught:
        parse(["--duration", "-1"])
    assert caught.value.code == 2
