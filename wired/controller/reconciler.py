"""One reconcile pass: observe the cell, plan, call what the plan says, report what happened.

The pass sees the network only through two small protocols (``Observer``, ``Effector``)
so that its tests run on fakes. It splits the plan into independent batches (actions that
share no capability, ``wired.model.batches``) and runs up to ``workers`` of them at once,
each in plan order with its own running model of the wiring, updated only by calls that
succeeded: before each SetWiring it checks again that the provider has room, so a failed
break is never followed by a make that would put two consumers on an exclusive provider.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from collections.abc import Awaitable, Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Protocol

import structlog

from wired.controller.retries import Hold, RetryBook
from wired.controller.throttle import Throttle
from wired.model.actions import room_for
from wired.model.actual import Actual, actual_from_cell, recall, remember
from wired.model.batches import batches
from wired.model.cell import Cell
from wired.model.desired import Desired, Ref
from wired.model.plan import Action, Op, Plan, apply, plan
from wired.opcua.actuator import NOT_LEADER, CallOutcome


class Observer(Protocol):
    """Discovers the servers of the desired state."""

    async def observe(self, desired: Desired) -> Cell:
        """The cell as it is now (only the listed servers are contacted)."""
        ...

    def scanned(self) -> Mapping[str, int]:
        """The servers the last ``observe`` browsed (not taken from its cache), with the
        requests each cost."""
        ...


class Effector(Protocol):
    """Carries out one action on its server."""

    async def execute(self, action: Action) -> CallOutcome:
        """Call the wiring method; never raises for a failure of the call."""
        ...


class Memory(Protocol):
    """Where the down servers' memory outlives the process (``MemoryStore``: a file;
    ``wired.ha.memory``: etcd, shared by the members of a spec)."""

    async def load(self) -> Actual | None:
        """The saved memory, or None."""
        ...

    async def save(self, last_seen: Actual) -> bool:
        """Keep the down servers' part of ``last_seen``; True if written."""
        ...


@dataclass(frozen=True, slots=True)
class Step:
    """One action of the pass and what became of it."""

    action: Action
    outcome: CallOutcome | None = None
    hold: Hold | None = None
    """Why it was not called (backing off, permanent failure, dry run, no room now)."""
    duration: float = 0.0
    """Seconds the call took."""
    reconcile_id: str = ""


@dataclass(frozen=True, slots=True)
class BatchTiming:
    """One batch of calls of a pass: its size, how long it waited, how long it worked."""

    actions: int
    queued: float
    """Seconds from the end of discovery to the start of its first call."""
    took: float


@dataclass(frozen=True, slots=True)
class PassReport:
    """Everything one pass saw and did."""

    reconcile_id: str
    started: float
    duration: float
    discovery_duration: float
    cell: Cell
    actual: Actual
    plan: Plan
    steps: tuple[Step, ...] = ()
    after: Actual | None = None
    """The wiring once the successful calls are counted in."""
    batches: tuple[BatchTiming, ...] = ()
    scanned: Mapping[str, int] = field(default_factory=dict)
    """Servers browsed in this pass (the others came from the cache), with their requests."""

    @property
    def failed(self) -> tuple[Step, ...]:
        """Steps whose call failed."""
        return tuple(s for s in self.steps if s.outcome is not None and not s.outcome.ok)

    @property
    def applied(self) -> tuple[Step, ...]:
        """Steps whose call succeeded."""
        return tuple(s for s in self.steps if s.outcome is not None and s.outcome.ok)


@dataclass(slots=True)
class Reconciler:
    """Runs passes; owns the work queue's memory between them."""

    observer: Observer
    effector: Effector
    queue: RetryBook
    throttle: Throttle | None = None
    clock: Callable[[], float] = time.monotonic
    wall: Callable[[], float] = time.time
    on_step: Callable[[Step], None] = field(default=lambda step: None)
    """Told of each step as it happens (events carry the time of the call)."""
    on_plan: Callable[[str, Plan], None] = field(default=lambda reconcile_id, plan: None)
    """Told of each plan before its calls (drift is reported before its repair)."""
    memory: Memory | None = None
    """Where the down servers' part of ``_last_seen`` outlives a restart (None: nowhere)."""
    _last_seen: Actual | None = None
    """The previous pass's wiring: what a server that went down had (``remember``)."""
    _memory_loaded: bool = False
    _saved_first: bool = False
    """The next pass loads the saved memory although ``_last_seen`` exists (``reload_memory``)."""
    _streaks: dict[tuple[object, ...], int] = field(default_factory=dict)
    """How many passes in a row an action answered Good and was planned again."""
    workers: int = 8
    """Batches of calls made at once (``wired.model.batches``: they share no capability).
    Calls are short I/O waits; eight keep a commissioning of hundreds of servers brisk
    while the per-server throttle still bounds what one machine receives."""
    _running: dict[int, float] = field(default_factory=dict)
    gate: Callable[[], Awaitable[Hold | None]] | None = None
    """Asked before every call: a Hold when this daemon may not call now (``wired.ha``:
    it does not lead); None, no gate."""

    def reload_memory(self) -> None:
        """Start the next pass from the saved memory as well as what this process saw (a
        new leader takes what the previous one wrote of the down servers: ``recall``)."""
        self._memory_loaded = False
        self._saved_first = True

    def next_wakeup(self) -> float | None:
        """When a held action may be tried again: a backoff ends or a call token is due."""
        times = [t for t in (self.queue.next_wakeup(), self._next_token()) if t is not None]
        return min(times) if times else None

    def _next_token(self) -> float | None:
        return self.throttle.next_token() if self.throttle is not None else None

    async def reconcile(
        self, desired: Desired, *, generation: int = 0, dry_run: bool = False
    ) -> PassReport:
        """Observe, plan and (unless ``dry_run``) call; return what happened."""
        reconcile_id = uuid.uuid4().hex[:12]
        structlog.contextvars.bind_contextvars(reconcile_id=reconcile_id)  # on every line
        started, wall = self.clock(), self.wall()
        if self.memory is not None and not self._memory_loaded:
            self._memory_loaded = True  # what is saved from the first pass on is newer
            fresh = self._saved_first or self._last_seen is None
            if fresh:  # merged: the saved memory holds only the servers that were down
                self._last_seen = recall(self._last_seen, await self.memory.load())
            self._saved_first = False
        cell = await self.observer.observe(desired)
        discovered = self.clock()
        actual = remember(actual_from_cell(cell, desired), self._last_seen, desired)
        the_plan = plan(desired, actual)
        self.on_plan(reconcile_id, the_plan)
        self._no_effect(the_plan.actions, generation, actual)
        groups = batches(actual, the_plan)
        done: dict[int, Step] = {}
        timings: list[BatchTiming] = []
        bound = asyncio.Semaphore(max(1, self.workers))

        async def work(batch: tuple[Action, ...]) -> None:
            async with bound:
                began = self.clock()
                self._running[id(batch)] = began
                model = actual
                try:
                    blocked: dict[Ref, Hold] = {}
                    for action in batch:
                        if action.target in blocked:
                            step = Step(action, hold=blocked[action.target])
                        else:
                            step = await self._step(
                                desired, model, action, generation=generation, dry_run=dry_run
                            )
                            if (waits := later_wait(step, self.queue)) is not None:
                                blocked[action.target] = waits
                        step = replace(step, reconcile_id=reconcile_id)
                        done[id(action)] = step
                        self.on_step(step)
                        if step.outcome is not None and step.outcome.ok:
                            model = apply(model, action)
                finally:
                    del self._running[id(batch)]
                    timings.append(
                        BatchTiming(len(batch), began - discovered, self.clock() - began)
                    )

        try:
            async with asyncio.TaskGroup() as group:
                for batch in groups:
                    group.create_task(work(batch))
        finally:
            steps = [done[id(a)] for a in the_plan.actions if id(a) in done]
            model = actual
            for step in steps:
                if step.outcome is not None and step.outcome.ok:
                    model = apply(model, step.action)
            self._last_seen = _memory(model, steps)
        if self.memory is not None:
            await self.memory.save(self._last_seen)
        self._streaks = streaks_after(self._streaks, steps)
        structlog.contextvars.unbind_contextvars("reconcile_id")
        return PassReport(
            reconcile_id=reconcile_id,
            started=wall,
            duration=self.clock() - started,
            discovery_duration=discovered - started,
            cell=cell,
            actual=actual,
            plan=the_plan,
            steps=tuple(steps),
            after=model,
            batches=tuple(timings),
            scanned=dict(self.observer.scanned()),
        )

    def longest_running(self) -> float:
        """Seconds the longest-running batch of calls has been at work (0 when none is)."""
        if not self._running:
            return 0.0
        return self.clock() - min(self._running.values())

    def _no_effect(self, actions: tuple[Action, ...], generation: int, model: Actual) -> None:
        """A call answered Good in two passes in a row and is planned a third time: the
        actor says yes and does nothing. Count it as a failure, so that backoff applies.
        (Once could be someone undoing it right after us; twice in a row is the actor.)"""
        for action in actions:
            if self._streaks.get(_identity(action), 0) >= NO_EFFECT_STREAK:
                self.queue.failed(
                    action.target,
                    fingerprint=_fingerprint(generation, model, action),
                    reason=f"{action.op} answered Good but the cell did not change",
                    permanent=False,
                )

    async def _step(
        self, desired: Desired, model: Actual, action: Action, *, generation: int, dry_run: bool
    ) -> Step:
        return await take_step(
            desired,
            model,
            action,
            generation=generation,
            dry_run=dry_run,
            retries=self.queue,
            effector=self.effector,
            throttle=self.throttle,
            gate=self.gate,
            clock=self.clock,
        )


async def take_step(
    desired: Desired,
    model: Actual,
    action: Action,
    *,
    generation: int,
    dry_run: bool,
    retries: RetryBook,
    effector: Effector,
    throttle: Throttle | None,
    gate: Callable[[], Awaitable[Hold | None]] | None,
    clock: Callable[[], float],
) -> Step:
    """Call ``action`` unless something holds it (in this order: a backoff or permanent
    failure of its capability, a dry run, no room at its provider, the HA gate, the
    server's call throttle); record the outcome in ``retries``."""
    fingerprint = _fingerprint(generation, model, action)
    hold = retries.hold(action.target, fingerprint)
    if hold is not None:
        return Step(action, hold=hold)
    if dry_run:
        return Step(action, hold=Hold("DryRun", "dry run: nothing is called"))
    if not room_for(desired, model, action):
        return Step(action, hold=Hold("WaitingForRoom", "its provider is not free yet"))
    if gate is not None and (fenced := await gate()) is not None:
        return Step(action, hold=fenced)
    if throttle is not None and not throttle.take(action.target.server):
        message = f"server {action.target.server} had its share of calls this minute"
        return Step(action, hold=Hold("RateLimited", message, throttle.next_token()))
    began = clock()
    outcome = await effector.execute(action)
    took = clock() - began
    if outcome.status == NOT_LEADER:  # fenced right before the send: nothing went out
        return Step(action, hold=Hold("NotLeader", outcome.message))
    if outcome.ok:
        retries.succeeded(action.target)
    else:
        retries.failed(
            action.target,
            fingerprint=fingerprint,
            reason=f"{outcome.method} {outcome.status}: {outcome.message}".strip(": "),
            permanent=outcome.permanent,
        )
    return Step(action, outcome=outcome, duration=took)


def later_wait(step: Step, retries: RetryBook) -> Hold | None:
    """What the later actions of ``step``'s capability in the same plan wait for: the hold
    of a step that was held, the backoff of one that failed; None when it was made.

    They are not asked of the retry book: its entry for the capability is this step's, and
    a later action's other fingerprint would erase its backoff."""
    if step.hold is not None:
        return step.hold
    if step.outcome is not None and not step.outcome.ok:
        return Hold(
            "WaitingForEarlierCall",
            f"waits for {step.action.describe()}, which failed",
            retries.until(step.action.target),
        )
    return None


def _memory(model: Actual, steps: list[Step]) -> Actual:
    """What to remember of this pass: the wiring after its calls, and a SetWiring on a
    required capability that got no answer counted as maybe made (a server lost in the
    middle of a call may have done it; while it is down, both wires occupy providers)."""
    for step in steps:
        action, outcome = step.action, step.outcome
        if outcome is None or not outcome.unknown or action.op is not Op.SET:
            continue
        facts = model.capabilities.get(action.target)
        if action.remote is None or facts is None or facts.provided:
            continue
        listed = model.listed(action.target)
        if action.remote.address not in {r.address for r in listed}:
            model = model.with_wires(action.target, (*listed, action.remote))
    return model


NO_EFFECT_STREAK = 2


def _identity(action: Action) -> tuple[object, ...]:
    return (action.op, action.target, action.remote)


def streaks_after(
    previous: dict[tuple[object, ...], int], steps: list[Step]
) -> dict[tuple[object, ...], int]:
    """The streaks of ``steps``' actions after them: +1 for a Good answer, kept while held,
    gone otherwise (a call answered Good and planned again is counted, see ``_no_effect``)."""
    streaks = {}
    for step in steps:
        key = _identity(step.action)
        if step.outcome is not None and step.outcome.ok:
            streaks[key] = previous.get(key, 0) + 1
        elif step.outcome is None and key in previous:
            streaks[key] = previous[key]
    return streaks


def _fingerprint(generation: int, model: Actual, action: Action) -> object:
    """What must change for a failure of ``action`` to be worth another try at once:
    the spec, the target capability or its wires, or the remote end it is wired to."""
    remote = model.resolve(action.remote) if action.remote else None
    return (
        generation,
        action.op,
        action.remote,
        model.capabilities.get(action.target),
        model.listed(action.target),
        model.capabilities.get(remote) if remote else None,
    )
