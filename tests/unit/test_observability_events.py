"""Events: logged only on change, repeats aggregated, state transitions, context carried."""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator, MutableMapping
from typing import Any

import pytest
import structlog
from structlog.testing import capture_logs

from wired.observability.events import EventLog
from wired.observability.logging import (
    CHATTY_LIBRARIES,
    HANDLER_NAME,
    configure_logging,
    get_logger,
)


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
    """An EventLog on a capturing logger, with a 60 s repeat window."""
    return EventLog(log=get_logger("wired.events"), clock=clock, repeat_window=60.0)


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


def test_repeats_are_counted_and_carried_after_the_window(
    events: EventLog, logs: list[MutableMapping[str, Any]], clock: Clock
) -> None:
    """Repeats within the window are left out; the next one after it says repeats=N."""
    events.emit("wire.failed", key="w1", error="timeout")
    for _ in range(4):
        clock.now += 10
        assert events.emit("wire.failed", key="w1", error="timeout") is False
    clock.now += 30  # 70 s after the line
    assert events.emit("wire.failed", key="w1", error="timeout") is True
    assert [entry.get("repeats") for entry in logs] == [None, 4]
    clock.now += 10
    assert events.emit("wire.failed", key="w1", error="timeout") is False


def test_after_a_quiet_window_a_repeat_is_recalled_without_count(
    events: EventLog, logs: list[MutableMapping[str, Any]], clock: Clock
) -> None:
    """An identical event a window after the last line is logged again, with no repeats key."""
    events.emit("server.down", key="s1", server="s1")
    clock.now += 61
    assert events.emit("server.down", key="s1", server="s1") is True
    assert [("repeats" in entry) for entry in logs] == [False, False]


def test_a_change_writes_pending_repeats_first(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """When the event changes, one line of the old event with repeats=N precedes the new one."""
    events.emit("drift.detected", key="w1", kind="missing")
    events.emit("drift.detected", key="w1", kind="missing")
    events.emit("drift.detected", key="w1", kind="missing")
    events.emit("drift.resolved", key="w1")
    assert [(e["event"], e.get("kind"), e.get("repeats")) for e in logs] == [
        ("drift.detected", "missing", None),
        ("drift.detected", "missing", 2),
        ("drift.resolved", None, None),
    ]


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
    """After forget(key) the same event is logged again; pending repeats are written first."""
    events.emit("wire.applied", key="w1", provider="p")
    events.emit("wire.applied", key="w1", provider="p")
    events.forget("w1")
    assert events.emit("wire.applied", key="w1", provider="p") is True
    assert [e.get("repeats") for e in logs] == [None, 1, None]


def test_fields_with_lists_and_dicts_compare_by_value(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """Unhashable field values work and equal ones are repeats."""
    events.emit("spec.rejected", key="spec", errors=["a:1:2 bad"], where={"line": 1})
    assert events.emit("spec.rejected", key="spec", errors=["a:1:2 bad"], where={"line": 1}) is (
        False
    )
    assert len(logs) == 1


def test_flush_writes_every_pending_count(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """flush() writes one line per event with left-out repeats, and nothing twice."""
    for key in ("w1", "w2"):
        events.emit("wire.failed", key=key, error="timeout")
        events.emit("wire.failed", key=key, error="timeout")
    events.emit("wire.applied", key="w3")
    assert events.flush() == 2
    assert events.flush() == 0
    assert [(e["key"], e.get("repeats")) for e in logs[3:]] == [("w1", 1), ("w2", 1)]


def test_state_logs_transitions_only(
    events: EventLog, logs: list[MutableMapping[str, Any]]
) -> None:
    """state() logs when a key's value changes and never twice for the same value."""
    assert events.state("server.up", "s1", "up", server="s1") is True
    assert events.state("server.up", "s1", "up", server="s1") is False
    assert events.state("server.down", "s1", "down", server="s1") is True
    assert events.state("server.down", "s1", "down", server="s1") is False
    assert events.state("server.up", "s1", "up", server="s1") is True
    assert [(e["event"], e["value"], e["previous"]) for e in logs] == [
        ("server.up", "up", None),
        ("server.down", "down", "up"),
        ("server.up", "up", "down"),
    ]
    assert all(e["server"] == "s1" and "capability" in e for e in logs)


def test_forget_resets_state_too(events: EventLog, logs: list[MutableMapping[str, Any]]) -> None:
    """After forget(key), the key's current value is logged again as a first observation."""
    events.state("server.down", "s1", "down")
    events.forget("s1")
    assert events.state("server.down", "s1", "down") is True
    assert [e["previous"] for e in logs] == [None, None]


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
