"""What changed between two cell documents: the stream's deltas, and their sequence.

A page follows the cell on ``/api/stream``: first the whole document (``event: cell``), then
for each change only what changed (``event: delta``), each numbered. A delta names the
number it applies to (``base``); a page that holds another number has missed one and asks
for the whole document again (it reconnects). After a one-wire repair a delta carries the
server entry of the consumer, its wire, the drift and plan lists if they changed, and the
events that are new: a few KB whatever the size of the cell.

A delta is computed once per change however many pages follow (``Sequence.advance``).
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from wired.web.recent import LIMIT

HISTORY = 64
"""Deltas kept: a stream that looked a few ticks late (a loaded host) still gets deltas."""
KEYED = ("servers", "wires", "events", "calls")
"""The lists a delta sends by item; every other key of the document is sent whole if changed.
``calls`` is the page's own selection of ``events``: it recomputes it from them."""


def wire_key(wire: Mapping[str, Any]) -> str:
    """A wire's identity across documents: its ends (a missing wire is the same wire)."""
    return f"{wire['required']} {wire['provider']}"


def structure(document: Mapping[str, Any]) -> list[str]:
    """The servers in their order: a delta cannot say a server was added or moved."""
    return [str(server["name"]) for server in document.get("servers", [])]


def delta(previous: Mapping[str, Any], current: Mapping[str, Any]) -> dict[str, Any] | None:
    """What turns ``previous`` into ``current``; None if only a whole document can say it
    (servers added, removed or reordered)."""
    if structure(previous) != structure(current):
        return None
    changed: dict[str, Any] = {
        key: value
        for key, value in current.items()
        if key not in KEYED and previous.get(key) != value
    }
    changed.pop("seq", None)
    before = {server["name"]: server for server in previous.get("servers", [])}
    servers = [s for s in current.get("servers", []) if before.get(s["name"]) != s]
    wires_before = {wire_key(w): w for w in previous.get("wires", [])}
    wires_now = {wire_key(w): w for w in current.get("wires", [])}
    wires = [w for key, w in wires_now.items() if wires_before.get(key) != w]
    removed = [key for key in wires_before if key not in wires_now]
    newest = max((int(e.get("seq", 0)) for e in previous.get("events", [])), default=0)
    events = [e for e in current.get("events", []) if int(e.get("seq", 0)) > newest]
    return {
        "set": changed,
        "servers": servers,
        "wires": wires,
        "wiresRemoved": removed,
        "events": events,
    }


def apply_delta(document: Mapping[str, Any], change: Mapping[str, Any]) -> dict[str, Any]:
    """``document`` with ``change`` applied, as the page does (for tests and the bench).

    ``calls`` is left as it was: the page computes it from the events."""
    result = {**document, **change["set"]}
    changed = {s["name"]: s for s in change["servers"]}
    result["servers"] = [changed.get(s["name"], s) for s in document["servers"]]
    wires = {wire_key(w): w for w in document["wires"]}
    for key in change["wiresRemoved"]:
        wires.pop(key, None)
    for wire in change["wires"]:
        wires[wire_key(wire)] = wire
    result["wires"] = list(wires.values())
    result["events"] = (list(change["events"]) + list(document["events"]))[:LIMIT]
    return result


@dataclass(frozen=True, slots=True)
class Step:
    """One numbered version of the document, with the delta from the one before."""

    seq: int
    document: dict[str, Any]
    body: str
    """The whole document (with its ``seq``) as compact JSON."""
    delta: str | None
    """The delta from ``seq - 1`` as compact JSON (``base``, ``seq``), None if there is none."""


def _dumps(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"), default=str)


class Sequence:
    """The numbered versions of the cell document: each change gets the next number."""

    def __init__(self, compute: Callable[[], dict[str, Any]]) -> None:
        self._compute = compute
        self._last: Step | None = None
        self._content = ""
        self._deltas: deque[tuple[int, str | None]] = deque(maxlen=HISTORY)

    def advance(self) -> Step:
        """The document now, numbered: the same step while nothing changed."""
        document = self._compute()
        content = _dumps(document)
        last = self._last
        if last is not None and content == self._content:
            return last
        seq = 1 if last is None else last.seq + 1
        change = None if last is None else delta(last.document, document)
        numbered = {**document, "seq": seq}
        step = Step(
            seq=seq,
            document=document,
            body=_dumps(numbered),
            delta=None if change is None else _dumps({"seq": seq, "base": seq - 1, **change}),
        )
        self._last, self._content = step, content
        self._deltas.append((seq, step.delta))
        return step

    def since(self, held: int | None) -> list[str] | None:
        """The deltas from version ``held`` to the latest, in order; None if one of them is
        not kept (too old, or a change only the whole document can say)."""
        if held is None or self._last is None or held >= self._last.seq:
            return None
        wanted = [d for seq, d in self._deltas if seq > held]
        if len(wanted) != self._last.seq - held or any(d is None for d in wanted):
            return None
        return [d for d in wanted if d is not None]

    @property
    def last(self) -> Step | None:
        """The latest step computed, if any."""
        return self._last
