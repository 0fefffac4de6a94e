"""Log named events only when something changed, aggregating repeats of the same event.

The reconcile loop reports what it sees on every pass; an operator wants a line when drift
appears, changes or goes away, not one per pass. :class:`EventLog` keeps, per subject (the
part of the name before the dot: "drift", "server", "wire"...) and key (a wire, a server),
the last event it logged, and drops identical ones:

- the first occurrence is logged;
- identical occurrences within ``repeat_window`` seconds of the last line are counted, not
  logged; the next identical one after the window is logged with ``repeats=N`` (N lines
  left out since the previous one), so a persisting problem is recalled at most once a window;
- a different event for the same subject and key (other fields, or drift.detected after
  drift.resolved) is a change: pending repeats are written out first as one line of the
  old event with ``repeats=N``, then the new event is logged.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import structlog
from structlog.typing import FilteringBoundLogger

# Events an operator should notice; the others are informational.
# Drift is the daemon's everyday work, so it is informational too.
WARNING_EVENTS = frozenset({"wire.failed", "spec.rejected", "server.down", "reconcile.failed"})

Signature = tuple[tuple[str, str], ...]


@dataclass(slots=True)
class _Last:
    """The last event logged for one (subject, key), and what was left out since."""

    name: str
    signature: Signature
    fields: dict[str, object]
    logged_at: float
    repeats: int = 0


def _subject(name: str) -> str:
    """The part of an event name before its first dot: "drift" for "drift.detected"."""
    return name.split(".", 1)[0]


def _signature(fields: Mapping[str, object]) -> Signature:
    """A hashable, order-free picture of the fields (repr, so lists and dicts compare too)."""
    return tuple(sorted((k, repr(v)) for k, v in fields.items()))


class EventLog:
    """Named, structured events, written to ``log`` only on change (see the module doc)."""

    def __init__(
        self,
        *,
        log: FilteringBoundLogger,
        clock: Callable[[], float] = time.monotonic,
        repeat_window: float = 60.0,
    ) -> None:
        self._log = log
        self._clock = clock
        self._window = repeat_window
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
        fields = {"key": key, "server": server, "capability": capability, **fields}
        signature = _signature(fields)
        slot = (_subject(name), key)
        now = self._clock()
        last = self._last.get(slot)
        if last is not None and last.name == name and last.signature == signature:
            if now - last.logged_at < self._window:
                last.repeats += 1
                return False
            self._write(name, fields, repeats=last.repeats)
            last.logged_at, last.repeats = now, 0
            return True
        if last is not None:
            self._flush(last)
        self._write(name, fields)
        self._last[slot] = _Last(name, signature, fields, now)
        return True

    def state(self, name: str, key: str, value: str, **fields: object) -> bool:
        """Log ``name`` when the value of ``key`` (per subject) changes; True if logged.

        For conditions with a few values, e.g. ``state("server.down", key=url, value="down")``
        then ``state("server.up", key=url, value="up")``: each transition is one line with
        ``value`` and ``previous``, and the same value twice in a row is never logged again.
        The first value seen for a key is a transition from ``previous=None``.
        """
        slot = (_subject(name), key)
        previous = self._values.get(slot)
        if previous == value:
            return False
        self._values[slot] = value
        line = {"key": key, "server": None, "capability": None, "value": value}
        self._write(name, {**line, "previous": previous, **fields})
        return True

    def forget(self, key: str) -> None:
        """Drop what is known about ``key``, so its next event is a change.

        Call it when an episode ends (a wire left the spec, or its drift was resolved and a
        later re-application should be logged again). Pending repeats are written out first.
        """
        for slot in [s for s in self._last if s[1] == key]:
            self._flush(self._last.pop(slot))
        for slot in [s for s in self._values if s[1] == key]:
            del self._values[slot]

    def flush(self) -> int:
        """Write out every pending repeat count (e.g. on shutdown); how many lines it wrote."""
        written = 0
        for last in self._last.values():
            if last.repeats:
                self._flush(last)
                written += 1
        return written

    def _flush(self, last: _Last) -> None:
        """Write one line of ``last`` carrying its pending repeat count, if there is one."""
        if last.repeats:
            self._write(last.name, last.fields, repeats=last.repeats)
            last.repeats = 0
            last.logged_at = self._clock()

    def _write(self, name: str, fields: Mapping[str, object], *, repeats: int = 0) -> None:
        """Write one event line; the bound ``reconcile_id`` is added when the logger's own
        processors would not (a logger not set up by configure_logging)."""
        extra: dict[str, object] = dict(fields)
        if repeats:
            extra["repeats"] = repeats
        reconcile_id = structlog.contextvars.get_contextvars().get("reconcile_id")
        if reconcile_id is not None:
            extra.setdefault("reconcile_id", reconcile_id)
        if name in WARNING_EVENTS:
            self._log.warning(name, **extra)
        else:
            self._log.info(name, **extra)
