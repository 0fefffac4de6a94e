"""The keyed controller: changes of the cell and the spec become keys, workers reconcile them.

A key is a component of ``wired.model.keys`` (named by its least capability): the
capabilities whose calls must be ordered together, so a provider's consumers change only
through one key. Reconciling a key plans that component alone from the cache and makes
its calls in the planner's break-before-make order; it costs the component, not the cell.

* Changes become keys in one place (``_keying``): the capabilities a server's scan
  touched, or whose desired wires a spec edit changed, are turned into the keys of their
  components, old and new (a change that merges or splits components queues each part),
  once per burst of changes.
* Up to ``workers`` keys are worked on at once; the queue never hands a key to two
  workers, and a key is only worked on when none of its capabilities is held by another
  worker's key (components may merge while a key is worked on: it waits for the other).
* A call that failed puts its key back when its capability's hold ends (the retry book);
  a hung call holds its own key and its server's throttle, nothing else.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from collections.abc import Awaitable, Callable, Iterable
from dataclasses import dataclass, field, replace

import structlog

from wired.controller.cache import CellCache
from wired.controller.reconciler import (
    NO_EFFECT_STREAK,
    Effector,
    Step,
    _fingerprint,
    _identity,
    later_wait,
    streaks_after,
    take_step,
)
from wired.controller.retries import Hold, RetryBook
from wired.controller.throttle import Throttle
from wired.controller.workqueue import QueueShutDown, WorkQueue
from wired.model.actions import apply
from wired.model.actual import Actual
from wired.model.cell import Server
from wired.model.desired import Desired, Ref
from wired.model.keys import restrict, spec_changes
from wired.model.plan import Action, Plan, PlanContext, plan

WORKERS = 8
"""Keys worked on at once. Calls are short I/O waits; eight keep a commissioning of
hundreds of servers brisk while the per-server throttle bounds what one machine receives."""

KEYING_SPACING = 2.0
"""A keying is followed by a pause of this many times its own cost before the next: the
changes that land meanwhile are keyed together (one refresh of the cache, which costs the
cell)."""
KEYING_WAIT_CAP = 0.1
"""Seconds at most that keying waits after a change (a repair's own latency bound)."""

REQUEUE_AFTER_ROOM = 1.0
"""Seconds before a key whose make waits for a provider to be freed is looked at again,
when no scan has brought it back meanwhile (the break may have failed silently)."""


@dataclass(frozen=True, slots=True)
class KeyResult:
    """What one reconcile of a key did (for metrics and tests)."""

    key: Ref
    reconcile_id: str
    duration: float
    steps: tuple[Step, ...]
    error: str | None = None

    @property
    def result(self) -> str:
        """success, partial or error (``wired_reconciles_total``'s label)."""
        failed = [s for s in self.steps if s.outcome is not None and not s.outcome.ok]
        applied = [s for s in self.steps if s.outcome is not None and s.outcome.ok]
        if self.error is not None or (failed and not applied):
            return "error"
        return "partial" if failed else "success"


@dataclass(slots=True)
class Controller:
    """Keys, a work queue and the workers that reconcile them; see the module."""

    cache: CellCache
    effector: Effector
    retries: RetryBook
    queue: WorkQueue[Ref]
    throttle: Throttle | None = None
    gate: Callable[[], Awaitable[Hold | None]] | None = None
    """Asked before every call: a Hold when this daemon may not call now (``wired.ha``)."""
    clock: Callable[[], float] = time.monotonic
    workers: int = WORKERS
    dry_run: bool = False
    on_step: Callable[[Step], None] = field(default=lambda step: None)
    """Told of each step as it happens (events carry the time of the call)."""
    on_plan: Callable[[str, Plan, frozenset[Ref]], None] = field(
        default=lambda reconcile_id, plan, component: None
    )
    """Told of each key's plan before its calls (drift is reported before its repair)."""
    on_key: Callable[[KeyResult], None] = field(default=lambda result: None)
    """Told of each key's reconcile once it is done."""
    on_change: Callable[[], None] = field(default=lambda: None)
    """Told whenever the cache or the queue changed (the status publisher's trigger)."""
    on_server: Callable[[str, Server], None] = field(default=lambda name, server: None)
    """Told of each server's new state as the cache takes it (server.up and server.down
    are said then: a view a debounce later would miss a server up and down in between)."""
    generation: int = 0
    steps: dict[Ref, Step] = field(default_factory=dict)
    """The latest step of each capability a plan named (the status shows its reason)."""
    _pending: set[Ref] = field(default_factory=set)
    _all_pending: bool = False
    _uncertain: bool | None = None
    """Whether the cell was uncertain (a server of the spec down, a name unresolved) at the
    last keying: a wire to an endpoint the spec does not list is pruned only when it is not."""
    _keying: asyncio.Event = field(default_factory=asyncio.Event)
    _claimed: dict[Ref, Ref] = field(default_factory=dict)
    """Each capability held by a key being worked on, to that key."""
    _deferred: set[Ref] = field(default_factory=set)
    """Keys that waited for another key's capabilities: queued again when it is done."""
    _streaks: dict[tuple[object, ...], int] = field(default_factory=dict)
    _stopping: bool = False

    # ------------------------------------------------------------------ what changed

    def set_desired(self, desired: Desired, *, generation: int) -> None:
        """A new spec is in force: the keys whose desired wires changed are queued."""
        before = self.cache.desired
        self.generation = generation
        changed = spec_changes(before, desired)
        if changed is None:
            self._all_pending = True
        else:
            self._pending |= changed
        self.cache.set_desired(desired)
        self._wake()

    def server_changed(self, name: str, server: Server) -> None:
        """The informer saw ``name`` anew: the keys of what it had or has are queued."""
        self._pending |= self.cache.update(name, server)
        self.on_server(name, server)
        self._wake()

    def resync(self) -> None:
        """Queue every key (the periodic resync, a new leader, a reload of the memory)."""
        self._all_pending = True
        self._wake()

    def recall(self, saved: Actual | None) -> None:
        """Take a saved memory of down servers, and look at every key again."""
        self.cache.recall(saved)
        self.resync()

    def _wake(self) -> None:
        self._keying.set()
        self.on_change()

    def settled(self) -> bool:
        """No change waits to become keys, no key waits or is worked on, none is delayed."""
        return not self._pending and not self._all_pending and self.queue.idle()

    def working(self) -> int:
        """Keys queued or worked on, and changes not yet keyed (delayed keys aside)."""
        unkeyed = 1 if self._pending or self._all_pending else 0
        return len(self.queue) + self.queue.processing() + unkeyed

    # ------------------------------------------------------------------ running

    async def run(self) -> None:
        """Key the changes and work the keys until ``stop``."""
        async with asyncio.TaskGroup() as group:
            group.create_task(self._key_changes())
            for _ in range(max(1, self.workers)):
                group.create_task(self._work())

    def stop(self) -> None:
        """No new key is taken; calls in flight finish or time out."""
        self._stopping = True
        self.queue.shut_down()
        self._keying.set()

    async def _key_changes(self) -> None:
        """Turn what changed into keys, once per burst of changes. A change after a quiet
        while is keyed at once; the next keying comes no sooner than ``KEYING_SPACING``
        times the last one's cost after it (the refresh of the cache costs the cell), so
        that at plant scale a stream of scans is keyed in bursts and keying takes at most
        a third of the loop."""
        next_at = self.clock()
        while True:
            await self._keying.wait()
            wait = min(KEYING_WAIT_CAP, next_at - self.clock())
            await asyncio.sleep(max(0.0, wait))  # at least one turn: a burst lands together
            self._keying.clear()
            if self.queue.shut:
                return
            began = self.clock()
            self.key_changes()
            ended = self.clock()
            next_at = ended + KEYING_SPACING * (ended - began)

    def key_changes(self) -> set[Ref]:
        """Queue the keys of every change noted since the last call; return them."""
        if self.cache.desired is None:
            return set()
        keys = self.cache.all_keys() if self._all_pending else self.cache.keys_for(self._pending)
        uncertain = bool(self.cache.index.context.uncertain)
        if self._uncertain is not None and uncertain != self._uncertain:
            keys = self.cache.all_keys()  # cell-wide: any key's foreign wire may now be pruned
        self._uncertain = uncertain
        self._all_pending = False
        self._pending.clear()
        for key in sorted(keys):
            self.queue.add(key)
        return keys

    async def _work(self) -> None:
        while True:
            try:
                key = await self.queue.get()
            except QueueShutDown:
                return
            try:
                await self.reconcile(key)
            finally:
                self.queue.done(key)
                self.on_change()

    # ------------------------------------------------------------------ one key

    async def reconcile(self, key: Ref) -> KeyResult | None:
        """Plan the component named ``key`` from the cache and make its calls in order.

        None when there was nothing to do under this name: the component is named by
        another key now (queued instead), or waits for a key that holds part of it.
        """
        desired = self.cache.desired
        if desired is None:
            return None
        index = self.cache.index
        component = index.of(key)
        name = min(component)
        if name != key:
            self.queue.add(name)  # merged into another component, or a stale name
            return None
        if any(ref in self._claimed for ref in component):
            self._deferred.add(key)
            return None
        for ref in component:
            self._claimed[ref] = key
        reconcile_id = uuid.uuid4().hex[:12]
        structlog.contextvars.bind_contextvars(reconcile_id=reconcile_id, key=str(key))
        began = self.clock()
        steps: list[Step] = []
        error: str | None = None
        try:
            steps = await self._reconcile(desired, component, index.context, reconcile_id)
        except Exception as exc:  # a bug or an unforeseen answer: this key backs off alone
            error = f"{type(exc).__name__}: {exc}"
            self.queue.add_rate_limited(key)
        finally:
            for ref in component:
                if self._claimed.get(ref) == key:
                    del self._claimed[ref]
            for deferred in sorted(self._deferred):
                self.queue.add(deferred)
            self._deferred.clear()
            structlog.contextvars.unbind_contextvars("reconcile_id", "key")
        if error is None:
            self._requeue(key, steps)
        result = KeyResult(key, reconcile_id, self.clock() - began, tuple(steps), error)
        self.on_key(result)
        return result

    async def _reconcile(
        self, desired: Desired, component: frozenset[Ref], context: PlanContext, reconcile_id: str
    ) -> list[Step]:
        part, model = restrict(desired, self.cache.actual, component)
        the_plan = plan(part, model, context=context.only(component))
        self.on_plan(reconcile_id, the_plan, component)
        for ref in [r for r in self.steps if r in component]:
            del self.steps[ref]  # what the plan no longer names has no reason to show
        steps: list[Step] = []
        blocked: dict[Ref, Hold] = {}  # capabilities whose earlier action was not made
        for action in the_plan.actions:
            if self._stopping:
                break
            if action.target in blocked:
                step = Step(action, hold=blocked[action.target], reconcile_id=reconcile_id)
                steps.append(step)
                self.on_step(step)
                continue
            self._no_effect(action, model)
            step = await take_step(
                part,
                model,
                action,
                generation=self.generation,
                dry_run=self.dry_run,
                retries=self.retries,
                effector=self.effector,
                throttle=self.throttle,
                gate=self.gate,
                clock=self.clock,
            )
            step = replace(step, reconcile_id=reconcile_id)
            if (waits := later_wait(step, self.retries)) is not None:
                blocked[action.target] = waits
            steps.append(step)
            self.steps[action.target] = step
            self.on_step(step)
            outcome = step.outcome
            if outcome is not None and outcome.ok:
                model = apply(model, action)
                self.cache.assume(action)
            elif outcome is not None and outcome.unknown:
                self.cache.assume_maybe(action)
        self._streaks = _streaks(self._streaks, component, steps, pending=self.cache.assumed)
        return steps

    def _requeue(self, key: Ref, steps: Iterable[Step]) -> None:
        """Put the key back for the soonest hold that ends by itself; forget it if clean."""
        now, soonest = self.clock(), None
        clean, failed = True, False
        for step in steps:
            hold = step.hold
            if hold is None:
                if step.outcome is not None and not step.outcome.ok:
                    clean = False
                continue
            clean = False
            until = hold.until
            if hold.reason == "WaitingForRoom":
                until = now + REQUEUE_AFTER_ROOM
            if until is not None:
                soonest = until if soonest is None else min(soonest, until)
        for step in steps:  # a failed call's backoff ends when its book entry says
            if step.outcome is not None and not step.outcome.ok and not step.outcome.permanent:
                failed = True
                until = self.retries.until(step.action.target)
                if until is not None:
                    soonest = until if soonest is None else min(soonest, until)
        if clean:
            self.queue.forget(key)
        if soonest is not None:
            self.queue.add_after(key, max(0.0, soonest - now), retry=failed)

    def _no_effect(self, action: Action, model: Actual) -> None:
        """A call answered Good twice in a row and is planned a third time: the actor says
        yes and does nothing. Count it as a failure, so that backoff applies; with the
        fingerprint its step will have (the wiring as the key's earlier calls left it), so
        that the step is held rather than the failure forgotten."""
        if self._streaks.get(_identity(action), 0) >= NO_EFFECT_STREAK:
            self.retries.failed(
                action.target,
                fingerprint=_fingerprint(self.generation, model, action),
                reason=f"{action.op} answered Good but the cell did not change",
                permanent=False,
            )

    # ------------------------------------------------------------------ reading

    def claimed(self) -> dict[Ref, Ref]:
        """The capabilities held by keys being worked on now, to their keys."""
        return dict(self._claimed)


def _streaks(
    previous: dict[tuple[object, ...], int],
    component: frozenset[Ref],
    steps: list[Step],
    *,
    pending: Callable[[Ref], bool],
) -> dict[tuple[object, ...], int]:
    """The streaks after a key's reconcile: +1 for a Good answer, kept while held, gone
    otherwise; kept too while the effect of the call is only assumed (``pending``: its
    server was not scanned since, so that it is not planned is no proof it worked); the
    streaks of other components are left as they are."""
    streaks = {
        k: n for k, n in previous.items() if _target(k) not in component or pending(_target(k))
    }
    streaks.update(streaks_after(previous, steps))
    return streaks


def _target(identity: tuple[object, ...]) -> Ref:
    target = identity[1]
    assert isinstance(target, Ref), "an action's identity is (op, target, remote)"
    return target
