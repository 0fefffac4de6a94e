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
import heapq
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from wired.model.actual import Actual
from wired.model.desired import Desired, Ref
from wired.model.plan import (  # _drift_key, _key: the planner's orders, to fold in them
    Action,
    Drift,
    DriftKind,
    Op,
    Plan,
    PlanContext,
    _drift_key,
    _key,
    apply_all,
    plan,
)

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


# ---------------------------------------------------------------------- folded from parts
#
# The whole-cell view (``wired.controller.publisher``) keeps each component's share of the
# plan and the verdict (``Part``) and makes again only the parts a change reaches; these
# fold the parts into what ``plan`` and ``judge`` of the whole cell give. Each component's
# drift and calls are those of the whole plan (``wired.model.keys``), so drift and verdict
# fold by sorting; the calls fold in the planner's own order (``fold_actions``).

BREAK_BEFORE_MAKE = "break before make"
"""The reason of the ClearWiring that ``wired.model.actions.Makes.cut`` puts among the
makes to cut a cycle of moves."""


@dataclass(frozen=True, slots=True)
class Part:
    """One component's share of the whole cell's plan and verdict."""

    drift: tuple[Drift, ...]
    actions: tuple[Action, ...]
    """In the whole plan's order (the component's own plan's)."""
    repaired: tuple[Drift, ...]
    unrepairable: tuple[Drift, ...]
    held: tuple[Drift, ...]

    @property
    def empty(self) -> bool:
        """Nothing to say about the component: it is as the spec says."""
        return not self.drift and not self.actions


def judge_part(
    desired: Desired, actual: Actual, refs: frozenset[Ref], *, context: PlanContext
) -> Part:
    """The part of component ``refs`` (``context``: the whole cell's), planned and judged
    alone: it costs the component."""
    part_desired, part_actual = desired.keeping(refs), actual.within(refs)
    only = context.only(refs)
    the_plan = plan(part_desired, part_actual, context=only)
    if not the_plan.drift and not the_plan.actions:
        return EMPTY
    verdict = judge(part_desired, part_actual, the_plan, context=only)
    return Part(
        the_plan.drift, the_plan.actions, verdict.repaired, verdict.unrepairable, verdict.held
    )


EMPTY = Part((), (), (), (), ())


def split(
    the_plan: Plan, verdict: Verdict, component: Callable[[Ref], frozenset[Ref]]
) -> dict[frozenset[Ref], Part]:
    """The whole cell's plan and verdict cut into the parts of its components that have
    something to say (``component``: the component of a capability)."""
    drift: dict[frozenset[Ref], list[list[Drift]]] = {}
    actions: dict[frozenset[Ref], list[Action]] = {}

    def lists(ref: Ref) -> list[list[Drift]]:
        key = component(ref)
        found = drift.get(key)
        if found is None:
            found = drift[key] = [[], [], [], []]
        return found

    for d in the_plan.drift:
        lists(d.ref)[0].append(d)
    for i, kept in enumerate((verdict.repaired, verdict.unrepairable, verdict.held), start=1):
        for d in kept:
            lists(d.ref)[i].append(d)
    for action in the_plan.actions:
        actions.setdefault(component(action.target), []).append(action)
    parts = {}
    for key in drift.keys() | actions.keys():
        found = drift.get(key, [[], [], [], []])
        parts[key] = Part(
            tuple(found[0]),
            tuple(actions.get(key, ())),
            tuple(found[1]),
            tuple(found[2]),
            tuple(found[3]),
        )
    return parts


def fold_actions(parts: Iterable[Part]) -> tuple[Action, ...] | None:
    """The calls of the whole plan from its components' calls; None when their order
    cannot be told from the parts (a cycle of moves cut while another component makes).

    The planner orders every call of the cell in three runs (``_Planner.order``): the
    removals sorted, then the makes, each the first pending one that has room, then the
    providers told of their consumers, sorted. Components share no provider, so a make of
    one never gives room to another's: the makes of the cell are the components' makes
    merged by always taking the least of the next ones. A cut is taken only when no
    component has a make with room, and which is cut first depends on makes the parts
    do not show; then the order is left to the whole plan.
    """
    clears: list[Action] = []
    makes: list[list[Action]] = []
    tells: list[Action] = []
    cuts = False
    for part in parts:
        actions = part.actions
        start = 0
        while (
            start < len(actions)
            and actions[start].op is Op.CLEAR
            and actions[start].reason != BREAK_BEFORE_MAKE
        ):
            start += 1
        end = len(actions)
        while end > start and actions[end - 1].listing:
            end -= 1
        clears.extend(actions[:start])
        tells.extend(actions[end:])
        if end > start:
            run = actions[start:end]
            makes.append(list(run))
            cuts = cuts or any(a.op is Op.CLEAR for a in run)
    if cuts and len(makes) > 1:
        return None
    return (
        *sorted(clears, key=_key),
        *heapq.merge(*makes, key=_key),
        *sorted(tells, key=_key),
    )


def fold(
    desired: Desired,
    actual: Actual,
    parts: Iterable[Part],
    *,
    context: PlanContext,
    whole_actions: Callable[[], tuple[Action, ...]],
) -> tuple[Plan, Verdict]:
    """The whole cell's plan and verdict from the parts of all its components that have
    something to say (``context``: the cell's; ``whole_actions``: the whole plan's calls,
    asked for only when ``fold_actions`` cannot tell their order)."""
    parts = list(parts)
    actions = fold_actions(parts)
    if actions is None:
        actions = whole_actions()
    drift = _merged(p.drift for p in parts)
    the_plan = Plan(drift, actions, context.unresolved)
    held = _merged(p.held for p in parts)
    down = tuple(sorted(actual.down - desired.suspended_servers))
    if len(held) == len(drift):  # nothing but what the spec holds: no call was judged
        reason = Reason.SERVER_UNREACHABLE if down else Reason.CONVERGED
        return the_plan, Verdict((), (), held, reason, down)
    repaired = _merged(p.repaired for p in parts)
    unrepairable = _merged(p.unrepairable for p in parts)
    verdict = Verdict(repaired, unrepairable, held, _reason(the_plan, unrepairable, down), down)
    return the_plan, verdict


def _merged(runs: Iterable[tuple[Drift, ...]]) -> tuple[Drift, ...]:
    """Drift of several components in the whole plan's order (each run is in it)."""
    return tuple(sorted((d for run in runs for d in run), key=_drift_key))
