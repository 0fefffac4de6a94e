"""The plan as text, pinned: each kind of line against a reviewed golden file.

Regenerate after an intended change with WIRED_UPDATE_GOLDEN=1.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

from tests.unit.test_model_plan import cell, desired, facts
from wired.model.actual import Remote
from wired.model.advice import advise
from wired.model.plan import plan
from wired.model.verdict import judge
from wired.render.plan_text import Silent, plan_text

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "plan"


def check(name: str, text: str) -> None:
    path = GOLDEN / name
    if os.environ.get("WIRED_UPDATE_GOLDEN"):
        path.write_text(text + "\n", encoding="utf-8")
    assert text + "\n" == path.read_text(encoding="utf-8")


def test_a_plan_of_every_kind_of_line_reads_as_reviewed() -> None:
    """A missing wire, a rewire, a provider told of its consumer, a removal, a typo'd name,
    a type mismatch, a held wire and a silent server, as one plan text."""
    t1n = facts("t1", "NORTH_CLIENT", provided=False)
    t1s = facts("t1", "SOUTH_CLIENT", provided=False)
    t1e = facts("t1", "EAST_CLIENT", provided=False)
    t1w = facts("t1", "WEST_CLIENT", provided=False)
    t2w = facts("t2", "WEST_SERVER", provided=True, max_wirings=1)
    p1 = facts("p1", "SyncServer", provided=True, max_wirings=1, rewirable=False)
    p2 = facts("p2", "SyncServer", provided=True, max_wirings=1, rewirable=False)
    p4 = facts("p4", "SyncServer", provided=True, type_="urn:test:other", rewirable=False)
    stray = Remote("opc.tcp://t9:4840", "ns=2;s=capability/X", "X")
    a = cell(
        t1n,
        t1s,
        t1e,
        t1w,
        t2w,
        p1,
        p2,
        p4,
        wires={t1s.ref: (p1.remote,), t2w.ref: (stray,)},
        down=frozenset({"p3"}),
    )
    d = desired(
        ("t1/NORTH_CLIENT", "p2/SyncServer"),
        ("t1/SOUTH_CLIENT", "p1/SyncServr"),
        ("t1/EAST_CLIENT", "t2/WEST_SERVER"),
        ("t1/WEST_CLIENT", "p4/SyncServer"),
        servers=("t1", "t2", "p1", "p2", "p3", "p4"),
        prune=True,
    )
    d = replace(
        d, wires=tuple(replace(w, origin=f"cell.yaml:{9 + i}") for i, w in enumerate(d.wires))
    )
    the_plan = plan(d, a)
    verdict = judge(d, a, the_plan)
    silent = [Silent("p3", "opc.tcp://p3:4840", "connection refused (no server listening there)")]
    text = plan_text(
        the_plan,
        title="wired plan: lab (6 servers, 1 unreachable)",
        verdict=verdict,
        silent=silent,
        advice=advise(d, a, the_plan),
    )
    check("every-kind.txt", text)
    assert "(did you mean SyncServer?)" in text.split("Drift no call")[0]
