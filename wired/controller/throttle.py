"""A bound on wiring calls per server: a token bucket, so a flapping cell cannot make us thrash.

Backoff is per capability; this is the other guard, per server: however the triggers and
the state change, no server receives more than ``burst`` calls at once and more than
``per_minute`` calls in any minute. A call refused here waits (``RateLimited``) for the next
pass, which the daemon schedules when a token is due.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

PER_MINUTE = 120
"""Calls per minute and server at most: a commissioning of 8 sides plus retries fits."""
BURST = 30
"""Calls at once: a whole turntable (8 capabilities, both sides) rewired in one pass."""


@dataclass(slots=True)
class _Bucket:
    tokens: float
    updated: float


@dataclass(slots=True)
class Throttle:
    """Token buckets by server name; time is injected."""

    clock: Callable[[], float]
    per_minute: float = PER_MINUTE
    burst: float = BURST
    _buckets: dict[str, _Bucket] = field(default_factory=dict)
    refused: int = 0

    def _bucket(self, server: str) -> _Bucket:
        now = self.clock()
        bucket = self._buckets.get(server)
        if bucket is None:
            bucket = self._buckets[server] = _Bucket(self.burst, now)
        else:
            bucket.tokens = min(
                self.burst, bucket.tokens + (now - bucket.updated) * self.per_minute / 60
            )
            bucket.updated = now
        return bucket

    def take(self, server: str) -> bool:
        """Spend a call on ``server`` if one is left now."""
        bucket = self._bucket(server)
        if bucket.tokens >= 1:
            bucket.tokens -= 1
            return True
        self.refused += 1
        return False

    def next_token(self) -> float | None:
        """When the emptiest bucket has a call again (None: every bucket has one)."""
        waits = [
            b.updated + (1 - b.tokens) * 60 / self.per_minute
            for b in self._buckets.values()
            if b.tokens < 1
        ]
        return min(waits) if waits else None
