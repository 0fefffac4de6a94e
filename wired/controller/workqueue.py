"""The work queue of keys, with client-go's semantics: dedup, one worker per key, per-key backoff.

What it promises (as ``k8s.io/client-go/util/workqueue`` does):

* a key waits in the queue at most once: adding a waiting key again is a no-op;
* a key is never handed to two workers at once: a key added while it is processed is
  marked dirty and handed out again only after ``done``;
* ``add_after`` puts a key in after a delay (holds, a call token that is not due yet);
* ``add_rate_limited`` puts it in after its own exponential backoff, which grows with
  each failure of that key and restarts at ``forget`` (its reconcile succeeded);
* ``shut_down`` wakes every waiting ``get``; keys handed out may still be marked done.

Time is injected: with a fake clock, ``promote`` moves the keys whose delay is over into
the queue (``get`` does that itself with the real clock), so tests never sleep.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import random
from collections import deque
from collections.abc import Callable, Hashable
from typing import Generic, Protocol, TypeVar

K = TypeVar("K", bound=Hashable)

BACKOFF_BASE = 0.05
"""Seconds before a failed key is retried the first time (client-go: 5 ms; a call of ours
already waited out its own tenacity retries, so the key's backoff starts higher)."""
BACKOFF_CAP = 300.0
"""Seconds at most between retries of one key (client-go: 1,000 s)."""


class QueueShutDown(Exception):
    """``get`` on a queue that was shut down."""


class QueueObserver(Protocol):
    """Told what the queue does (``wired_workqueue_*`` metrics)."""

    def added(self) -> None:
        """A key was added (counted even when it was waiting already, as client-go does)."""
        ...

    def waited(self, seconds: float) -> None:
        """A key was handed out after waiting this long in the queue."""
        ...

    def worked(self, seconds: float) -> None:
        """A key was marked done after being worked on this long."""
        ...

    def retried(self) -> None:
        """A key was put back after a failure (``add_rate_limited``)."""
        ...


class _Quiet:
    def added(self) -> None:
        pass

    def waited(self, seconds: float) -> None:
        pass

    def worked(self, seconds: float) -> None:
        pass

    def retried(self) -> None:
        pass


class WorkQueue(Generic[K]):
    """Keys waiting for a worker; see the module for what it promises."""

    def __init__(
        self,
        *,
        clock: Callable[[], float],
        rng: random.Random | None = None,
        base: float = BACKOFF_BASE,
        cap: float = BACKOFF_CAP,
        observer: QueueObserver | None = None,
    ) -> None:
        self.clock = clock
        self.rng = rng or random.Random()
        self.base = base
        self.cap = cap
        self.observer: QueueObserver = observer or _Quiet()
        self._queue: deque[K] = deque()
        self._dirty: dict[K, float] = {}
        """Keys to be processed, with the time each was added (waiting or to be re-queued)."""
        self._processing: dict[K, float] = {}
        """Keys handed out, with the time each was handed out."""
        self._delayed: list[tuple[float, int, K]] = []
        self._due: dict[K, float] = {}
        """The earliest time each delayed key comes in (a later ``add_after`` is ignored)."""
        self._failures: dict[K, int] = {}
        self._order = itertools.count()
        self._ready = asyncio.Event()
        self._shut = False

    # ------------------------------------------------------------------ adding

    def add(self, key: K) -> None:
        """Queue ``key`` now (no-op if it waits already; after ``done`` if it is processed)."""
        if self._shut:
            return
        self.observer.added()
        if key in self._dirty:
            return
        self._dirty[key] = self.clock()
        if key in self._processing:
            return  # handed out again at done
        self._queue.append(key)
        self._ready.set()

    def add_after(self, key: K, delay: float, *, retry: bool = False) -> None:
        """Queue ``key`` once ``delay`` seconds have passed (at once if ``delay <= 0``);
        ``retry``: it is put back after a failure (counted as a retry)."""
        if self._shut:
            return
        if retry:
            self.observer.retried()
        if delay <= 0:
            self.add(key)
            return
        due = self.clock() + delay
        if self._due.get(key, float("inf")) <= due:
            return  # already coming in sooner
        self._due[key] = due
        heapq.heappush(self._delayed, (due, next(self._order), key))
        self._ready.set()  # a waiting get recomputes how long to wait

    def add_rate_limited(self, key: K) -> float:
        """Queue ``key`` after its backoff (doubling per failure, jittered); return the delay."""
        failures = self._failures.get(key, 0) + 1
        self._failures[key] = failures
        delay = min(self.base * 2.0 ** (failures - 1), self.cap)
        # Equal jitter: at least half the delay, so keys failing together spread out.
        delay *= 0.5 + 0.5 * self.rng.random()
        self.add_after(key, delay, retry=True)
        return delay

    def forget(self, key: K) -> None:
        """``key`` succeeded: its next failure starts the backoff afresh."""
        self._failures.pop(key, None)

    def requeues(self, key: K) -> int:
        """Failures of ``key`` since it was last forgotten."""
        return self._failures.get(key, 0)

    # ------------------------------------------------------------------ taking

    def promote(self) -> int:
        """Move the delayed keys that are due into the queue; return how many moved."""
        now, moved = self.clock(), 0
        while self._delayed and self._delayed[0][0] <= now:
            due, _, key = heapq.heappop(self._delayed)
            if self._due.get(key) != due:
                continue  # superseded by a sooner add_after
            del self._due[key]
            self.add(key)
            moved += 1
        return moved

    def get_nowait(self) -> K | None:
        """The next key, marked as processed; None when none is waiting."""
        self.promote()
        if not self._queue:
            return None
        key = self._queue.popleft()
        now = self.clock()
        self.observer.waited(now - self._dirty.pop(key))
        self._processing[key] = now
        return key

    async def get(self) -> K:
        """Wait for the next key and mark it as processed; ``QueueShutDown`` once shut down."""
        while True:
            if self._shut:
                raise QueueShutDown
            key = self.get_nowait()
            if key is not None:
                return key
            self._ready.clear()
            due = self.next_due()
            if due is None:
                await self._ready.wait()
                continue
            try:
                async with asyncio.timeout(max(0.0, due - self.clock())):
                    await self._ready.wait()
            except TimeoutError:
                pass

    def done(self, key: K) -> None:
        """The worker is finished with ``key``; hand it out again if it was added meanwhile."""
        began = self._processing.pop(key, None)
        if began is None:
            return
        self.observer.worked(self.clock() - began)
        if key in self._dirty and not self._shut:
            self._queue.append(key)
            self._ready.set()

    def shut_down(self) -> None:
        """Hand out nothing more; wake every waiting ``get``."""
        self._shut = True
        self._ready.set()

    # ------------------------------------------------------------------ reading

    def __len__(self) -> int:
        """Keys waiting for a worker (client-go's depth: not those processed or delayed)."""
        return len(self._queue)

    def processing(self) -> int:
        """Keys being worked on now."""
        return len(self._processing)

    def delayed(self) -> int:
        """Keys waiting for their delay (a backoff, a hold) to pass."""
        return len(self._due)

    def next_due(self) -> float | None:
        """When the earliest delayed key comes in."""
        return min(self._due.values()) if self._due else None

    def idle(self) -> bool:
        """Nothing waits, nothing is processed and no key comes in later."""
        return not self._queue and not self._processing and not self._due and not self._dirty

    def unfinished_work(self) -> float:
        """Seconds of work in progress, summed over the keys being processed."""
        now = self.clock()
        return sum(now - began for began in self._processing.values())

    def longest_running(self) -> float:
        """Seconds the longest-processed key has been at work (0 when none is)."""
        if not self._processing:
            return 0.0
        return self.clock() - min(self._processing.values())

    @property
    def shut(self) -> bool:
        """Whether ``shut_down`` was called."""
        return self._shut

    def is_processing(self, key: K) -> bool:
        """Whether a worker holds ``key`` now."""
        return key in self._processing
