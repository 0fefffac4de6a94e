"""The retry book: each capability's backoff after a failed call, and its permanent failures.

Before anything is called on a capability, ``hold(ref, fingerprint)`` says whether it must
wait. After a failed call the capability waits an exponentially growing, jittered delay
(base 0.5 s, cap 5 min) before it is tried again; a permanent failure (type mismatch,
unknown node, access denied) is not tried again until the spec or the capability's actual
state changes (its fingerprint). The work queue (``wired.controller.workqueue``) puts the
capability's key back when its hold ends; with ``--ha-etcd`` the book is shared by the
members (``wired.ha.holds``).
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass

from wired.model.desired import Ref

BACKOFF_BASE = 0.5
"""Seconds before the first retry: long enough not to hammer a rebooting actor."""
BACKOFF_CAP = 300.0
"""Seconds at most between retries: a machine repaired after lunch is rewired within 5 min."""


@dataclass(slots=True)
class _Entry:
    failures: int = 0
    not_before: float = 0.0
    permanent: str | None = None
    """The reason of a permanent failure, while the fingerprint stays the same."""
    fingerprint: object = None
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Hold:
    """Why a capability is not worked on now."""

    reason: str
    """CamelCase: BackingOff or PermanentFailure."""
    message: str
    until: float | None = None


class RetryBook:
    """Per-capability retry state; time and randomness are injected for tests."""

    def __init__(
        self,
        *,
        clock: Callable[[], float],
        rng: random.Random | None = None,
        base: float = BACKOFF_BASE,
        cap: float = BACKOFF_CAP,
    ) -> None:
        self.clock = clock
        self.rng = rng or random.Random()
        self.base = base
        self.cap = cap
        self._entries: dict[Ref, _Entry] = {}
        self.retries = 0

    def hold(self, ref: Ref, fingerprint: object) -> Hold | None:
        """Why ``ref`` must wait, or None when it may be worked on now.

        A changed fingerprint (the spec or the actual state of the capability changed)
        clears a permanent failure and its backoff: the world is different, try again.
        """
        entry = self._entries.get(ref)
        if entry is None:
            return None
        if entry.fingerprint != fingerprint:
            del self._entries[ref]
            return None
        if entry.permanent is not None:
            return Hold("PermanentFailure", entry.permanent)
        now = self.clock()
        if now < entry.not_before:
            return Hold("BackingOff", entry.reason, entry.not_before)
        return None

    def failed(
        self, ref: Ref, *, fingerprint: object, reason: str, permanent: bool
    ) -> float | None:
        """Record a failure; return the time of the next attempt (None if permanent)."""
        entry = self._entries.setdefault(ref, _Entry())
        entry.fingerprint = fingerprint
        entry.reason = reason
        entry.failures += 1
        self.retries += 1
        if permanent:
            entry.permanent = reason
            return None
        delay = min(self.base * 2 ** (entry.failures - 1), self.cap)
        # "Equal jitter": at least half the delay, so a burst of failures spreads out
        # without any retry coming back immediately.
        entry.not_before = self.clock() + delay * (0.5 + 0.5 * self.rng.random())
        return entry.not_before

    def succeeded(self, ref: Ref) -> None:
        """Forget the failures of ``ref``."""
        self._entries.pop(ref, None)

    def until(self, ref: Ref) -> float | None:
        """When ``ref``'s backoff ends (None: it has none, or it failed permanently)."""
        entry = self._entries.get(ref)
        if entry is None or entry.permanent is not None:
            return None
        return entry.not_before

    def next_wakeup(self) -> float | None:
        """The earliest time a backing-off capability may be retried."""
        times = [e.not_before for e in self._entries.values() if e.permanent is None]
        return min(times) if times else None

    def depth(self) -> int:
        """Capabilities waiting: backing off or failed permanently."""
        return len(self._entries)
