"""Whether a plan makes the cell match the spec: drift its calls repair, and drift they cannot.

The test is exact, not a table of kinds: the plan's calls are applied in the pure model
(each costs its change) and the cell is planned again (about the cost of one plan). What
is gone was repaired by the calls; what is left no call of wired can repair (the spec
asks more of a provider than it serves, a name does not resolve, a type or direction is
wrong, an actor has no Wiring endpoint, a server does not answer). What the spec itself
chose to leave (a suspended wire or server, a wire it does not name while prune is off) is
held, not wrong. ``plan`` and ``apply`` choose their exit code from this verdict and the
daemon its ``Ready`` condition, so all three say the same.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from wired.model.actual import Actual
from wired.model.desired import Desired
from wired.model.plan import Drift, DriftKind, Plan, PlanContext, apply_all, plan

HELD_BY_THE_SPEC = frozenset({DriftKind.SUSPENDED, DriftKind.UNGOVERNED_WIRE})
"""Drift the spec asks for: left as it is on purpose."""


class Reason(enum.StrEnum):
    """Why the cell does or does not match (exit code's reason, the Ready condition's)."""

    CONVERGED = "Converged"
    CHANGES = "Changes"
    """The plan's calls would make the cell match."""
    UNKNOWN_CAPABILITY = "UnknownCapability"
    SPEC_EXCEEDS_CAPACITY = "SpecExceedsCapacity"
    SERVER_UNREACHABLE = "ServerUnreachable"
    UNREPAIRABLE = "Unrepairable"


@dataclass(frozen=True, slots=True)
class Verdict:
    """The plan's drift sorted by what will become of it."""

    repaired: tuple[Drift, ...]
    """Drift the plan's calls repair."""
    unrepairable: tuple[Drift, ...]
    """Drift no call repairs: people (or a server coming back) must act."""
    held: tuple[Drift, ...]
    """Drift the spec chose to leave (suspended, not named with prune off)."""
    reason: Reason
    unreachable: tuple[str, ...] = ()
    """Servers of the spec, not suspended, that did not answer."""

    @property
    def matches(self) -> bool:
        """The cell is as the spec says (held drift aside)."""
        return self.reason is Reason.CONVERGED

    @property
    def blocked(self) -> bool:
        """Some drift cannot be repaired by a call, or a server did not answer: ``plan``
        and ``apply`` exit 1."""
        return bool(self.unrepairable or self.unreachable)

    def exit_code(self, *, detailed: bool) -> int:
        """Terraform's: 0 the cell matches (or, without ``detailed``, the plan is sound),
        2 (``detailed``) the calls would make it match, 1 some drift no call repairs or a
        server that did not answer."""
        if self.blocked:
            return 1
        return 2 if detailed and self.reason is Reason.CHANGES else 0

    def summary(self) -> str:
        """One sentence: what the verdict means."""
        if self.reason is Reason.CONVERGED:
            return "The cell matches the spec."
        if self.reason is Reason.CHANGES:
            return "The calls above would make the cell match the spec."
        if not self.unrepairable:
            servers = ", ".join(self.unreachable)
            return f"Server(s) {servers} did not answer: nothing of theirs was checked."
        kinds = sorted({str(d.kind) for d in self.unrepairable})
        return (
            f"{len(self.unrepairable)} drift(s) no call can repair ({', '.join(kinds)}):"
            " the cell will not match the spec until they are fixed."
        )


def judge(
    desired: Desired, actual: Actual, the_plan: Plan, *, context: PlanContext | None = None
) -> Verdict:
    """The verdict on ``the_plan`` (made from ``desired`` and ``actual``).

    ``context``: the one ``the_plan`` was made with, when ``desired`` and ``actual`` are a
    part of the cell (``wired.model.keys``); the calls change no wire outside that part.
    """
    held = tuple(d for d in the_plan.drift if d.kind in HELD_BY_THE_SPEC)
    rest = [d for d in the_plan.drift if d.kind not in HELD_BY_THE_SPEC]
    down = tuple(sorted(actual.down - desired.suspended_servers))
    if not rest:
        reason = Reason.SERVER_UNREACHABLE if down else Reason.CONVERGED
        return Verdict((), (), held, reason, down)
    after = apply_all(actual, the_plan.actions)
    left = {(d.ref, d.kind) for d in plan(desired, after, context=context).drift}
    unrepairable = tuple(d for d in rest if (d.ref, d.kind) in left)
    repaired = tuple(d for d in rest if (d.ref, d.kind) not in left)
    return Verdict(repaired, unrepairable, held, _reason(the_plan, unrepairable, down), down)


def _reason(the_plan: Plan, unrepairable: tuple[Drift, ...], down: tuple[str, ...]) -> Reason:
    if not unrepairable:
        return Reason.SERVER_UNREACHABLE if down else Reason.CHANGES
    kinds = {d.kind for d in unrepairable}
    if the_plan.unresolved:
        return Reason.UNKNOWN_CAPABILITY
    if DriftKind.SPEC_EXCEEDS_CAPACITY in kinds:
        return Reason.SPEC_EXCEEDS_CAPACITY
    if DriftKind.SERVER_UNREACHABLE in kinds or down:
        return Reason.SERVER_UNREACHABLE
    return Reason.UNREPAIRABLE
