"""The whole-cell view, computed beside the work: status, conditions, verdict, page, drift.

The workers plan one component at a time; what needs the whole cell (the plan of the
cell for its drift and verdict, ``Ready`` and ``SpecResolved``, the page's document, the
state metrics, the saved memory of down servers) is made here, on its own debounce: a
while after the last change (``quiet``), and not more often than its own cost allows
(``spacing`` times the last view's time), so that at plant scale it never crowds out a
repair. ``Ready=True`` means exactly: the cell as cached matches the spec, and no key of
work is queued or worked on.

A view costs what changed since the last one (``ViewParts``): each component's share of
the plan and the verdict is kept, and only the components that a change reaches are
planned and judged again; the whole cell's plan and verdict are folded from the parts
(``wired.model.verdict.fold``), and are what planning and judging the whole cell give.
"""

from __future__ import annotations

import asyncio
import itertools
import operator
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from wired.controller.cache import CellCache
from wired.controller.reconciler import Memory
from wired.controller.report import JudgedReport
from wired.controller.workers import Controller
from wired.model.actual import Actual
from wired.model.cell import Cell, Server, Summary
from wired.model.desired import Desired, Ref
from wired.model.keys import ComponentIndex
from wired.model.plan import Plan, plan
from wired.model.verdict import Part, Verdict, fold, judge, judge_part, split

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

    report: JudgedReport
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
        self.parts = ViewParts()
        self._last_cell: tuple[Desired, tuple[Server | None, ...], Cell] | None = None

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
        actual, index = self.cache.actual, self.cache.index
        since = self.parts.actual
        the_plan, verdict = self.parts.view(
            desired,
            actual,
            index,
            whole=self.cache.refreshes["whole"],
            settled=not self.cache.stale,
        )
        self.on_plan(reconcile_id, the_plan)
        named = {a.target for a in the_plan.actions} | {d.ref for d in the_plan.drift}
        steps = tuple(step for ref, step in sorted(self.controller.steps.items()) if ref in named)
        working = self.controller.working()
        report = JudgedReport(
            reconcile_id=reconcile_id,
            started=self.wall(),
            duration=self.clock() - began,
            discovery_duration=0.0,
            cell=self._cell(desired),
            actual=actual,
            plan=the_plan,
            steps=steps,
            after=actual,
            verdict=verdict,
            changed=self.parts.changed,
            since=since,
        )
        view = View(report, working)
        self.views += 1
        self.last = view
        self.on_view(view)
        return view

    def _cell(self, desired: Desired) -> Cell:
        """The servers of the spec as a cell (``CellCache.cell``), made again only where
        servers changed: the last view's when none did (the same object, so that what is
        made of it need not be made again), else with the counts of the changed ones."""
        servers = tuple(map(self.cache.servers.get, desired.endpoints))
        last = self._last_cell
        if (
            last is None
            or last[0] is not desired
            or len(last[1]) != len(servers)
            # a server not connected yet: the cache says how it is shown (``in`` would ask
            # every server's ``==``)
            or any(map(operator.is_, servers, itertools.repeat(None)))
        ):
            cell = self.cache.cell()
            self._last_cell = (desired, servers, cell)
            return cell
        if all(map(operator.is_, servers, last[1])):
            return last[2]
        now = list(last[2].servers)
        counts = last[2].summary.model_dump()
        for i, server in enumerate(servers):
            if server is last[1][i] or server is None:
                continue
            for sign, seen in ((-1, now[i]), (1, server)):
                if seen.reachable:
                    actors = list(seen.all_actors())
                    counts["reachable"] += sign
                    counts["actors"] += sign * len(actors)
                    counts["capabilities"] += sign * sum(len(a.capabilities) for a in actors)
            now[i] = server
        cell = Cell.model_construct(servers=tuple(now), summary=Summary(**counts))
        self._last_cell = (desired, servers, cell)
        return cell

    async def _save(self) -> None:
        """Keep the down servers' part of what was seen (only when it changed)."""
        last_seen = self.cache.last_seen
        if self.memory is None or last_seen is None or self.cache.version == self._saved_version:
            return
        self._saved_version = self.cache.version
        await self.memory.save(last_seen)


@dataclass(frozen=True, slots=True)
class _Basis:
    """What the kept parts were made from."""

    desired: Desired
    actual: Actual
    index: ComponentIndex
    whole: int
    """The cache's count of refreshes derived whole, then."""


class ViewParts:
    """The last view's parts (each component's share of the plan and the verdict), and
    the next view made from them: only the components a change reaches are made again.

    A component's part depends on the spec, on the facts and wires of its capabilities,
    on which servers are down or remembered and on the context of the cell (unresolved
    names, uncertainty); addresses resolve inside the component. So a part is kept while
    the spec, the down and remembered servers and the context are the same, no capability
    of the component changed (its facts or its wires, by identity: the cache keeps the
    objects of what it did not derive again) and its component is the same (the cache's
    index keeps the object of a component no change reached). Anything else (a new spec,
    a snapshot derived whole, a server down or back, a context that changed) makes the
    view whole, and cuts it into parts for the next one.
    """

    def __init__(self) -> None:
        self._parts: dict[frozenset[Ref], Part] = {}
        self._basis: _Basis | None = None
        self.made = {"whole": 0, "parts": 0}
        """Views made, by kind (planned whole, or folded from parts)."""
        self.remade = 0
        """Components planned again by the last view folded from parts."""
        self.changed: frozenset[Ref] | None = None
        """The capabilities of the components the last view made again (None: it was
        made whole)."""

    @property
    def actual(self) -> Actual | None:
        """The wiring the kept parts are of (None: none are kept)."""
        return self._basis.actual if self._basis is not None else None

    def view(
        self,
        desired: Desired,
        actual: Actual,
        index: ComponentIndex,
        *,
        whole: int,
        settled: bool,
    ) -> tuple[Plan, Verdict]:
        """The plan and verdict of the whole cell (``index``: the components of ``actual``;
        ``whole``: the cache's count of refreshes derived whole; ``settled``: nothing
        changed since the cache derived ``actual`` and ``index``, so they are of
        ``desired``)."""
        basis = self._basis
        dirty: set[Ref] | None = None
        if (
            basis is not None
            and basis.desired is desired
            and basis.whole == whole
            and actual.down == basis.actual.down
            and actual.remembered == basis.actual.remembered
            and index.context == basis.index.context
        ):
            dirty = _changed(basis.actual, actual)
            if index is not basis.index:  # components that merged, split or were joined again
                now, then = index.of, basis.index.of
                dirty.update([ref for ref in actual.capabilities if now(ref) is not then(ref)])
            if not _closed(actual, index, dirty):
                dirty = None
        if dirty is None:
            the_plan = plan(desired, actual)
            verdict = judge(desired, actual, the_plan)
            # The index may be of the spec before (a new spec not derived yet), or a call
            # assumed since may have joined two of its components: then the next view is
            # whole again.
            known = (settled or (basis is not None and basis.desired is desired)) and _closed(
                actual, index, actual.capabilities
            )
            self._parts = split(the_plan, verdict, index.of) if known else {}
            self._basis = _Basis(desired, actual, index, whole) if known else None
            self.made["whole"] += 1
            self.changed = None
            return the_plan, verdict
        assert basis is not None
        for ref in dirty:
            self._parts.pop(basis.index.of(ref), None)
        components = {index.of(ref) for ref in dirty}
        for component in components:
            part = judge_part(desired, actual, component, context=index.context)
            if part.empty:
                self._parts.pop(component, None)
            else:
                self._parts[component] = part
        self._basis = _Basis(desired, actual, index, whole)
        self.made["parts"] += 1
        self.remade = len(components)
        self.changed = frozenset().union(*components)
        return fold(
            desired,
            actual,
            self._parts.values(),
            context=index.context,
            whole_actions=lambda: plan(desired, actual).actions,
        )


def _changed(before: Actual, after: Actual) -> set[Ref]:
    """The capabilities whose facts or wires are not the same objects in both."""
    changed: set[Ref] = set()
    old, new = before.capabilities, after.capabilities
    if old is not new:
        get = old.get
        changed.update([ref for ref, facts in new.items() if get(ref) is not facts])
        added = sum(1 for ref in changed if ref not in old)
        if len(new) - added < len(old):  # some are gone
            changed.update([ref for ref in old if ref not in new])
    old_wires, new_wires = before.wires, after.wires
    if old_wires is not new_wires:
        listed = old_wires.get
        changed.update([ref for ref, wires in new_wires.items() if listed(ref) is not wires])
        # A capability's wires are gone only with the capability (seen above).
    return changed


def _closed(actual: Actual, index: ComponentIndex, refs: Iterable[Ref]) -> bool:
    """Whether every wire that ``refs`` list stays within its component (the components
    are those of ``actual``, or coarser: a call that only parts them leaves them so)."""
    for ref in refs:
        listed = actual.listed(ref)
        if listed:
            component = index.of(ref)
            for remote in listed:
                other = actual.resolve(remote)
                if other is not None and other not in component:
                    return False
    return True
