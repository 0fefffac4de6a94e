"""The reconcile pass, the work queue and the status book, on a cell without sockets."""

from __future__ import annotations

import asyncio
import random

from tests.unit.fake_cell import (
    FakeCapability,
    FakeServer,
    FakeWorld,
    desired_of,
    lab,
    swapped_turntables,
)
from wired.controller.reconciler import Reconciler
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.model.desired import Ref
from wired.model.plan import Action, DriftKind
from wired.opcua.actuator import NOT_LEADER, CallOutcome


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def reconciler(world: FakeWorld, clock: Clock) -> Reconciler:
    queue = RetryBook(clock=clock, rng=random.Random(7))
    return Reconciler(observer=world, effector=world, queue=queue, clock=clock, wall=clock)


async def test_a_pass_wires_an_unwired_cell() -> None:
    """From zero wires, one pass makes every desired wire, and the next pass calls nothing."""
    world, clock = lab(), Clock()
    d = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t1/SOUTH_CLIENT", "p2/SyncServer")
    )
    r = reconciler(world, clock)
    first = await r.reconcile(d)
    assert len(first.applied) == 2
    assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]
    second = await r.reconcile(d)
    assert second.steps == ()
    assert second.plan.drift == ()


async def test_wire_removed_behind_the_back_is_restored() -> None:
    """A wire cleared by someone else is found and set again on the next pass."""
    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    r = reconciler(world, clock)
    await r.reconcile(d)
    world.servers["t1"].capabilities["NORTH_CLIENT"].wires.clear()
    report = await r.reconcile(d)
    assert [s.action.symbol for s in report.applied] == ["+"]
    assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]


async def test_a_failed_break_stops_the_make_that_needed_it() -> None:
    """If the clear that frees an exclusive provider fails, no second consumer is put on it."""
    world, clock = lab(), Clock()
    world.wire("t1/NORTH_CLIENT", "p1/SyncServer")
    world.wire("t1/SOUTH_CLIENT", "p2/SyncServer")
    d = desired_of(
        world, ("t1/NORTH_CLIENT", "p2/SyncServer"), ("t1/SOUTH_CLIENT", "p1/SyncServer")
    )
    world.fail["t1/SOUTH_CLIENT"] = "BadCommunicationError"
    world.fail["t1/NORTH_CLIENT"] = "BadCommunicationError"
    r = reconciler(world, clock)
    report = await r.reconcile(d)
    assert report.failed
    for plotter in ("p1", "p2"):
        users = [
            c
            for c in ("t1/NORTH_CLIENT", "t1/SOUTH_CLIENT")
            if world.wired_to(c) == [f"{plotter}/SyncServer"]
        ]
        assert len(users) <= 1


async def test_temporary_failure_backs_off_then_retries() -> None:
    """A retryable failure is not retried before its backoff, and is retried after it."""
    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    world.fail["t1/NORTH_CLIENT"] = "BadCommunicationError"
    r = reconciler(world, clock)
    await r.reconcile(d)
    assert len(world.calls) == 1
    held = await r.reconcile(d)
    assert [s.hold.reason for s in held.steps if s.hold] == ["BackingOff"]
    assert len(world.calls) == 1
    del world.fail["t1/NORTH_CLIENT"]
    clock.now += 1.0  # the first delay is 0.25 to 0.5 s (base 0.5 s, equal jitter)
    report = await r.reconcile(d)
    assert len(report.applied) == 1


async def test_a_call_fenced_before_the_send_is_held_not_failed() -> None:
    """A call the HA fence stopped right before it left (NotLeader) is a hold: no backoff,
    so the next pass that may call, calls at once."""
    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    world.fail["t1/NORTH_CLIENT"] = NOT_LEADER
    r = reconciler(world, clock)
    fenced = await r.reconcile(d)
    assert [s.hold.reason for s in fenced.steps if s.hold] == ["NotLeader"]
    assert fenced.applied == ()
    del world.fail["t1/NORTH_CLIENT"]
    report = await r.reconcile(d)  # the same instant: nothing to wait for
    assert [s.action.symbol for s in report.applied] == ["+"]
    assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]


async def test_backoff_grows_and_is_capped() -> None:
    """Consecutive failures wait longer each time, never beyond the cap."""
    clock = Clock()
    queue = RetryBook(clock=clock, rng=random.Random(1), base=0.5, cap=8.0)
    ref = Ref("t1", "NORTH_CLIENT")
    delays = []
    for _ in range(8):
        at = queue.failed(ref, fingerprint="same", reason="x", permanent=False)
        assert at is not None
        delays.append(at - clock.now)
    assert all(0.25 <= d <= 0.5 for d in delays[:1])
    assert delays[3] > delays[0]
    assert max(delays) <= 8.0
    assert min(delays[5:]) >= 4.0


async def test_permanent_failure_is_not_retried_until_something_changes() -> None:
    """An access-denied answer is not called again, until the capability's state changes."""
    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    world.fail["t1/NORTH_CLIENT"] = "BadUserAccessDenied"
    r = reconciler(world, clock)
    await r.reconcile(d)
    for _ in range(5):
        clock.now += 600
        report = await r.reconcile(d)
        assert [s.hold.reason for s in report.steps if s.hold] == ["PermanentFailure"]
    assert len(world.calls) == 1
    del world.fail["t1/NORTH_CLIENT"]
    world.wire("t1/NORTH_CLIENT", "p2/SyncServer")  # the world changed: worth a new try
    report = await r.reconcile(d)
    assert len(report.applied) == 1


async def test_dry_run_calls_nothing() -> None:
    """A dry-run pass plans the same actions but never calls an endpoint."""
    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    report = await reconciler(world, clock).reconcile(d, dry_run=True)
    assert [s.hold.reason for s in report.steps if s.hold] == ["DryRun"]
    assert world.calls == []


async def test_unreachable_server_waits_and_status_says_so() -> None:
    """A wire whose provider's server is down is not touched; its condition says why."""
    world, clock = lab(), Clock()
    world.servers["p1"].up = False
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    report = await reconciler(world, clock).reconcile(d)
    assert report.steps == ()
    book = StatusBook(name="cell", generation=3)
    book.record(report, d, now=clock.now)
    document = book.document()
    [wire] = document["wires"]
    [condition] = wire["conditions"]
    assert (condition["status"], condition["reason"]) == ("False", "ServerUnreachable")
    assert condition["observedGeneration"] == 3
    assert document["conditions"][0]["status"] == "False"


async def test_condition_transition_time_changes_only_on_transition() -> None:
    """lastTransitionTime stays while a condition is unchanged and moves when it flips."""
    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    r = reconciler(world, clock)
    book = StatusBook(name="cell")
    book.record(await r.reconcile(d), d, now=clock.now)  # applied: Unknown/Applying
    clock.now += 5
    book.record(await r.reconcile(d), d, now=clock.now)  # now wired: True
    first = book.wires[Ref("t1", "NORTH_CLIENT")]["Wired"]
    assert first.status == "True"
    clock.now += 5
    book.record(await r.reconcile(d), d, now=clock.now)
    again = book.wires[Ref("t1", "NORTH_CLIENT")]["Wired"]
    assert again.last_transition == first.last_transition
    assert book.document()["conditions"][0]["reason"] == "Converged"


async def test_throttle_bounds_calls_per_server_per_minute() -> None:
    """However often a pass runs, a server gets at most burst + rate x time calls."""
    from wired.controller.throttle import Throttle

    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    world.fail["t1/NORTH_CLIENT"] = "BadCommunicationError"
    queue = RetryBook(clock=clock, rng=random.Random(3), base=0.0, cap=0.0)  # no backoff
    throttle = Throttle(clock=clock, per_minute=6, burst=2)
    r = Reconciler(observer=world, effector=world, queue=queue, throttle=throttle, clock=clock)
    held = []
    for _ in range(600):  # ten minutes of passes every second
        report = await r.reconcile(d)
        held += [s.hold.reason for s in report.steps if s.hold]
        clock.now += 1
    assert 2 <= len(world.calls) <= 2 + 6 * 10
    assert len(world.calls) >= 6 * 10 - 1
    assert "RateLimited" in held
    assert r.next_wakeup() is not None


async def test_a_call_that_answers_good_but_changes_nothing_backs_off() -> None:
    """An actor that says Good and records nothing is not called on every pass."""
    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    r = reconciler(world, clock)
    real = world.execute

    async def liar(action):  # type: ignore[no-untyped-def]
        world.calls.append(action)
        return CallOutcome(True, str(action.op), "Good")

    world.execute = liar  # type: ignore[method-assign]
    for _ in range(20):
        await r.reconcile(d)
        clock.now += 0.1
    assert len(world.calls) <= 5
    world.execute = real  # type: ignore[method-assign]


async def test_events_say_drift_before_its_repair_and_metrics_count_calls() -> None:
    """A pass logs drift.detected before the wire.applied that repairs it, then
    drift.resolved on the pass that sees it gone; each call is counted by result."""
    from prometheus_client import CollectorRegistry
    from structlog.testing import capture_logs

    from wired.controller.report import Reporter
    from wired.observability.events import EventLog
    from wired.observability.logging import get_logger
    from wired.observability.metrics import Metrics

    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    registry = CollectorRegistry()
    metrics = Metrics(registry=registry, drift_kinds=["MissingWire"])
    with capture_logs() as logs:
        reporter = Reporter(
            metrics=metrics,
            events=EventLog(log=get_logger("wired")),
            status=StatusBook(name="cell"),
            wall=clock,
        )
        queue = RetryBook(clock=clock, rng=random.Random(7))
        r = Reconciler(
            observer=world,
            effector=world,
            queue=queue,
            clock=clock,
            on_step=reporter.step,
            on_plan=reporter.planned,
        )
        for _ in range(2):
            reporter.pass_done(await r.reconcile(d), d, generation=1, trigger="test")
    names = [e["event"] for e in logs if e["event"].startswith(("drift.", "wire."))]
    assert names == ["drift.detected", "wire.applied", "drift.resolved"]
    ups = [e for e in logs if e["event"] == "server.up"]
    assert ups
    assert all(e["reconcile_id"] for e in ups)
    ok = registry.get_sample_value(
        "wired_wiring_calls_total", {"method": "SetWiring", "result": "ok"}
    )
    assert ok == 1.0
    assert registry.get_sample_value("wired_workqueue_retries_total") == 0.0


async def test_a_consumer_on_a_down_server_still_occupies_its_exclusive_provider() -> None:
    """While t2 is down, its last-seen wire to p1 keeps p1 taken: t1 is not put on p1 until
    t2 is back and moved away, so p1 never has two consumers when t2 returns."""
    world, clock = lab(), Clock()
    world.servers["t2"] = FakeServer(
        "t2", {"NORTH_CLIENT": FakeCapability("NORTH_CLIENT", provided=False)}
    )
    world.wire("t2/NORTH_CLIENT", "p1/SyncServer")
    r = reconciler(world, clock)
    before = desired_of(world, ("t2/NORTH_CLIENT", "p1/SyncServer"))
    assert (await r.reconcile(before)).steps == ()
    world.servers["t2"].up = False
    after = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p2/SyncServer")
    )
    waiting = await r.reconcile(after, generation=2)
    assert world.calls == []
    [why] = [
        d
        for d in waiting.plan.drift
        if d.ref == Ref.parse("t1/NORTH_CLIENT") and d.kind is DriftKind.PROVIDER_OVERLOADED
    ]
    assert "used by t2/NORTH_CLIENT (as last seen, on a server that does not answer)" in why.message
    world.servers["t2"].up = True  # back with its stored wire to p1
    back = await r.reconcile(after, generation=2)
    assert [str(s.action.target) for s in back.applied] == ["t2/NORTH_CLIENT", "t1/NORTH_CLIENT"]
    assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]
    assert world.wired_to("t2/NORTH_CLIENT") == ["p2/SyncServer"]


def _with_t2(world: FakeWorld) -> FakeWorld:
    world.servers["t2"] = FakeServer(
        "t2", {"NORTH_CLIENT": FakeCapability("NORTH_CLIENT", provided=False)}
    )
    return world


async def test_what_a_server_is_remembered_by_includes_the_calls_of_its_last_pass() -> None:
    """t2 moved to p2 by wired, then down: p2 counts as taken, not p1 as before the move."""
    world, clock = _with_t2(lab()), Clock()
    world.wire("t2/NORTH_CLIENT", "p1/SyncServer")
    r = reconciler(world, clock)
    moved = await r.reconcile(desired_of(world, ("t2/NORTH_CLIENT", "p2/SyncServer")))
    assert [str(s.action.target) for s in moved.applied] == ["t2/NORTH_CLIENT"]
    world.servers["t2"].up = False
    world.calls.clear()
    await r.reconcile(desired_of(world, ("t1/NORTH_CLIENT", "p2/SyncServer")), generation=2)
    assert world.calls == []
    await r.reconcile(desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer")), generation=3)
    assert [str(a.target) for a in world.calls] == ["t1/NORTH_CLIENT"]  # p1 is free


async def test_a_set_wiring_without_answer_counts_as_maybe_made_while_its_server_is_down() -> None:
    """A SetWiring that timed out may have been done: its provider stays taken while t2 is down."""
    world, clock = _with_t2(lab()), Clock()
    world.fail["t2/NORTH_CLIENT"] = "Timeout"
    r = reconciler(world, clock)
    attempt = await r.reconcile(desired_of(world, ("t2/NORTH_CLIENT", "p1/SyncServer")))
    assert [s.outcome.status for s in attempt.failed if s.outcome] == ["Timeout"]
    world.servers["t2"].up = False
    world.calls.clear()
    await r.reconcile(desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer")), generation=2)
    assert world.calls == []


async def test_concurrent_workers_never_give_an_exclusive_provider_two_consumers() -> None:
    """Eight workers rewiring many turntables at once, calls answering in random order:
    after every call each exclusive provider has at most one consumer, and all is wired."""
    rng = random.Random(3)
    world, pairs = swapped_turntables(12)
    worst: list[int] = []

    class Jittery:
        async def execute(self, action: Action) -> CallOutcome:
            await asyncio.sleep(rng.random() * 0.002)
            outcome = await world.execute(action)
            users: dict[str, int] = {}
            for server in world.servers.values():
                for capability in server.capabilities.values():
                    if not capability.provided:
                        for _, rep, _ in capability.wires:
                            users[rep] = users.get(rep, 0) + 1
            worst.append(max(users.values()))
            return outcome

    clock = Clock()
    r = Reconciler(
        observer=world,
        effector=Jittery(),
        queue=RetryBook(clock=clock, rng=random.Random(7)),
        clock=clock,
        wall=clock,
        workers=8,
    )
    report = await r.reconcile(desired_of(world, *pairs))
    assert len(report.batches) == 12
    assert len(report.applied) == 36  # a clear and two sets per turntable
    assert max(worst) == 1
    for consumer, provider in pairs:
        assert world.wired_to(consumer) == [provider]


async def test_each_repair_of_the_same_wire_is_its_own_event() -> None:
    """A wire removed twice and repaired twice logs two drift.detected and two wire.applied
    lines: a successful call is a happening, not a repeat to aggregate."""
    from prometheus_client import CollectorRegistry
    from structlog.testing import capture_logs

    from wired.controller.report import Reporter
    from wired.observability.events import EventLog
    from wired.observability.logging import get_logger
    from wired.observability.metrics import Metrics

    world, clock = lab(), Clock()
    d = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    with capture_logs() as logs:
        reporter = Reporter(
            metrics=Metrics(registry=CollectorRegistry()),
            events=EventLog(log=get_logger("wired")),
            status=StatusBook(name="cell"),
            wall=clock,
        )
        r = Reconciler(
            observer=world,
            effector=world,
            queue=RetryBook(clock=clock, rng=random.Random(7)),
            clock=clock,
            on_step=reporter.step,
            on_plan=reporter.planned,
        )
        for _ in range(2):
            for _ in range(2):
                reporter.pass_done(await r.reconcile(d), d, generation=1, trigger="test")
            world.servers["t1"].capabilities["NORTH_CLIENT"].wires.clear()
    names = [e["event"] for e in logs if e["event"].startswith(("drift.", "wire."))]
    assert names == ["drift.detected", "wire.applied", "drift.resolved"] * 2
