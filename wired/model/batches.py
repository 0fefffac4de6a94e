"""Independent batches of a plan: actions that share no capability may be called concurrently. Pure.

An action touches its target, the capability its remote end resolves to, and, for a
required capability, the providers it lists now (a move frees them: another action may
wait for that room). Two actions that touch a common capability belong to one batch, in
plan order; batches touch disjoint capabilities, so a provider's consumers change only
through the actions of its own batch. Running each batch in order, with batches
interleaved in any way, therefore keeps every step of the planner's break-before-make
order: no exclusive provider ever has two consumers.
"""

from __future__ import annotations

from wired.model.actions import Action, Plan
from wired.model.actual import Actual
from wired.model.desired import Ref
from wired.model.disjoint import Disjoint


def touched(actual: Actual, action: Action) -> set[Ref]:
    """The capabilities whose wiring or room ``action`` changes or depends on."""
    refs = {action.target}
    if action.remote is not None:
        remote = actual.resolve(action.remote)
        if remote is not None:
            refs.add(remote)
    facts = actual.capabilities.get(action.target)
    if facts is not None and not facts.provided:
        for listed in actual.listed(action.target):
            provider = actual.resolve(listed)
            if provider is not None:
                refs.add(provider)
    return refs


def batches(actual: Actual, plan: Plan) -> list[tuple[Action, ...]]:
    """The plan's actions in independent batches, each in plan order, batches ordered by
    their first action."""
    joined: Disjoint[Ref] = Disjoint()
    touches = [touched(actual, action) for action in plan.actions]
    for refs in touches:
        joined.join_all(refs)
    grouped: dict[Ref, list[Action]] = {}
    for action, refs in zip(plan.actions, touches, strict=True):
        grouped.setdefault(joined.root(next(iter(refs))), []).append(action)
    return [tuple(actions) for actions in grouped.values()]
