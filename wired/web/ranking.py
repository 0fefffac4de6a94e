"""The compatible providers of a required capability, ranked for the operator with why.

``wired.model.compatible`` says which providers a consumer could be wired to; this says, for
each, the reasons an operator weighs, and orders them by those reasons:

1. **type**: the consumer's own type before one declared compatible in the spec;
2. **already used by this consumer** (the cell has the wire, or the spec names it): picking
   it moves no other wire;
3. **room**: most free first (unlimited counts as most), said as "used by N of M";
4. then by reference, so that the answer is the same on every run.

Pure: the daemon's (desired, actual) in, plain data out.
"""

from __future__ import annotations

from typing import Any

from wired.model.actual import Actual
from wired.model.compatible import Candidate, candidates
from wired.model.desired import Desired, Ref
from wired.model.plan import capacity
from wired.web.cell import short_type

ORDER = "same type first, then the one this consumer uses already, then most room"


def _room(free: int | None, users: int, limit: int | None, *, kept: bool) -> str:
    used = f"used by {users}" if limit is None else f"used by {users} of {limit}"
    if kept:
        return f"room: keeps this consumer ({used})"
    return f"room: {'unlimited' if free is None else f'{free} free'} ({used})"


def ranked(desired: Desired, actual: Actual, consumer: Ref) -> list[dict[str, Any]]:
    """The candidates of ``consumer``, best first, each with its reasons in words."""
    facts = actual.capabilities.get(consumer)
    consumer_type = facts.type if facts else ""
    in_spec = {w.provider for w in desired.wires_naming(consumer) if w.consumer == consumer}

    def entry(c: Candidate) -> dict[str, Any]:
        users = len(actual.consumers(c.provider))
        limit = capacity(desired, actual, c.provider)
        now = consumer in actual.consumers(c.provider)
        spec = c.provider in in_spec
        reasons = [
            f"same type ({short_type(c.type)})"
            if c.exact
            else f"declared compatible ({short_type(c.type)} for {short_type(consumer_type)})",
        ]
        if now and spec:
            reasons.append("used by this consumer now, as the spec says")
        elif now:
            reasons.append("used by this consumer now")
        elif spec:
            reasons.append("the spec wires this consumer to it")
        reasons.append(_room(c.free, users, limit, kept=now))
        return {
            "provider": str(c.provider),
            "type": c.type,
            "typeName": short_type(c.type),
            "exact": c.exact,
            "free": c.free,
            "capacity": limit,
            "users": users,
            "usedNow": now,
            "inSpec": spec,
            "reasons": reasons,
        }

    entries = [entry(c) for c in candidates(desired, actual, consumer)]
    entries.sort(
        key=lambda e: (
            not e["exact"],
            not (e["usedNow"] or e["inSpec"]),
            e["free"] is not None,
            -(e["free"] or 0),
            e["provider"],
        )
    )
    for rank, e in enumerate(entries, start=1):
        e["rank"] = rank
    return entries
