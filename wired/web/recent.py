"""The recent events, newest first, for the page: a ring of the lines the EventLog writes.

The EventLog writes each event once, on change, to its logger; wrapping that logger keeps
the last ``limit`` lines in memory as well, with their time, so the page can show what
happened without reading the journal. Nothing is kept that the log line does not say.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any, cast

from structlog.typing import FilteringBoundLogger

from wired.model.plan import Plan

LIMIT = 100
"""Events the page shows: a few minutes of a busy cell, hours of a quiet one."""


def _iso(moment: float) -> str:
    return (
        datetime.fromtimestamp(moment, UTC)
        .isoformat(timespec="milliseconds")
        .replace("+00:00", "Z")
    )


class RecentEvents:
    """The last ``limit`` events written, and a counter that moves with each one."""

    def __init__(self, *, limit: int = LIMIT, clock: Callable[[], float] = time.time) -> None:
        self._items: deque[dict[str, object]] = deque(maxlen=limit)
        self._clock = clock
        self.version = 0

    def record(self, level: str, event: str, fields: dict[str, Any]) -> None:
        """Keep one event line (values the page cannot show as JSON become text)."""
        # ``seq`` names the event across documents: a stream's delta sends the new ones only.
        item: dict[str, object] = {
            "seq": self.version + 1,
            "time": _iso(self._clock()),
            "level": level,
            "event": event,
        }
        for name, value in fields.items():
            if name in ("reconcile_id", "seq"):
                continue
            ok = isinstance(value, str | int | float | bool) or value is None
            item[name] = value if ok else str(value)
        self._items.append(item)
        self.version += 1

    def newest_first(self) -> list[dict[str, object]]:
        """The events kept, the latest first."""
        return list(reversed(self._items))

    def wrap(self, log: FilteringBoundLogger) -> FilteringBoundLogger:
        """``log``, recording what is written at info and warning through it."""
        return cast(FilteringBoundLogger, _Recording(log, self))


class LatestPlan:
    """The plan of the pass in progress, lent by the reconciler's ``on_plan`` (before calls).

    A pass updates the daemon's last report only when its calls are done; this shows the
    drift a pass has found while its calls are still on the wire (a slow server's).
    """

    def __init__(self) -> None:
        self.reconcile_id = ""
        self.plan: Plan | None = None

    def planned(self, reconcile_id: str, plan: Plan) -> None:
        """A pass has planned."""
        self.reconcile_id, self.plan = reconcile_id, plan


class _Recording:
    """A logger that records info and warning lines, then passes everything on."""

    def __init__(self, log: FilteringBoundLogger, recent: RecentEvents) -> None:
        self._log = log
        self._recent = recent

    def info(self, event: str, **fields: Any) -> Any:
        self._recent.record("info", event, fields)
        return self._log.info(event, **fields)

    def warning(self, event: str, **fields: Any) -> Any:
        self._recent.record("warning", event, fields)
        return self._log.warning(event, **fields)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._log, name)
