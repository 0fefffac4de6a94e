"""Advice for the engineer: compatible providers for what is unwired or wired wrongly. Pure.

The paper's engineer discovers the cell, sees what is unwired, and picks a compatible
provider (section VI). ``advise`` answers that question for every required capability
that lists no wire and that the plan does not wire, and for every wire of the spec whose
provider does not fit it (a type mismatch, a wrong direction, a provider that is not
there), so that ``plan`` and ``discover`` can print the choices, best first.
"""

from __future__ import annotations

from dataclasses import dataclass

from wired.contract import WIRING_TYPE_URI
from wired.model.actual import Actual
from wired.model.compatible import Candidate, candidate_index
from wired.model.desired import Desired, Ref
from wired.model.plan import DriftKind, Op, Plan, apply_all

MAX_CHOICES = 3
"""How many providers are suggested per capability."""

MISFITS = frozenset(
    {DriftKind.TYPE_MISMATCH, DriftKind.WRONG_DIRECTION, DriftKind.CAPABILITY_MISSING}
)


@dataclass(frozen=True, slots=True)
class Advice:
    """The providers one required capability could use, and why it is asked."""

    consumer: Ref
    why: str
    """``unwired`` (lists no wire and the plan wires none) or ``misfit`` (the spec's provider
    does not fit it)."""
    choices: tuple[Candidate, ...]

    def text(self) -> str:
        """One line: ``turntable1/NORTH_CLIENT could use plotter1/SyncServer (1 free), ...``."""
        if not self.choices:
            return f"{self.consumer}: no compatible provider with room"
        named = ", ".join(
            f"{c.provider} ({'unlimited' if c.free is None else f'{c.free} free'}"
            f"{'' if c.exact else ', declared compatible'})"
            for c in self.choices
        )
        return f"{self.consumer} could use {named}"


def advise(desired: Desired, actual: Actual, plan: Plan | None = None) -> tuple[Advice, ...]:
    """Advice for every unwired required capability (of servers that answer) and every
    spec wire whose provider does not fit, best providers first, with room counted as it
    will be after ``plan``'s calls."""
    # Room is counted as it will be once the plan's calls are made (each costs its change).
    after = apply_all(actual, plan.actions if plan is not None else ())
    index = candidate_index(desired, after)
    wired_by_plan = (
        {a.target for a in plan.actions if a.op is Op.SET} if plan is not None else set()
    )
    misfits = (
        {d.ref for d in plan.drift if d.kind in MISFITS}
        if plan is not None
        else _misfits(desired, actual)
    )
    found: list[Advice] = []
    for ref, facts in sorted(actual.capabilities.items()):
        if facts.provided or facts.type == WIRING_TYPE_URI or ref.server in actual.down:
            continue
        if ref in misfits:
            why = "misfit"
        elif not actual.listed(ref) and ref not in wired_by_plan:
            why = "unwired"
        else:
            continue
        found.append(Advice(ref, why, index.candidates(ref)[:MAX_CHOICES]))
    return tuple(found)


def _misfits(desired: Desired, actual: Actual) -> set[Ref]:
    """Consumers whose spec provider is of another type or direction (without a plan)."""
    misfit = set()
    for wire in desired.wires:
        consumer = actual.capabilities.get(wire.consumer)
        provider = actual.capabilities.get(wire.provider)
        if consumer is None or provider is None:
            continue
        if not provider.provided or not desired.types_compatible(consumer.type, provider.type):
            misfit.add(wire.consumer)
    return misfit
