"""Independent batches of a plan: any interleaving of them keeps break before make."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.unit.test_model_plan import P1, P2, T1N, T1S, Scenario, cell, desired, facts, scenarios
from wired.model.actual import Actual
from wired.model.batches import batches, touched
from wired.model.plan import Action, apply, capacity, plan


def test_a_swap_is_one_batch_and_an_unrelated_wire_another() -> None:
    """Two consumers trading exclusive providers share a batch; a third wire is on its own."""
    t2 = facts("t2", "NORTH_CLIENT", provided=False)
    p3 = facts("p3", "SyncServer", provided=True, max_wirings=1, rewirable=False)
    a = cell(T1N, T1S, t2, P1, P2, p3, wires={T1N.ref: (P1.remote,), T1S.ref: (P2.remote,)})
    d = desired(
        ("t1/NORTH_CLIENT", "p2/SyncServer"),
        ("t1/SOUTH_CLIENT", "p1/SyncServer"),
        ("t2/NORTH_CLIENT", "p3/SyncServer"),
        servers=("t1", "t2", "p1", "p2", "p3"),
    )
    groups = batches(a, plan(d, a))
    assert sorted(len(g) for g in groups) == [1, 3]
    [swap] = [g for g in groups if len(g) == 3]
    assert {P1.ref, P2.ref} <= set().union(*(touched(a, action) for action in swap))


def _interleave(groups: list[tuple[Action, ...]], order: list[int]) -> list[Action]:
    """The actions of ``groups`` with each group in its order, groups taken as ``order`` says."""
    cursors = [0] * len(groups)
    out: list[Action] = []
    for pick in order:
        live = [i for i, g in enumerate(groups) if cursors[i] < len(g)]
        if not live:
            break
        i = live[pick % len(live)]
        out.append(groups[i][cursors[i]])
        cursors[i] += 1
    for i, g in enumerate(groups):
        out.extend(g[cursors[i] :])
    return out


@settings(max_examples=300, deadline=None)
@given(scenarios(), st.lists(st.integers(0, 7), max_size=40))
def test_no_interleaving_of_batches_overfills_a_provider(s: Scenario, order: list[int]) -> None:
    """However the batches' calls interleave, no step raises a provider above its capacity,
    and the end state is the one the plan in its own order reaches."""
    the_plan = plan(s.desired, s.actual)
    groups = batches(s.actual, the_plan)
    assert sorted(map(id, (a for g in groups for a in g))) == sorted(map(id, the_plan.actions))
    a: Actual = s.actual
    for action in _interleave(groups, order):
        before = {p: len(a.consumers(p)) for p, f in a.capabilities.items() if f.provided}
        a = apply(a, action)
        for p, n in before.items():
            limit, after = capacity(s.desired, a, p), len(a.consumers(p))
            if after > n:
                assert limit is None or after <= limit, f"{action.describe()} overfilled {p}"
    serial = s.actual
    for action in the_plan.actions:
        serial = apply(serial, action)
    assert dict(a.wires) == dict(serial.wires)
