"""A plan as people and machines read it: Terraform-like text, and versioned JSON."""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from wired.model.advice import Advice
from wired.model.plan import REPAIRABLE, Action, DriftKind, Op, Plan
from wired.model.verdict import Verdict

PLAN_SCHEMA = "wired.plan/v1"


def summary_counts(plan: Plan) -> dict[str, int]:
    """How many wires the plan adds, changes and removes, and how many providers it tells
    of a consumer (the providers' side of wires, counted apart so that an 8-wire spec reads
    as 8 to wire)."""
    symbols = Counter(action.symbol for action in plan.actions if not action.listing)
    listings = sum(1 for action in plan.actions if action.listing)
    return {
        "add": symbols["+"],
        "change": symbols["~"],
        "remove": symbols["-"],
        "listings": listings,
    }


@dataclass(frozen=True, slots=True)
class Silent:
    """A server of the spec that did not answer, and why (discovery's words)."""

    name: str
    endpoint: str
    cause: str


FIXES = {
    DriftKind.CAPABILITY_MISSING: "correct the name in the spec",
    DriftKind.SPEC_UNRESOLVED: "correct the unresolved name of the spec",
    DriftKind.SPEC_EXCEEDS_CAPACITY: "give the provider fewer consumers in the spec",
    DriftKind.TYPE_MISMATCH: "wire it to a provider of its type, or declare the types compatible",
    DriftKind.WRONG_DIRECTION: "a wire joins a required capability to a provided one",
    DriftKind.NOT_REWIRABLE: "wire it on the machine, or give its actor a Wiring endpoint",
    DriftKind.SERVER_UNREACHABLE: "bring the server back, correct its endpoint, or suspend it",
    DriftKind.PROVIDER_OVERLOADED: "free the provider: wire its other consumers elsewhere",
    DriftKind.EXTRA_WIRE: "bring back or correct the servers that do not answer",
}
"""What would fix drift that no call repairs, in a few words."""


def plan_text(
    plan: Plan,
    *,
    title: str,
    verdict: Verdict | None = None,
    silent: Sequence[Silent] = (),
    advice: Sequence[Advice] = (),
) -> str:
    """The plan as text: spec errors, silent servers, the calls with the drift they repair,
    the drift no call repairs (why, and what would fix it), what the spec leaves alone,
    and a summary line that says "matches" only when nothing differs."""
    lines = [title, ""]
    if plan.unresolved:
        lines.append("Errors of the spec (nothing near them is touched):")
        lines.extend(f"  ! {u.message()}" for u in plan.unresolved)
        lines.append("")
    if silent:
        lines.append("Servers that did not answer (nothing of theirs is checked or touched):")
        lines.extend(f"  ! {s.name} at {s.endpoint}: {s.cause}" for s in silent)
        lines.append("")
    repaired = (
        list(verdict.repaired) if verdict else [d for d in plan.drift if d.kind in REPAIRABLE]
    )
    if plan.actions:
        lines.append("Calls, and the drift they repair:" if repaired else "Calls:")
        lines.extend(f"  {action.describe()}" for action in plan.actions)
        lines.append("")
    unrepairable = (
        list(verdict.unrepairable)
        if verdict
        else [d for d in plan.drift if d.kind not in REPAIRABLE]
    )
    said = {u.message() for u in plan.unresolved}  # said above, under the errors of the spec
    unrepairable = [
        d
        for d in unrepairable
        if not (d.kind is DriftKind.CAPABILITY_MISSING and d.message in said)
    ]
    if unrepairable:
        lines.append("Drift no call can repair:")
        for d in unrepairable:
            fix = FIXES.get(d.kind)
            lines.append(f"  ! {d.ref}: {d.kind}: {d.message}" + (f" (fix: {fix})" if fix else ""))
        lines.append("")
    if advice:
        lines.append("Compatible providers (best first) for what is unwired or wired wrongly:")
        lines.extend(f"  ? {a.text()}" for a in advice)
        lines.append("")
    held = list(verdict.held) if verdict else []
    if held:
        lines.append("Left alone as the spec says (suspended, or not named with prune off):")
        lines.extend(f"  = {d.ref}: {d.kind}: {d.message}" for d in held)
        lines.append("")
    counts = summary_counts(plan)
    if plan.actions:
        told = (
            f", {counts['listings']} provider(s) told of their consumer"
            if counts["listings"]
            else ""
        )
        head = (
            f"Plan: {counts['add']} to wire, {counts['change']} to rewire,"
            f" {counts['remove']} to unwire{told}."
        )
    else:
        head = "No changes."
    if verdict is None:
        tail = "" if plan.actions or unrepairable else " The cell matches the spec."
    elif verdict.matches and held:
        tail = " The cell matches the spec where the spec governs it."
    else:
        tail = f" {verdict.summary()}"
    lines.append(head + tail)
    return "\n".join(lines)


def action_json(action: Action) -> dict[str, Any]:
    """One action as JSON."""
    remote = action.remote
    return {
        "symbol": action.symbol,
        "op": str(action.op),
        "method": "SET_WIRING" if action.rewire.dialect == "prototype" else str(action.op),
        "target": str(action.target),
        "remote": None
        if remote is None
        else {
            "capabilityId": remote.capability_id,
            "endpoint": remote.endpoint,
            "nodeId": remote.node_id,
            "role": remote.role,
        },
        "reason": action.reason,
        "drift": str(action.kind),
        "clearsAll": action.op is Op.CLEAR and remote is None,
    }


def plan_json(
    plan: Plan,
    *,
    name: str,
    generation: int,
    verdict: Verdict | None = None,
    silent: Sequence[Silent] = (),
    exit_code: int | None = None,
    advice: Sequence[Advice] = (),
) -> str:
    """The plan as a versioned JSON document, with each drift's repair and the verdict."""
    unrepairable = {(d.ref, d.kind) for d in verdict.unrepairable} if verdict else set()
    held = {(d.ref, d.kind) for d in verdict.held} if verdict else set()

    def repair(ref: object, kind: DriftKind) -> str:
        if verdict is None:
            return "call" if kind in REPAIRABLE else "none"
        if (ref, kind) in held:
            return "held"
        return "none" if (ref, kind) in unrepairable else "call"

    document: dict[str, Any] = {
        "schema": PLAN_SCHEMA,
        "spec": {"name": name, "generation": generation},
        "actions": [action_json(a) for a in plan.actions],
        "drift": [
            {
                "capability": str(d.ref),
                "kind": str(d.kind),
                "message": d.message,
                "repairable": repair(d.ref, d.kind) == "call",
                "repair": repair(d.ref, d.kind),
                "fix": FIXES.get(d.kind) if repair(d.ref, d.kind) == "none" else None,
            }
            for d in plan.drift
        ],
        "unresolved": [
            {
                "capability": str(u.ref),
                "side": u.side,
                "origin": u.origin,
                "suggestions": list(u.suggestions),
                "message": u.message(),
            }
            for u in plan.unresolved
        ],
        "unreachable": [
            {"server": s.name, "endpoint": s.endpoint, "cause": s.cause} for s in silent
        ],
        "summary": summary_counts(plan),
        "compatible": [
            {
                "capability": str(a.consumer),
                "why": a.why,
                "providers": [
                    {
                        "capability": str(c.provider),
                        "type": c.type,
                        "free": c.free,
                        "exact": c.exact,
                    }
                    for c in a.choices
                ],
            }
            for a in advice
        ],
    }
    if verdict is not None:
        document["result"] = {
            "reason": str(verdict.reason),
            "matches": verdict.matches,
            "message": verdict.summary(),
            "exitCode": exit_code,
        }
    return json.dumps(document, indent=2, sort_keys=True)
