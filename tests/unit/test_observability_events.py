"""Events: logged only on change, repeats counted, state transitions, context carried; a
server's outage over many passes is one server.down and one server.up."""

from __future__ import annotations

import json
import logging
import random
from collections.abc import Iterator, MutableMapping
from typing import Any, cast

import pytest
import structlog
from prometheus_client import CollectorRegistry
from structlog.testing import capture_logs

from tests.unit.fake_cell import desired_of, endpoint, lab
from wired.contract import Dialect
from wired.controller.reconciler import Reconciler, Step
from wired.controller.report import Reporter
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.model.actual import Remote, Rewire
from wired.model.cell import Cell
from wired.model.desired import Desired, Ref
from wired.model.plan import Action, DriftKind, Op
from wired.observability.events import SUMMARY_LIMIT, EventLog
from wired.observability.logging import (
    CHATTY_LIBRARIES,
    HANDLER_NAME,
    configure_logging,
    get_logger,
)
from wired.observability.metrics import Metrics
from wired.opcua.actuator import CallOutcome


class Clock:
    """A monotonic clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock() -> Clock:
    """A fresh hand-moved clock."""
    return Clock()


@pytest.fixture
def logs() -> Iterator[list[MutableMapping[str, Any]]]:
    """The event dicts logged during the test, in order."""
    with capture_logs() as captured:
        yield captured
    structlog.contextvars.clear_contextvars()


@pytest.fixture
def events(clock: Clock, logs: list[MutableMapping[str, Any]]) -> EventLog:
    """An EventLog on a capturing logger and the hand-moved clock."""
    return EventLog(log=get_logger("wired.events"), clock=clock)


def names(logs: list[MutableMapping[str, Any]]) -> list[str]:
    """The event names logged, in order."""
    return [str(entry["event"]) for entry in logs]


def test_first_event_is_logged_and_identical_ones_are_not(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """The same event for the same key with the same fields is logged once."""
    assert events.emit("drift.detected", key="w1", server="s1", kind="missing") is True
    assert events.emit("drift.detected", key="w1", server="s1", kind="missing") is False
    assert events.emit("drift.detected", key="w1", server="s1", kind="missing") is False
    assert names(logs) == ["drift.detected"]


def test_every_event_carries_name_server_capability_and_reconcile_id(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """A line has event, key, server, capability and the reconcile_id bound in contextvars."""
    structlog.contextvars.bind_contextvars(reconcile_id="r-7")
    events.emit("wire.applied", key="w1", server="s1", capability="Drill", provider="s2/Power")
    (entry,) = logs
    assert entry["event"] == "wire.applied"
    assert entry["key"] == "w1"
    assert entry["server"] == "s1"
    assert entry["capability"] == "Drill"
    assert entry["provider"] == "s2/Power"
    assert entry["reconcile_id"] == "r-7"


def test_reconcile_id_does_not_make_an_event_new(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """A different reconcile pass reporting the same thing is a repeat, not a change."""
    structlog.contextvars.bind_contextvars(reconcile_id="r-1")
    events.emit("drift.detected", key="w1", kind="missing")
    structlog.contextvars.bind_contextvars(reconcile_id="r-2")
    assert events.emit("drift.detected", key="w1", kind="missing") is False
    assert len(logs) == 1


def test_changed_fields_are_logged_at_once(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """Another value of a field for the same event and key is a change."""
    events.emit("drift.detected", key="w1", kind="missing")
    assert events.emit("drift.detected", key="w1", kind="wrong") is True
    assert [entry["kind"] for entry in logs] == ["missing", "wrong"]


def test_repeats_are_counted_never_logged_however_late(
    events: EventLog, logs: list[MutableMapping[str, Any]], clock: Clock
) -> None:
    """An identical event is not logged again, an hour later neither: it is counted."""
    events.emit("wire.failed", key="w1", error="timeout")
    for _ in range(4):
        clock.now += 900
        assert events.emit("wire.failed", key="w1", error="timeout") is False
    assert names(logs) == ["wire.failed"]
    assert "repeats" not in logs[0]


def test_a_field_passed_as_reconcile_id_does_not_make_an_event_new(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """Each pass passing its own reconcile_id (the cause of 283 lines in 12 s) is a repeat."""
    for number in range(38):
        events.emit("drift.detected", key="d1", kind="ServerUnreachable", reconcile_id=f"r{number}")
    assert names(logs) == ["drift.detected"]
    assert logs[0]["reconcile_id"] == "r0"


def test_summary_shows_repeated_events_with_count_and_times(
    events: EventLog, logs: list[MutableMapping[str, Any]], clock: Clock
) -> None:
    """summary() lists each repeated event with its fields, count, first and last time."""
    events.emit("drift.detected", key="d1", server="t1", kind="MissingWire", reconcile_id="r1")
    clock.now += 2.5
    events.emit("drift.detected", key="d1", server="t1", kind="MissingWire", reconcile_id="r2")
    events.emit("wire.applied", key="w1")  # seen once: not a repeat
    assert events.summary() == {
        "total": 1,
        "repeated": [
            {
                "event": "drift.detected",
                "key": "d1",
                "server": "t1",
                "kind": "MissingWire",
                "count": 2,
                "firstTime": "1970-01-01T00:16:40.000Z",
                "lastTime": "1970-01-01T00:16:42.500Z",
            }
        ],
    }


def test_summary_is_bounded_and_latest_first(events: EventLog, clock: Clock) -> None:
    """At most SUMMARY_LIMIT repeated events are listed, the most recently seen first."""
    for number in range(SUMMARY_LIMIT + 5):
        clock.now += 1
        events.emit("wire.failed", key=f"w{number}")
        events.emit("wire.failed", key=f"w{number}")
    summary = events.summary()
    repeated = cast(list[dict[str, object]], summary["repeated"])
    assert summary["total"] == SUMMARY_LIMIT + 5
    assert len(repeated) == SUMMARY_LIMIT
    assert repeated[0]["key"] == f"w{SUMMARY_LIMIT + 4}"


def test_a_change_is_logged_without_replaying_the_old_event(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """When the event changes, the new one is logged and the old one is not written again."""
    events.emit("drift.detected", key="w1", kind="missing")
    events.emit("drift.detected", key="w1", kind="missing")
    events.emit("drift.resolved", key="w1")
    assert names(logs) == ["drift.detected", "drift.resolved"]


def test_fields_without_value_are_left_out(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """server=None, capability=None and other None fields are not on the line."""
    events.emit("daemon.started", key="daemon", port=9464, spec=None)
    assert dict(logs[0]) == {
        "event": "daemon.started",
        "key": "daemon",
        "port": 9464,
        "log_level": "info",
    }


def test_detected_again_after_resolved_is_a_change(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """Events of one subject (drift.*) for one key replace each other, so A, B, A logs three."""
    events.emit("drift.detected", key="w1", kind="missing")
    events.emit("drift.resolved", key="w1")
    assert events.emit("drift.detected", key="w1", kind="missing") is True
    assert names(logs) == ["drift.detected", "drift.resolved", "drift.detected"]


def test_keys_and_subjects_are_independent(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """Interleaved events of other keys or other subjects do not make a repeat new."""
    for _ in range(3):
        events.emit("drift.detected", key="w1", kind="missing")
        events.emit("wire.failed", key="w1", error="timeout")
        events.emit("drift.detected", key="w2", kind="missing")
    assert names(logs) == ["drift.detected", "wire.failed", "drift.detected"]


def test_forget_makes_the_next_event_a_change(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """After forget(key) the same event is logged again, and its count starts anew."""
    events.emit("wire.applied", key="w1", provider="p")
    events.emit("wire.applied", key="w1", provider="p")
    events.forget("w1")
    assert events.summary()["total"] == 0
    assert events.emit("wire.applied", key="w1", provider="p") is True
    assert names(logs) == ["wire.applied", "wire.applied"]


def test_fields_with_lists_and_dicts_compare_by_value(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """Unhashable field values work and equal ones are repeats."""
    events.emit("spec.rejected", key="spec", errors=["a:1:2 bad"], where={"line": 1})
    assert events.emit("spec.rejected", key="spec", errors=["a:1:2 bad"], where={"line": 1}) is (
        False
    )
    assert len(logs) == 1


def test_state_logs_transitions_only(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """state() logs when a key's value changes and never twice for the same value."""
    assert events.state("server.up", "s1", "up", server="s1") is True
    assert events.state("server.up", "s1", "up", server="s1") is False
    assert events.state("server.down", "s1", "down", server="s1") is True
    assert events.state("server.down", "s1", "down", server="s1") is False
    assert events.state("server.up", "s1", "up", server="s1") is True
    assert [(e["event"], e["value"], e.get("previous")) for e in logs] == [
        ("server.up", "up", None),
        ("server.down", "down", "up"),
        ("server.up", "up", "down"),
    ]
    assert all(e["server"] == "s1" and "capability" not in e for e in logs)


def test_forget_resets_state_too(events: EventLog, logs: list[MutableMapping[str, Any]]) -> None:
    """After forget(key), the key's current value is logged again as a first observation."""
    events.state("server.down", "s1", "down")
    events.forget("s1")
    assert events.state("server.down", "s1", "down") is True
    assert ["previous" in e for e in logs] == [False, False]


def test_failures_are_warnings_and_the_rest_info(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """wire.failed, spec.rejected, server.down and reconcile.failed log at warning level."""
    for name in ("wire.failed", "spec.rejected", "server.down", "reconcile.failed"):
        events.emit(name, key="k")
    for name in ("drift.detected", "wire.applied", "spec.loaded", "daemon.started"):
        events.emit(name, key="k2")
    assert [e["log_level"] for e in logs] == ["warning"] * 4 + ["info"] * 4


@pytest.fixture
def restore_logging() -> Iterator[None]:
    """structlog and the stdlib loggers as they were, after a test that configured them."""
    levels = {name: logging.getLogger(name).level for name in ("", *CHATTY_LIBRARIES)}
    yield
    structlog.reset_defaults()
    root = logging.getLogger()
    for handler in [h for h in root.handlers if h.get_name() == HANDLER_NAME]:
        root.removeHandler(handler)
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)


@pytest.mark.usefixtures("restore_logging")
def test_secrets_in_event_fields_never_print(capsys: pytest.CaptureFixture[str]) -> None:
    """An event carrying password="x" through the real pipeline prints *** instead of x."""
    configure_logging(json=True)  # here, not in a fixture: capsys captures from the call on
    events = EventLog(log=get_logger("wired.events"))
    events.emit(
        "wire.failed",
        key="w1",
        server="opc.tcp://op:s3cr3t-pw@cell:4840",
        password="x-very-secret",
    )
    err = capsys.readouterr().err
    assert "x-very-secret" not in err
    assert "s3cr3t-pw" not in err
    line = json.loads(err)
    assert line["password"] == "***"
    assert line["server"] == "opc.tcp://op:***@cell:4840"


def _reporter(clock: Clock) -> Reporter:
    """A Reporter whose events, metrics and status use the hand-moved clock."""
    return Reporter(
        metrics=Metrics(registry=CollectorRegistry()),
        events=EventLog(log=get_logger("wired"), clock=clock),
        status=StatusBook(name="cell"),
        wall=clock,
    )


async def test_a_ten_second_outage_is_one_down_and_one_up_event(
    clock: Clock, logs: list[MutableMapping[str, Any]]
) -> None:
    """40 passes with plotter p1 down log one server.down, one server.up and one drift.detected;
    the repeats are counted in the summary instead."""
    world = lab()
    desired = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    reporter = _reporter(clock)
    reconciler = Reconciler(
        observer=world,
        effector=world,
        queue=RetryBook(clock=clock, rng=random.Random(7)),
        clock=clock,
        wall=clock,
        on_step=reporter.step,
        on_plan=reporter.planned,
    )

    async def passes(seconds: float) -> None:
        for _ in range(int(seconds / 0.25)):
            clock.now += 0.25
            report = await reconciler.reconcile(desired)
            reporter.pass_done(report, desired, generation=1, trigger="test")

    await passes(1)  # wired, converged
    before = len(logs)
    world.servers["p1"].up = False
    await passes(10)
    during = reporter.events.summary()
    world.servers["p1"].up = True
    await passes(1)
    lines = [(e["event"], e.get("server"), e.get("kind")) for e in logs[before:]]
    assert lines.count(("server.down", "p1", None)) == 1
    assert lines.count(("server.up", "p1", None)) == 1
    assert [line for line in lines if line[0] == "drift.detected"] == [
        ("drift.detected", "t1", "ServerUnreachable")
    ]
    assert ("drift.resolved", "t1", "ServerUnreachable") in lines
    assert len(lines) == len(set(lines))
    (repeated,) = cast(list[dict[str, object]], during["repeated"])
    assert (repeated["event"], repeated["count"]) == ("drift.detected", 40)


async def test_a_pass_binds_its_reconcile_id_for_every_line() -> None:
    """During a pass reconcile_id is bound in structlog's contextvars; after it, not."""
    world = lab()
    seen: list[object] = []
    observe = world.observe

    async def observing(desired: Desired) -> Cell:
        seen.append(structlog.contextvars.get_contextvars().get("reconcile_id"))
        return await observe(desired)

    world.observe = observing  # type: ignore[method-assign]
    clock = Clock()
    reconciler = Reconciler(
        observer=world, effector=world, queue=RetryBook(clock=clock), clock=clock, wall=clock
    )
    report = await reconciler.reconcile(desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer")))
    assert seen == [report.reconcile_id]
    assert "reconcile_id" not in structlog.contextvars.get_contextvars()


def test_wire_events_name_both_ends_with_plain_keys(
    clock: Clock, logs: list[MutableMapping[str, Any]]
) -> None:
    """A call's event names its far end by the spec's server name and its key is plain text."""
    world = lab()
    desired = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    reporter = _reporter(clock)
    reporter._desired = desired  # as spec_loaded sets it
    remote = Remote(endpoint("p1"), "ns=2;s=capability/SyncServer", "SyncServer")
    action = Action(
        Op.SET,
        Ref("t1", "NORTH_CLIENT"),
        remote,
        Rewire("ns=2;s=t1", Dialect.NATIVE, frozenset({"SetWiring"})),
        "+",
        DriftKind.MISSING_WIRE,
        "missing wire",
    )
    reporter.step(Step(action, outcome=CallOutcome(True, "SetWiring", "Good"), reconcile_id="r1"))
    (entry,) = logs
    assert entry["key"] == "call:t1/NORTH_CLIENT:SetWiring:p1/SyncServer"
    assert (entry["op"], entry["remote"]) == ("SetWiring", "p1/SyncServer")
