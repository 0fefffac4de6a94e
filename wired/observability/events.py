"""Log named events only when something changed; count the repeats instead of logging them.

The reconcile loop reports what it sees on every pass; an operator wants a line when drift
appears, changes or goes away, not one per pass. :class:`EventLog` keeps, per subject (the
part of the name before the dot: "drift", "server", "wire"...) and key (a wire, a server),
the last event it logged:

- the first occurrence is logged;
- an identical occurrence is not logged, however much later it comes: it is counted, with
  the time it was last seen, and :meth:`EventLog.summary` (``/status``) shows the counts;
- a different event for the same subject and key (other fields, or drift.detected after
  drift.resolved) is a change, logged at once.

"Identical" ignores ``CONTEXT_FIELDS``: the ``reconcile_id`` of the pass that saw it says
where a line comes from, not what it says. (Before, each pass's own reconcile_id made every
pass's drift new: 283 drift.detected lines in 12 s for a stopped cell of 8 wires.)

Fields whose value is None are left out of the line. Keys are plain strings.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime

import structlog
from structlog.typing import FilteringBoundLogger

# Events an operator should notice; the others are informational.
# Drift is the daemon's everyday work, so it is informational too.
WARNING_EVENTS = frozenset({"wire.failed", "spec.rejected", "server.down", "reconcile.failed"})

CONTEXT_FIELDS = frozenset({"reconcile_id"})
"""Fields that say which pass saw an event, not what it is: not part of its identity."""

SUMMARY_LIMIT = 50
"""At most this many repeated events in :meth:`EventLog.summary`, the latest first."""

Signature = tuple[tuple[str, str], ...]


@dataclass(slots=True)
class _Last:
    """The last event logged for one (subject, key), and how often it was seen since."""

    name: str
    signature: Signature
    fields: dict[str, object]
    first: float
    last: float
    count: int = 1
    """Occurrences, the logged one included."""


def _subject(name: str) -> str:
    """The part of an event name before its first dot: "drift" for "drift.detected"."""
    return name.split(".", 1)[0]


def _signature(fields: Mapping[str, object]) -> Signature:
    """A hashable, order-free picture of the fields (repr, so lists and dicts compare too)."""
    return tuple(sorted((k, repr(v)) for k, v in fields.items() if k not in CONTEXT_FIELDS))


def _iso(moment: float) -> str:
    return (
        datetime.fromtimestamp(moment, UTC)
        .isoformat(timespec="milliseconds")
        .replace("+00:00", "Z")
    )


class EventLog:
    """Named, structured events, written to ``log`` only on change (see the module doc)."""

    def __init__(
        self,
        *,
        log: FilteringBoundLogger,
        clock: Callable[[], float] = time.time,
    ) -> None:
        """``clock`` is the wall clock: its times are shown in :meth:`summary`."""
        self._log = log
        self._clock = clock
        self._last: dict[tuple[str, str], _Last] = {}
        self._values: dict[tuple[str, str], str] = {}

    def emit(
        self,
        name: str,
        *,
        key: str,
        server: str | None = None,
        capability: str | None = None,
        **fields: object,
    ) -> bool:
        """Log event ``name`` about ``key`` unless it repeats the last one; True if logged."""
        line = _without_none({"key": key, "server": server, "capability": capability, **fields})
        signature = _signature(line)
        slot = (_subject(name), key)
        now = self._clock()
        last = self._last.get(slot)
        if last is not None and last.name == name and last.signature == signature:
            last.count += 1
            last.last = now
            return False
        self._write(name, line)
        self._last[slot] = _Last(name, signature, line, now, now)
        return True

    def state(self, name: str, key: str, value: str, **fields: object) -> bool:
        """Log ``name`` when the value of ``key`` (per subject) changes; True if logged.

        For conditions with a few values, e.g. ``state("server.down", key=url, value="down")``
        then ``state("server.up", key=url, value="up")``: each transition is one line with
        ``value`` and ``previous``, and the same value twice in a row is never logged again.
        The first value seen for a key is a transition from nothing (no ``previous``).
        """
        slot = (_subject(name), key)
        previous = self._values.get(slot)
        if previous == value:
            return False
        self._values[slot] = value
        line = {"key": key, "value": value, "previous": previous, **fields}
        self._write(name, _without_none(line))
        return True

    def forget(self, key: str) -> None:
        """Drop what is known about ``key``, so its next event is a change.

        Call it when an episode ends (a wire left the spec, or its drift was resolved and a
        later re-application should be logged again). Its repeat count goes with it.
        """
        for slot in [s for s in self._last if s[1] == key]:
            del self._last[slot]
        for slot in [s for s in self._values if s[1] == key]:
            del self._values[slot]

    def summary(self) -> dict[str, object]:
        """The events seen again since they were logged: for ``/status``.

        ``repeated`` lists, latest first and at most ``SUMMARY_LIMIT``, each such event with
        its fields, ``count`` (occurrences, the logged one included), ``firstTime`` and
        ``lastTime``; ``total`` is how many there are in all.
        """
        repeated = sorted(
            (last for last in self._last.values() if last.count > 1),
            key=lambda last: (-last.last, last.name, str(last.fields.get("key"))),
        )
        return {
            "total": len(repeated),
            "repeated": [
                {
                    "event": last.name,
                    **{k: v for k, v in last.fields.items() if k not in CONTEXT_FIELDS},
                    "count": last.count,
                    "firstTime": _iso(last.first),
                    "lastTime": _iso(last.last),
                }
                for last in repeated[:SUMMARY_LIMIT]
            ],
        }

    def _write(self, name: str, fields: Mapping[str, object]) -> None:
        """Write one event line; the bound ``reconcile_id`` is added when the logger's own
        processors would not (a logger not set up by configure_logging)."""
        extra: dict[str, object] = dict(fields)
        reconcile_id = structlog.contextvars.get_contextvars().get("reconcile_id")
        if reconcile_id is not None:
            extra.setdefault("reconcile_id", reconcile_id)
        if name in WARNING_EVENTS:
            self._log.warning(name, **extra)
        else:
            self._log.info(name, **extra)


def _without_none(fields: Mapping[str, object]) -> dict[str, object]:
    return {k: v for k, v in fields.items() if v is not None}
