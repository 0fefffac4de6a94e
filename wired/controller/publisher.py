"""The whole-cell view, computed beside the work: status, conditions, verdict, page, drift.

The workers plan one component at a time; what needs the whole cell (the plan of the
cell for its drift and verdict, ``Ready`` and ``SpecResolved``, the page's document, the
state metrics, the saved memory of down servers) is made here, on its own debounce: a
while after the last change (``quiet``), and not more often than its own cost allows
(``spacing`` times the last view's time), so that at plant scale it never crowds out a
repair. ``Ready=True`` means exactly: the cell as cached matches the spec, and no key of
work is queued or worked on.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

from wired.controller.cache import CellCache
from wired.controller.reconciler import Memory, PassReport
from wired.controller.workers import Controller
from wired.model.plan import Plan, plan

QUIET = 0.1
"""Seconds without a change before the view is made (a burst of changes makes one view)."""
LONGEST_WAIT = 1.0
"""Seconds at most between a change and its view, however busy the cell is."""
FIRST_VIEW_WITHIN = 2.0
"""Seconds the first view waits for every server of the spec to be seen once; a server
still connecting then (a black hole, a stalled box) counts as down until it answers."""
SPACING = 4.0
"""A view is made at most once per this many times the last view's own cost."""


@dataclass(frozen=True, slots=True)
class View:
    """One view of the whole cell, and what the work queue held when it was made."""

    report: PassReport
    working: int
    """Keys of work queued or worked on."""


class StatusPublisher:
    """Makes the whole-cell view after changes; see the module."""

    def __init__(
        self,
        *,
        cache: CellCache,
        controller: Controller,
        on_view: Callable[[View], None],
        on_plan: Callable[[str, Plan], None] = lambda reconcile_id, plan: None,
        memory: Memory | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
        quiet: float = QUIET,
        longest_wait: float = LONGEST_WAIT,
    ) -> None:
        self.cache = cache
        self.controller = controller
        self.on_view = on_view
        self.on_plan = on_plan
        self.memory = memory
        self.clock = clock
        self.wall = wall
        self.quiet = quiet
        self.longest_wait = longest_wait
        self.views = 0
        self.last: View | None = None
        self._changed = asyncio.Event()
        self._stop = asyncio.Event()
        self._cost = 0.0
        self._saved_version = -1
        self._started = clock()

    def poke(self) -> None:
        """Something changed: a view is due."""
        self._changed.set()

    def stop(self) -> None:
        """End ``run`` (after the view being made, if any)."""
        self._stop.set()
        self._changed.set()

    async def run(self) -> None:
        """Make a view after each burst of changes, until ``stop``."""
        while not self._stop.is_set():
            await self._changed.wait()
            if self._stop.is_set():
                return
            await self._settle()
            if self._stop.is_set():
                return
            self._changed.clear()
            if self.cache.desired is None:
                continue
            if not self.cache.known() and self.clock() < self._started + FIRST_VIEW_WITHIN:
                self._changed.set()  # look again soon: the first view waits for the rest
                continue
            began = self.clock()
            self.publish()
            await self._save()
            self._cost = self.clock() - began

    async def _settle(self) -> None:
        """Wait until nothing changed for ``quiet`` seconds (at most ``longest_wait``)."""
        first = self.clock()
        wait = max(self.quiet, SPACING * self._cost)
        while not self._stop.is_set():
            self._changed.clear()
            left = min(wait, first + max(self.longest_wait, wait) - self.clock())
            if left <= 0:
                return
            try:
                async with asyncio.timeout(left):
                    await self._changed.wait()
            except TimeoutError:
                return

    def publish(self) -> View:
        """Make the view now (pure work on the cache) and hand it on."""
        desired = self.cache.desired
        assert desired is not None, "a view needs a spec"
        began = self.clock()
        reconcile_id = uuid.uuid4().hex[:12]
        actual = self.cache.actual
        the_plan = plan(desired, actual)
        self.on_plan(reconcile_id, the_plan)
        named = {a.target for a in the_plan.actions} | {d.ref for d in the_plan.drift}
        steps = tuple(step for ref, step in sorted(self.controller.steps.items()) if ref in named)
        working = self.controller.working()
        report = PassReport(
            reconcile_id=reconcile_id,
            started=self.wall(),
            duration=self.clock() - began,
            discovery_duration=0.0,
            cell=self.cache.cell(),
            actual=actual,
            plan=the_plan,
            steps=steps,
            after=actual,
        )
        view = View(report, working)
        self.views += 1
        self.last = view
        self.on_view(view)
        return view

    async def _save(self) -> None:
        """Keep the down servers' part of what was seen (only when it changed)."""
        last_seen = self.cache.last_seen
        if self.memory is None or last_seen is None or self.cache.version == self._saved_version:
            return
        self._saved_version = self.cache.version
        await self.memory.save(last_seen)
