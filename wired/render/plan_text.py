"""A plan as people and machines read it: Terraform-like text, and versioned JSON."""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

from wired.model.plan import REPAIRABLE, Action, Op, Plan

PLAN_SCHEMA = "wired.plan/v1"


def summary_counts(plan: Plan) -> dict[str, int]:
    """How many wires the plan adds, changes and removes."""
    symbols = Counter(action.symbol for action in plan.actions)
    return {"add": symbols["+"], "change": symbols["~"], "remove": symbols["-"]}


def plan_text(plan: Plan, *, title: str) -> str:
    """The plan as text: one line per action, unrepairable drift, and a summary line."""
    lines = [title, ""]
    if plan.actions:
        lines.extend(f"  {action.describe()}" for action in plan.actions)
        lines.append("")
    waiting = [d for d in plan.drift if d.kind not in REPAIRABLE]
    if waiting:
        lines.append("Drift no call repairs (reported, not applied):")
        lines.extend(f"  ! {d.ref}: {d.kind}: {d.message}" for d in waiting)
        lines.append("")
    counts = summary_counts(plan)
    if plan.actions:
        lines.append(
            f"Plan: {counts['add']} to wire, {counts['change']} to rewire,"
            f" {counts['remove']} to unwire."
        )
    else:
        lines.append("No changes. The cell matches the spec." if not waiting else "No changes.")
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


def plan_json(plan: Plan, *, name: str, generation: int) -> str:
    """The plan as a versioned JSON document."""
    document = {
        "schema": PLAN_SCHEMA,
        "spec": {"name": name, "generation": generation},
        "actions": [action_json(a) for a in plan.actions],
        "drift": [
            {
                "capability": str(d.ref),
                "kind": str(d.kind),
                "message": d.message,
                "repairable": d.kind in REPAIRABLE,
            }
            for d in plan.drift
        ],
        "summary": summary_counts(plan),
    }
    return json.dumps(document, indent=2, sort_keys=True)
