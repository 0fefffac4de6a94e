"""Permanent holds and backoff deadlines that survive a failover.

The work queue (``wired.controller.retries``) remembers, per capability, a failure: how many in
a row, until when it backs off, and a permanent failure held until its fingerprint changes.
Kept only in the leader's process, a takeover would forget them and the new leader would
call a permanently failing method again at once. ``SharedRetryBook`` is that queue, able to:

* ``export`` its entries as JSON (schema ``wired.holds/v1``): the backoff deadline in wall
  time (the members' monotonic clocks do not agree), the fingerprint as a digest of its
  ``repr`` (it is a tuple of model values, the same in every member that sees the same cell
  and spec);
* ``adopt`` such a document on takeover. An adopted entry is installed the first time its
  capability is planned with a fingerprint of the same digest; one that differs (the cell,
  the spec, or the member's spec generation is different) is dropped, which costs at most one
  more try, never a wrong call.

``wired.ha.memory`` writes the export beside the memory of down servers, in the same fenced
transaction, after each pass of the leader that changed it.
"""

from __future__ import annotations

import hashlib
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

from wired.controller.retries import Hold, RetryBook, _Entry
from wired.model.desired import Ref

SCHEMA: Final = "wired.holds/v1"


def digest(fingerprint: object) -> str:
    """A short, process-independent digest of a fingerprint."""
    return hashlib.sha256(repr(fingerprint).encode("utf-8")).hexdigest()[:32]


@dataclass(frozen=True, slots=True)
class _Adopted:
    failures: int
    not_before: float
    """Wall time."""
    permanent: str | None
    reason: str
    fingerprint: str


class SharedRetryBook(RetryBook):
    """A work queue whose entries can be exported and adopted by the next leader."""

    def __init__(
        self,
        *,
        clock: Callable[[], float],
        wall: Callable[[], float] = time.time,
        rng: random.Random | None = None,
    ) -> None:
        super().__init__(clock=clock, rng=rng)
        self._wall = wall
        self._adopted: dict[Ref, _Adopted] = {}

    def hold(self, ref: Ref, fingerprint: object) -> Hold | None:
        """As ``RetryBook.hold``, with an adopted entry installed first if it still applies."""
        adopted = self._adopted.pop(ref, None)
        fresh = adopted is not None and ref not in self._entries
        if fresh and adopted is not None and adopted.fingerprint == digest(fingerprint):
            self._entries[ref] = _Entry(
                failures=adopted.failures,
                not_before=self.clock() + (adopted.not_before - self._wall()),
                permanent=adopted.permanent,
                fingerprint=fingerprint,
                reason=adopted.reason,
            )
        return super().hold(ref, fingerprint)

    def export(self) -> dict[str, Any]:
        """The entries as a JSON-ready document, in a stable order."""
        offset = self._wall() - self.clock()
        holds = [
            {
                "server": ref.server,
                "capability": ref.capability,
                "failures": entry.failures,
                "notBefore": round(entry.not_before + offset, 3),
                "permanent": entry.permanent,
                "reason": entry.reason,
                "fingerprint": digest(entry.fingerprint),
            }
            for ref, entry in sorted(self._entries.items(), key=lambda item: str(item[0]))
        ]
        holds += [  # adopted, not planned since: kept for the leader after this one
            {
                "server": ref.server,
                "capability": ref.capability,
                "failures": entry.failures,
                "notBefore": entry.not_before,
                "permanent": entry.permanent,
                "reason": entry.reason,
                "fingerprint": entry.fingerprint,
            }
            for ref, entry in sorted(self._adopted.items(), key=lambda item: str(item[0]))
            if ref not in self._entries
        ]
        return {"schema": SCHEMA, "holds": holds}

    def adopt(self, document: dict[str, Any]) -> int:
        """Take the entries of ``document`` (another member's export); how many."""
        if document.get("schema") != SCHEMA:
            return 0
        self._adopted = {
            Ref(h["server"], h["capability"]): _Adopted(
                failures=int(h["failures"]),
                not_before=float(h["notBefore"]),
                permanent=h.get("permanent"),
                reason=str(h.get("reason", "")),
                fingerprint=str(h["fingerprint"]),
            )
            for h in document.get("holds", [])
        }
        return len(self._adopted)
