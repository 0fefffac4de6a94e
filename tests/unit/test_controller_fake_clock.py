"""The controller's loop run end to end on a fake clock and a fake informer: nothing sleeps.

``Controller.run`` (its keying task and its workers) is driven as the daemon drives it,
with the clock of the controller, the retry book and the work queue all one fake clock
that only the test moves. Informer and effector are ``tests.unit.fake_cell``'s fakes;
the loop is advanced by yielding to the event loop (``turns_until``), never by time.
"""

from __future__ import annotations

import asyncio
import random
from dataclasses import dataclass

from tests.unit.fake_cell import FakeInformer, FakeWorld, desired_of, lab
from tests.waits import idle_turns, turns_until
from wired.controller.cache import CellCache
from wired.controller.publisher import StatusPublisher, View
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.controller.workers import Controller, KeyResult
from wired.controller.workqueue import WorkQueue
from wired.model.desired import Ref
from wired.model.plan import Action, Op
from wired.opcua.actuator import CallOutcome

NORTH, SOUTH = Ref.parse("t1/NORTH_CLIENT"), Ref.parse("t1/SOUTH_CLIENT")


class Clock:
    """Seconds that pass only when the test says so."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


@dataclass(frozen=True)
class Call:
    """One call as the fake effector received it, at the fake time."""

    at: float
    op: Op
    target: Ref
    remote: str | None
    ok: bool


class RecordingInformer(FakeInformer):
    """The fake cell as informer and effector: each call is logged with the fake time, and
    the first ``fail[(op, ref)]`` such calls answer BadCommunicationError (retryable)."""

    def __init__(self, world: FakeWorld, clock: Clock, fail: dict[tuple[Op, Ref], int]) -> None:
        super().__init__(world)
        self.clock = clock
        self.fail = fail
        self.log: list[Call] = []
        self.worst = 0
        """The most consumers any exclusive provider had after any call."""

    async def execute(self, action: Action) -> CallOutcome:
        remote = None if action.remote is None else action.remote.endpoint.split("//")[1]
        left = self.fail.get((action.op, action.target), 0)
        if left:
            self.fail[(action.op, action.target)] = left - 1
            self.log.append(Call(self.clock(), action.op, action.target, remote, False))
            assert self.controller is not None
            assert self.controller.cache.desired is not None
            await self.report(self.controller.cache.desired, action.target.server)
            return CallOutcome(False, str(action.op), "BadCommunicationError", "told to fail")
        outcome = await super().execute(action)
        self.log.append(Call(self.clock(), action.op, action.target, remote, outcome.ok))
        users: dict[str, int] = {}
        for server in self.world.servers.values():
            for capability in server.capabilities.values():
                if not capability.provided:
                    for _, endpoint, _ in capability.wires:
                        users[endpoint] = users.get(endpoint, 0) + 1
        self.worst = max(self.worst, *users.values(), 0)
        return outcome


def ready(status: StatusBook) -> tuple[str, str]:
    """The summary Ready condition's status and reason."""
    condition = status.conditions["Ready"]
    return condition.status, condition.reason


@dataclass
class Loop:
    """A controller on the fake clock and a fake informer, and a status made from its views."""

    clock: Clock
    world: FakeWorld
    informer: RecordingInformer
    controller: Controller
    keys: list[KeyResult]
    status: StatusBook
    publisher: StatusPublisher


def crossed(fail: dict[tuple[Op, Ref], int]) -> Loop:
    """A turntable wired the wrong way round (NORTH to p1, SOUTH to p2, both plotters
    exclusive), a spec that swaps them, and calls that fail as ``fail`` says."""
    clock, world = Clock(), lab()
    world.wire("t1/NORTH_CLIENT", "p1/SyncServer")
    world.wire("t1/SOUTH_CLIENT", "p2/SyncServer")
    informer = RecordingInformer(world, clock, fail)
    keys: list[KeyResult] = []
    c = informer.controller = Controller(
        cache=CellCache(),
        effector=informer,
        retries=RetryBook(clock=clock, rng=random.Random(7)),
        queue=WorkQueue(clock=clock, rng=random.Random(7)),
        clock=clock,
        workers=4,
        on_key=keys.append,
    )
    status = StatusBook(name="cell")

    def viewed(view: View) -> None:
        assert c.cache.desired is not None
        status.record(view.report, c.cache.desired, now=clock(), working=view.working)

    publisher = StatusPublisher(
        cache=c.cache, controller=c, on_view=viewed, clock=clock, wall=clock
    )
    desired = desired_of(
        world, ("t1/NORTH_CLIENT", "p2/SyncServer"), ("t1/SOUTH_CLIENT", "p1/SyncServer")
    )
    c.set_desired(desired, generation=1)
    return Loop(clock, world, informer, c, keys, status, publisher)


def backing_off(c: Controller) -> bool:
    """Nothing is worked on or waits for a worker; one key waits for its backoff."""
    return c.working() == 0 and c.queue.delayed() == 1


def log(informer: RecordingInformer) -> list[tuple[Op, Ref, str | None, bool]]:
    return [(call.op, call.target, call.remote, call.ok) for call in informer.log]


async def test_the_loop_on_a_fake_clock_swaps_two_plotters_and_retries_on_its_backoff() -> None:
    """A scan of a turntable wired the wrong way round lands; its one key is made; the calls
    break before they make (no plotter ever has two consumers); a failing SetWiring is tried
    again exactly when its growing backoff ends on the fake clock, not before; and the cell
    ends Ready=True (Converged) with the controller settled."""
    loop = crossed({(Op.SET, NORTH): 2})
    clock, informer, c = loop.clock, loop.informer, loop.controller
    assert c.cache.desired is not None
    running = asyncio.create_task(c.run())
    try:
        await informer.report(c.cache.desired)  # the first scan of every server lands
        await turns_until(
            lambda: backing_off(c), what="the key worked on and put back for its backoff"
        )
        # One key for the four capabilities (the two sides cross over the two plotters),
        # named by its least capability.
        assert {r.key for r in loop.keys} == {Ref.parse("p1/SyncServer")}
        # Break before make: SOUTH lets go of p2 before NORTH takes it; SOUTH's SetWiring
        # waits for NORTH to let go of p1 (it has not: its SetWiring failed).
        assert log(informer) == [(Op.CLEAR, SOUTH, None, True), (Op.SET, NORTH, "p2:4840", False)]
        waiting = [s for r in loop.keys for s in r.steps if s.action.target == SOUTH and s.hold]
        assert waiting
        assert {s.hold.reason for s in waiting if s.hold} == {"WaitingForRoom"}
        assert {call.at for call in informer.log} == {1000.0}  # no time passed on any clock
        loop.publisher.publish()
        assert ready(loop.status) == ("False", "Drift")

        attempts = [1000.0]
        for backoff in ((0.25, 0.5), (0.5, 1.0)):  # base 0.5 s, doubling, equal jitter
            due = c.retries.until(NORTH)
            assert due is not None
            assert backoff[0] <= due - attempts[-1] <= backoff[1]
            assert c.queue.next_due() == due
            calls = len(informer.log)
            clock.now = due - 0.001
            assert c.queue.promote() == 0
            await idle_turns(200)  # whatever can happen without time passing happens
            assert len(informer.log) == calls, "retried before its backoff ended"
            clock.now = due
            assert c.queue.promote() == 1
            succeeds = backoff == (0.5, 1.0)
            made = calls + (2 if succeeds else 1)  # once NORTH let go of p1, SOUTH takes it
            await turns_until(
                lambda n=made: len(informer.log) == n and c.working() == 0,  # type: ignore[misc]
                what="the retry of t1/NORTH_CLIENT made once its backoff ended",
            )
            attempts.append(due)
            assert informer.log[calls] == Call(due, Op.SET, NORTH, "p2:4840", succeeds)

        assert informer.log[-1] == Call(attempts[-1], Op.SET, SOUTH, "p1:4840", True)
        await turns_until(c.settled, what="the controller settled after the retry succeeded")
        assert loop.world.wired_to("t1/NORTH_CLIENT") == ["p2/SyncServer"]
        assert loop.world.wired_to("t1/SOUTH_CLIENT") == ["p1/SyncServer"]
        assert informer.worst == 1
        assert len(informer.log) == 5  # a clear, the failing set three times, the other set
        loop.publisher.publish()
        assert ready(loop.status) == ("True", "Converged")
    finally:
        c.stop()
        await asyncio.wait_for(running, 5)


async def test_a_failed_clear_followed_by_a_set_of_the_same_side_waits_for_its_backoff() -> None:
    """A ClearWiring that fails, in a plan that then sets the same side, is not called again
    before its backoff ends, however many scans land meanwhile."""
    loop = crossed({(Op.CLEAR, SOUTH): 1})
    informer, c = loop.informer, loop.controller
    assert c.cache.desired is not None
    running = asyncio.create_task(c.run())
    try:
        await informer.report(c.cache.desired)
        await turns_until(
            lambda: backing_off(c) or c.settled(), what="the key worked on and put back"
        )
        assert log(informer) == [(Op.CLEAR, SOUTH, None, False)]
        assert backing_off(c)
    finally:
        c.stop()
        await asyncio.wait_for(running, 5)
