"""The keyed controller on a cell without sockets: keys, workers, a hung key, the invariant."""

from __future__ import annotations

import asyncio
import contextlib
import random

from prometheus_client import CollectorRegistry

from tests.unit.fake_cell import (
    FakeCapability,
    FakeServer,
    FakeWorld,
    desired_of,
    lab,
    swapped_turntables,
)
from tests.unit.fake_cell import FakeInformer as Informer
from wired.controller.cache import CellCache
from wired.controller.report import Reporter
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.controller.workers import Controller
from wired.controller.workqueue import WorkQueue
from wired.model.desired import Ref
from wired.model.plan import Action
from wired.observability.events import EventLog
from wired.observability.logging import get_logger
from wired.observability.metrics import Metrics
from wired.opcua.actuator import CallOutcome


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def controller(
    effector: object, clock: Clock | None = None, *, workers: int = 8, observer: object = None
) -> Controller:
    clock = clock or Clock()
    return Controller(
        cache=CellCache(),
        effector=effector,  # type: ignore[arg-type]
        retries=RetryBook(clock=clock, rng=random.Random(7)),
        queue=WorkQueue(clock=clock, rng=random.Random(7), observer=observer),  # type: ignore[arg-type]
        clock=clock,
        workers=workers,
    )


async def drain(c: Controller) -> None:
    """Key the changes and reconcile every queued key, one at a time, until none waits."""
    for _ in range(100):
        c.key_changes()
        key = c.queue.get_nowait()
        if key is None:
            return
        try:
            await c.reconcile(key)
        finally:
            c.queue.done(key)
    raise AssertionError("the queue did not empty")


async def test_keys_of_an_unwired_cell_wire_it() -> None:
    """Every component is a key; reconciling them wires the cell as the spec says."""
    world = lab()
    informer = Informer(world)
    c = informer.controller = controller(informer)
    d = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p2/SyncServer")
    )
    c.set_desired(d, generation=1)
    await informer.report(d)
    assert c.key_changes() == {Ref.parse("p1/SyncServer"), Ref.parse("p2/SyncServer")}
    await drain(c)
    assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]
    assert world.wired_to("t1/SOUTH_CLIENT") == ["p2/SyncServer"]
    assert c.settled()


async def test_a_change_of_one_server_queues_only_its_keys() -> None:
    """A wire removed behind the back on one turntable queues that turntable's key alone."""
    world = two_turntables()
    informer = Informer(world)
    c = informer.controller = controller(informer)
    d = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p2/SyncServer")
    )
    c.set_desired(d, generation=1)
    await informer.report(d)
    await drain(c)
    world.servers["t2"].capabilities["NORTH_CLIENT"].wires = []
    await informer.report(d, "t2")
    keys = c.key_changes()
    assert c.cache.key_of(Ref.parse("t2/NORTH_CLIENT")) in keys
    assert keys == c.cache.keys_of({Ref("t2", "NORTH_CLIENT"), Ref("t2", "SOUTH_CLIENT")})
    assert c.cache.key_of(Ref.parse("t1/NORTH_CLIENT")) not in keys
    await drain(c)
    assert world.wired_to("t2/NORTH_CLIENT") == ["p2/SyncServer"]


async def test_a_spec_edit_queues_the_keys_whose_wires_changed() -> None:
    """Moving t1's NORTH side from p1 to p3 queues the keys of t1, p1 and p3, not t2's."""
    world = two_turntables(plotters=3)
    informer = Informer(world)
    c = informer.controller = controller(informer)
    pairs = [("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p2/SyncServer")]
    c.set_desired(desired_of(world, *pairs), generation=1)
    await informer.report(c.cache.desired)  # type: ignore[arg-type]
    await drain(c)
    moved = desired_of(world, ("t1/NORTH_CLIENT", "p3/SyncServer"), pairs[1])
    c.set_desired(moved, generation=2)
    keys = c.key_changes()
    assert c.cache.key_of(Ref.parse("t2/NORTH_CLIENT")) not in keys
    assert c.cache.key_of(Ref.parse("t1/NORTH_CLIENT")) in keys
    await drain(c)
    assert world.wired_to("t1/NORTH_CLIENT") == ["p3/SyncServer"]


async def test_a_hung_call_holds_its_own_key_and_no_other() -> None:
    """While t1's SetWiring hangs, t2's key is reconciled and wired by another worker;
    t1's key is still being worked on, and never by two workers."""
    world = two_turntables()
    release = asyncio.Event()
    entered = asyncio.Event()

    class Hangs(Informer):
        async def execute(self, action: Action) -> CallOutcome:
            if action.target.server == "t1":
                entered.set()
                await release.wait()
            return await super().execute(action)

    informer = Hangs(world)
    c = informer.controller = controller(informer, Clock())
    d = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p2/SyncServer")
    )
    c.set_desired(d, generation=1)
    await informer.report(d)
    running = asyncio.create_task(c.run())
    try:
        await asyncio.wait_for(entered.wait(), 5)
        for _ in range(200):
            if world.wired_to("t2/NORTH_CLIENT") == ["p2/SyncServer"]:
                break
            await asyncio.sleep(0)
        assert world.wired_to("t2/NORTH_CLIENT") == ["p2/SyncServer"]
        t1_key = c.cache.key_of(Ref.parse("t1/NORTH_CLIENT"))
        assert c.queue.is_processing(t1_key)
        assert world.wired_to("t1/NORTH_CLIENT") == []
        release.set()
        for _ in range(200):
            if world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]:
                break
            await asyncio.sleep(0)
        assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]
    finally:
        c.stop()
        await asyncio.wait_for(running, 5)


async def test_a_retryable_failure_puts_its_key_back_after_the_backoff() -> None:
    """A failed call delays its key until the capability's backoff ends, counted as a
    retry; at that time it is tried again and succeeds."""
    world, clock = lab(), Clock()
    world.fail["t1/NORTH_CLIENT"] = "BadCommunicationError"
    registry = CollectorRegistry()
    reporter = Reporter(
        metrics=Metrics(registry=registry),
        events=EventLog(log=get_logger("wired")),
        status=StatusBook(name="cell"),
        wall=clock,
    )
    informer = Informer(world)
    c = informer.controller = controller(informer, clock, observer=reporter)
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    c.set_desired(d, generation=1)
    await informer.report(d)
    await drain(c)
    assert world.wired_to("t1/NORTH_CLIENT") == []
    assert c.queue.delayed() == 1
    assert registry.get_sample_value("wired_workqueue_retries_total") == 1.0
    del world.fail["t1/NORTH_CLIENT"]
    due = c.queue.next_due()
    assert due is not None
    assert due > clock.now
    await drain(c)
    assert world.wired_to("t1/NORTH_CLIENT") == []  # not before its time
    clock.now = due
    await drain(c)
    assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]


async def test_keys_worked_concurrently_with_random_latencies_keep_the_invariant() -> None:
    """Eight workers swapping every turntable's plotters, calls answering after random
    delays and one turntable's calls hanging: after every call no exclusive provider has
    two consumers, no capability is held by two keys at once, and every other key ends
    converged while the hung one is still at work."""
    rng = random.Random(5)
    world, pairs = swapped_turntables(12)
    worst: list[int] = []
    overlaps: list[int] = []
    hung = asyncio.Event()

    class Jittery(Informer):
        async def execute(self, action: Action) -> CallOutcome:
            assert self.controller is not None
            claimed = self.controller.claimed()
            overlaps.append(len(claimed) - len(set(claimed)))
            if action.target.server == "t0":
                hung.set()
                await asyncio.Event().wait()  # never answers
            await asyncio.sleep(rng.random() * 0.002)
            outcome = await super().execute(action)
            users: dict[str, int] = {}
            for server in world.servers.values():
                for capability in server.capabilities.values():
                    if not capability.provided:
                        for _, rep, _ in capability.wires:
                            users[rep] = users.get(rep, 0) + 1
            worst.append(max(users.values()))
            return outcome

    informer = Jittery(world)
    c = informer.controller = controller(informer, Clock(), workers=8)
    d = desired_of(world, *pairs)
    c.set_desired(d, generation=1)
    await informer.report(d)
    running = asyncio.create_task(c.run())
    try:
        for _ in range(2000):
            done = all(world.wired_to(r) == [p] for r, p in pairs if not r.startswith("t0/"))
            if done and hung.is_set():
                break
            await asyncio.sleep(0.001)
        for consumer, provider in pairs:
            if not consumer.startswith("t0/"):
                assert world.wired_to(consumer) == [provider]
        assert max(worst) == 1
        assert set(overlaps) == {0}
        assert c.queue.processing() == 1  # the hung key, and only it
    finally:
        c.stop()
        running.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await running


def two_turntables(*, plotters: int = 2) -> FakeWorld:
    world = lab(plotters=plotters)
    world.servers["t2"] = FakeServer(
        "t2", {s: FakeCapability(s, provided=False) for s in ("NORTH_CLIENT", "SOUTH_CLIENT")}
    )
    return world


async def test_a_call_assumed_survives_other_scans_until_its_servers_own() -> None:
    """After a successful SetWiring the cache counts it made, also when another server's
    scan lands first, until the server's own next scan says what it holds."""
    world = lab()
    informer = Informer(world)
    c = informer.controller = controller(informer)
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    c.set_desired(d, generation=1)
    await informer.report(d)
    north = Ref.parse("t1/NORTH_CLIENT")
    action = next(a for a in plan_of(c) if a.target == north)  # the SetWiring the planner wants
    c.cache.assume(action)  # as a worker does when the call answers Good (nothing called)
    assert c.cache.actual.listed(north)
    await informer.report(d, "p1")  # another server's scan, then a refresh of the wiring
    assert c.cache.refresh()
    assert c.cache.actual.listed(north), "the assumed wire was lost by another scan"
    await informer.report(d, "t1")  # t1's own scan: the world was not changed, so neither
    assert c.cache.refresh()
    assert not c.cache.actual.listed(north)


def plan_of(c: Controller) -> tuple[Action, ...]:
    from wired.model.plan import plan

    assert c.cache.desired is not None
    return plan(c.cache.desired, c.cache.actual).actions


async def test_a_set_wiring_without_answer_counts_as_made_only_while_its_server_is_down() -> None:
    """A SetWiring that got no answer changes nothing planned while its server is up (its
    next scan tells; its backoff is kept), and occupies the provider once it is down."""
    world = lab()
    informer = Informer(world)
    c = informer.controller = controller(informer)
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    c.set_desired(d, generation=1)
    await informer.report(d)
    north, p1 = Ref.parse("t1/NORTH_CLIENT"), Ref.parse("p1/SyncServer")
    action = next(a for a in plan_of(c) if a.target == north)
    c.cache.assume_maybe(action)
    c.cache.refresh()
    assert not c.cache.actual.listed(north)
    world.servers["t1"].up = False
    await informer.report(d, "t1")
    c.cache.refresh()
    assert c.cache.actual.listed(north)
    assert c.cache.actual.consumers(p1) == {north}


async def test_when_the_cell_becomes_certain_every_key_is_looked_at_again() -> None:
    """A wire to an endpoint the spec does not list is left while a server of the spec is
    down (it may be that server at a mistyped address); when that server comes back, the
    key of the wire is queued although its own servers did not change, and it is pruned."""
    world = two_turntables()
    informer = Informer(world)
    c = informer.controller = controller(informer)
    d = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p2/SyncServer")
    )
    foreign = ("SyncServer", "opc.tcp://ghost:4840", "ns=2;s=capability/SyncServer")
    world.servers["t1"].capabilities["SOUTH_CLIENT"].wires = [foreign]
    world.servers["p2"].up = False
    c.set_desired(d, generation=1)
    await informer.report(d)
    await drain(c)
    assert world.wired_to("t1/SOUTH_CLIENT") == ["ghost/SyncServer"]  # held while uncertain
    world.servers["p2"].up = True
    await informer.report(d, "p2")
    keys = c.key_changes()
    assert c.cache.key_of(Ref.parse("t1/SOUTH_CLIENT")) in keys
    await drain(c)
    assert world.wired_to("t1/SOUTH_CLIENT") == []
    assert world.wired_to("t2/NORTH_CLIENT") == ["p2/SyncServer"]
