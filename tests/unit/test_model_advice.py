"""Advice: compatible providers for unwired consumers and for wires the spec names wrongly."""

from __future__ import annotations

from tests.unit.test_model_plan import P1, P2, T1N, T1S, cell, desired, facts
from wired.model.advice import advise
from wired.model.plan import plan


def test_unwired_consumer_gets_the_providers_with_room() -> None:
    """An unwired required capability the spec does not name is offered the free providers;
    one already taken is not offered."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"))
    a = cell(T1N, T1S, P1, P2, wires={T1N.ref: (P1.remote,)})
    [advice] = advise(d, a, plan(d, a))
    assert (advice.consumer, advice.why) == (T1S.ref, "unwired")
    assert [c.provider for c in advice.choices] == [P2.ref]
    assert advice.text() == "t1/SOUTH_CLIENT could use p2/SyncServer (1 free)"


def test_room_is_counted_after_the_plans_calls() -> None:
    """A provider the plan is about to give away is not offered; one it frees is."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p1/SyncServer"))
    a = cell(T1N, T1S, P1, P2, wires={T1N.ref: (P2.remote,)})
    result = plan(d, a)
    [advice] = [x for x in advise(d, a, result) if x.consumer == T1S.ref]
    assert [c.provider for c in advice.choices] == [P2.ref]


def test_a_wire_to_an_incompatible_provider_gets_the_compatible_ones() -> None:
    """A type mismatch in the spec is answered with the providers of the consumer's type."""
    other = facts("p2", "SyncServer", provided=True, type_="urn:test:other")
    d = desired(("t1/NORTH_CLIENT", "p2/SyncServer"))
    a = cell(T1N, P1, other)
    [advice] = advise(d, a, plan(d, a))
    assert (advice.consumer, advice.why) == (T1N.ref, "misfit")
    assert [c.provider for c in advice.choices] == [P1.ref]


def test_nothing_is_advised_for_a_wired_cell() -> None:
    """A cell wired as the spec says gets no advice."""
    d = desired(("t1/NORTH_CLIENT", "p1/SyncServer"))
    a = cell(T1N, P1, wires={T1N.ref: (P1.remote,)})
    assert advise(d, a, plan(d, a)) == ()
