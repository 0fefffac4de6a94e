"""structlog set-up: JSON or console lines, UTC timestamps, context, and secrets redacted;
the console for people (golden files, colour only on a terminal) and asyncua's noise demoted.

Regenerate the golden files after an intended change with WIRED_UPDATE_GOLDEN=1."""

from __future__ import annotations

import io
import json
import logging
import os
import pty
import re
import select
import time
from collections.abc import Iterator
from datetime import datetime, timedelta
from pathlib import Path

import pytest
import structlog
from structlog.testing import capture_logs

from wired.observability.console import WIDTH
from wired.observability.events import EventLog
from wired.observability.logging import (
    CHATTY_LIBRARIES,
    HANDLER_NAME,
    ReconnectNoise,
    configure_logging,
    get_logger,
    redact_secrets,
)

SECRET = "hunter2-do-not-print"


@pytest.fixture(autouse=True)
def _restore_logging() -> Iterator[None]:
    """Leave structlog, the stdlib loggers and the bound context as they were."""
    levels = {name: logging.getLogger(name).level for name in ("", *CHATTY_LIBRARIES)}
    yield
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)
    structlog.reset_defaults()
    structlog.contextvars.clear_contextvars()
    root = logging.getLogger()
    for handler in [h for h in root.handlers if h.get_name() == HANDLER_NAME]:
        root.removeHandler(handler)


def json_lines(err: str) -> list[dict[str, object]]:
    """The JSON objects of the captured stderr, one a line."""
    return [json.loads(line) for line in err.splitlines() if line.strip()]


def test_json_lines_carry_level_logger_and_iso_utc_timestamp(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """A JSON line has the event, level, logger name and an ISO timestamp in UTC."""
    configure_logging(json=True)
    get_logger("wired.test").info("spec.loaded", generation=3)
    (line,) = json_lines(capsys.readouterr().err)
    assert line["event"] == "spec.loaded"
    assert line["level"] == "info"
    assert line["logger"] == "wired.test"
    assert line["generation"] == 3
    stamp = str(line["timestamp"])
    assert stamp.endswith("Z")
    assert datetime.fromisoformat(stamp).utcoffset() == timedelta(0)


def test_bound_reconcile_id_appears_on_every_line(capsys: pytest.CaptureFixture[str]) -> None:
    """A reconcile_id bound in contextvars is on each line until it is unbound."""
    configure_logging(json=True)
    log = get_logger("wired.test")
    structlog.contextvars.bind_contextvars(reconcile_id="r-42")
    log.info("one")
    log.warning("two")
    structlog.contextvars.unbind_contextvars("reconcile_id")
    log.info("three")
    lines = json_lines(capsys.readouterr().err)
    assert [line.get("reconcile_id") for line in lines] == ["r-42", "r-42", None]


def test_secret_named_keys_never_print_their_value(capsys: pytest.CaptureFixture[str]) -> None:
    """Values of password/secret/token/credential keys, nested too, print as ***."""
    configure_logging(json=True)
    get_logger("wired.test").info(
        "connect",
        password=SECRET,
        DB_Password=SECRET,
        client_secret=SECRET,
        api_token=SECRET,
        credentials={"user": "bob", "pw": SECRET},
        settings={"auth": {"Token": SECRET}, "servers": ["a"]},
    )
    err = capsys.readouterr().err
    assert SECRET not in err
    (line,) = json_lines(err)
    assert line["password"] == "***"
    assert line["credentials"] == "***"
    assert line["settings"] == {"auth": {"Token": "***"}, "servers": ["a"]}


def test_url_passwords_are_masked_in_values_and_messages(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """user:password@ in a URL keeps the user and masks the password, wherever the URL is."""
    configure_logging(json=True)
    url = f"opc.tcp://operator:{SECRET}@cell-1:4840/freeopcua"
    get_logger("wired.test").info(f"connecting to {url}", endpoint=url, tried=[url])
    err = capsys.readouterr().err
    assert SECRET not in err
    (line,) = json_lines(err)
    assert line["endpoint"] == "opc.tcp://operator:***@cell-1:4840/freeopcua"
    assert line["tried"] == ["opc.tcp://operator:***@cell-1:4840/freeopcua"]


def test_objects_whose_text_holds_a_password_are_masked(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """An exception passed as a field prints with the password of its URL masked."""
    configure_logging(json=True)
    error = ConnectionRefusedError(f"opc.tcp://u:{SECRET}@host:4840 refused")
    get_logger("wired.test").warning("server.down", error=error, attempt=3, ok=False)
    err = capsys.readouterr().err
    assert SECRET not in err
    (line,) = json_lines(err)
    assert line["error"] == "opc.tcp://u:***@host:4840 refused"
    assert (line["attempt"], line["ok"]) == (3, False)


def test_api_keys_are_secret_but_a_bare_key_is_not() -> None:
    """api_key and Authorization are redacted; "key", which names an event's subject, is not."""
    out = redact_secrets(None, "info", {"api_key": "k1", "Authorization": "Bearer t", "key": "w1"})
    assert out == {"api_key": "***", "Authorization": "***", "key": "w1"}


def test_url_without_password_is_left_alone() -> None:
    """A URL with no userinfo, or a user without password, is not changed."""
    event = {"a": "opc.tcp://cell-1:4840", "b": "http://bob@host/x", "event": "e"}
    assert redact_secrets(None, "info", dict(event)) == event


def test_redact_secrets_is_a_plain_processor_function() -> None:
    """redact_secrets takes and returns an event dict like any structlog processor."""
    out = redact_secrets(None, "info", {"event": "e", "Secret": 1, "n": 2})
    assert out == {"event": "e", "Secret": "***", "n": 2}


def test_exception_text_is_redacted(capsys: pytest.CaptureFixture[str]) -> None:
    """A traceback whose message holds a URL with a password prints it masked."""
    configure_logging(json=True)
    try:
        raise ConnectionError(f"cannot reach opc.tcp://u:{SECRET}@host:4840")
    except ConnectionError:
        get_logger("wired.test").exception("server.down")
    err = capsys.readouterr().err
    assert SECRET not in err
    assert "opc.tcp://u:***@host:4840" in err


def test_stdlib_records_share_the_format_and_the_redaction(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """A library's stdlib log record comes out as a redacted JSON line with its logger name."""
    configure_logging(json=True)
    logging.getLogger("somelib.client").warning("retrying http://u:%s@h/", SECRET)
    err = capsys.readouterr().err
    assert SECRET not in err
    (line,) = json_lines(err)
    assert line["logger"] == "somelib.client"
    assert line["level"] == "warning"
    assert line["event"] == "retrying http://u:***@h/"


def test_level_drops_lines_below_it(capsys: pytest.CaptureFixture[str]) -> None:
    """With level="warning", info lines are dropped and warnings kept."""
    configure_logging(json=True, level="warning")
    log = get_logger("wired.test")
    log.info("quiet")
    log.warning("loud")
    assert [line["event"] for line in json_lines(capsys.readouterr().err)] == ["loud"]


def test_unknown_level_is_refused() -> None:
    """A level name that is not a logging level raises ValueError naming it."""
    with pytest.raises(ValueError, match="verbose"):
        configure_logging(level="verbose")


class _Terminal(io.StringIO):
    """A stderr stand-in that claims to be a terminal."""

    def isatty(self) -> bool:
        return True


def test_console_on_a_terminal_json_otherwise(monkeypatch: pytest.MonkeyPatch) -> None:
    """json=None picks the console renderer on a TTY and JSON lines on a pipe."""
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    configure_logging()
    get_logger("wired.test").info("hello", password=SECRET)
    text = terminal.getvalue()
    assert "hello" in text
    assert SECRET not in text
    assert not text.lstrip().startswith("{")

    pipe = io.StringIO()
    monkeypatch.setattr("sys.stderr", pipe)
    configure_logging()
    get_logger("wired.test").info("hello")
    assert json.loads(pipe.getvalue())["event"] == "hello"


def test_logger_made_before_configuration_follows_it(capsys: pytest.CaptureFixture[str]) -> None:
    """get_logger may be called first: lines use the configuration in force when written."""
    log = get_logger("wired.early")
    configure_logging(json=True)
    log.info("late")
    (line,) = json_lines(capsys.readouterr().err)
    assert line["logger"] == "wired.early"


def test_configuring_twice_installs_one_stdlib_handler() -> None:
    """Calling configure_logging again replaces its root handler instead of adding one."""
    configure_logging(json=True)
    configure_logging(json=True)
    ours = [h for h in logging.getLogger().handlers if h.get_name() == HANDLER_NAME]
    assert len(ours) == 1


# ---------------------------------------------------------------------- the console, for people

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "console"
STAMP = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ")
ESCAPE = "\x1b"


def _a_day_of_events() -> None:
    """A fixed set of events, ours and a library's, as the daemon logs them."""
    events = EventLog(log=get_logger("wired"))
    spec = "/etc/wired/cell.yaml"
    events.emit("daemon.started", key="daemon", version="0.1.0", port=9464, spec=spec)
    events.emit(
        "spec.loaded", key="spec", generation=1, source=spec, digest="90ef94cf4333", servers=8,
        wires=8,
    )  # fmt: skip
    structlog.contextvars.bind_contextvars(reconcile_id="1eb71fd97801")
    events.emit(
        "drift.detected",
        key="drift:turntable1/NORTH_CLIENT:MissingWire",
        server="turntable1",
        capability="NORTH_CLIENT",
        kind="MissingWire",
        message="turntable1/NORTH_CLIENT is not wired; the spec wires it to plotter1/SyncServer",
    )
    call = {"server": "turntable1", "reconcile_id": "1eb71fd97801", "op": "SetWiring"}
    events.emit(
        "wire.applied",
        key="call:turntable1/NORTH_CLIENT:SetWiring:plotter1/SyncServer",
        capability="NORTH_CLIENT",
        remote="plotter1/SyncServer",
        action="+ turntable1/NORTH_CLIENT -> SyncServer (missing wire to plotter1/SyncServer)",
        status="Good",
        reason="Good",
        message="",
        permanent=False,
        **call,
    )
    events.emit(
        "wire.failed",
        key="call:turntable1/SOUTH_CLIENT:SetWiring:plotter2/SyncServer",
        capability="SOUTH_CLIENT",
        remote="plotter2/SyncServer",
        action="+ turntable1/SOUTH_CLIENT -> SyncServer (missing wire to plotter2/SyncServer)",
        status="Timeout",
        reason="Timeout",
        message="no answer within 5 s",
        permanent=False,
        **call,
    )
    events.emit(
        "wire.applied",
        key="call:turntable2/NORTH_CLIENT:ClearWiring:*",
        server="turntable2",
        capability="NORTH_CLIENT",
        op="ClearWiring",
        status="Good",
        reason="Good",
        permanent=False,
    )
    structlog.contextvars.unbind_contextvars("reconcile_id")
    down = {"server": "plotter2", "endpoint": "opc.tcp://plotter2.cell:4843"}
    events.state("server.down", "server:plotter2", "down", reason="connection refused", **down)
    events.state("server.up", "server:plotter2", "up", **down)
    events.emit(
        "spec.rejected",
        key="spec-rejected",
        source=spec,
        errors=[
            "cell.yaml:3:5: unknown field 'wirse' (did you mean 'wires'?)",
            "cell.yaml:9:7: plotter9 is not a server of the spec: add it under servers",
        ],
        kept_generation=1,
    )
    logging.getLogger("asyncua.client.ua_client").warning("Received data for subscription %s", 3)
    events.emit("daemon.stopping", key="daemon")


@pytest.mark.parametrize(("name", "colors"), [("events.txt", False), ("events-colour.txt", True)])
def test_console_lines_match_golden_file(
    name: str, colors: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A fixed set of events renders exactly as the reviewed golden file (the time aside)."""
    monkeypatch.delenv("NO_COLOR", raising=False)
    stream: io.StringIO = _Terminal() if colors else io.StringIO()
    configure_logging(json=False, stream=stream)
    _a_day_of_events()
    text = STAMP.sub("2026-01-01T00:00:00Z", stream.getvalue())
    path = GOLDEN / name
    if os.environ.get("WIRED_UPDATE_GOLDEN"):
        path.parent.mkdir(exist_ok=True)
        path.write_text(text, encoding="utf-8")
    assert text == path.read_text(encoding="utf-8")


def test_console_lines_are_short_and_say_nothing_twice() -> None:
    """No line passes 160 characters (a long error is cut), none shows None or an internal
    key, and a call names its subject once."""
    stream = io.StringIO()
    configure_logging(json=False, stream=stream)
    _a_day_of_events()
    EventLog(log=get_logger("wired")).emit(
        "reconcile.failed", key="reconcile-failed", error="RuntimeError: " + "x" * 400
    )
    lines = stream.getvalue().splitlines()
    assert len(lines) == 12
    assert max(len(line) for line in lines) <= WIDTH
    for line in lines:
        assert "None" not in line
        assert "key=" not in line
        assert "reconcile_id" not in line
    wired = next(line for line in lines if " wired turntable1/NORTH_CLIENT" in line)
    assert wired.count("NORTH_CLIENT") == 1
    assert lines[-1].endswith('…"')


@pytest.mark.parametrize(
    ("terminal", "no_color", "coloured"),
    [
        (False, None, False),  # a file or a pipe
        (False, "1", False),
        (True, "1", False),  # NO_COLOR wins on a terminal
        (True, "", True),  # NO_COLOR set but empty does not count (no-color.org)
        (True, None, True),
    ],
)
def test_colour_only_on_a_terminal_without_no_color(
    terminal: bool, no_color: str | None, coloured: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Escape codes appear only when the stream is a TTY and NO_COLOR is unset or empty."""
    if no_color is None:
        monkeypatch.delenv("NO_COLOR", raising=False)
    else:
        monkeypatch.setenv("NO_COLOR", no_color)
    stream: io.StringIO = _Terminal() if terminal else io.StringIO()
    configure_logging(json=False, stream=stream)
    _a_day_of_events()
    try:
        raise ConnectionError("gone")
    except ConnectionError:
        get_logger("wired.test").exception("server.down", server="p1")
    assert (ESCAPE in stream.getvalue()) is coloured


def test_default_format_on_a_real_pty_is_coloured_console(monkeypatch: pytest.MonkeyPatch) -> None:
    """On a pseudo-terminal the default is the coloured console; with NO_COLOR, plain."""
    monkeypatch.delenv("NO_COLOR", raising=False)
    leader, follower = pty.openpty()
    with os.fdopen(follower, "w", encoding="utf-8") as tty:
        configure_logging(stream=tty)
        get_logger("wired").info("spec.loaded", servers=1, wires=2, generation=3)
        monkeypatch.setenv("NO_COLOR", "1")
        configure_logging(stream=tty)
        get_logger("wired").info("spec.loaded", servers=1, wires=2, generation=3)
        tty.flush()
        out = ""
        deadline = time.monotonic() + 5
        while out.count("\n") < 2 and time.monotonic() < deadline:
            ready, _, _ = select.select([leader], [], [], 0.1)
            if ready:  # a pty hands over what it has: one line, or both
                out += os.read(leader, 4096).decode()
    os.close(leader)
    first, second = out.splitlines()
    sentence = "spec loaded: 1 servers, 2 wires (generation 3)"
    assert ESCAPE in first
    assert sentence in first
    assert ESCAPE not in second
    assert second.endswith(sentence)


def test_json_lines_keep_every_field_but_none(capsys: pytest.CaptureFixture[str]) -> None:
    """JSON keeps event, level, timestamp, key and every field with a value; None ones go."""
    configure_logging(json=True)
    structlog.contextvars.bind_contextvars(reconcile_id="r-1")
    EventLog(log=get_logger("wired")).emit(
        "wire.applied",
        key="call:t1/N:SetWiring:p1/S",
        server="t1",
        capability="N",
        op="SetWiring",
        remote="p1/S",
        action="+ t1/N -> S (missing wire to p1/S)",
        status="Good",
        message="",
        permanent=False,
    )
    (line,) = json_lines(capsys.readouterr().err)
    assert set(line) == {
        "event", "level", "timestamp", "logger", "key", "server", "capability", "op", "remote",
        "action", "status", "message", "permanent", "reconcile_id",
    }  # fmt: skip
    assert line["reconcile_id"] == "r-1"


# ---------------------------------------------------------------------- asyncua's reconnect noise


def _lose_sessions(times: int) -> None:
    """What asyncua logs when its sessions to stopped servers break."""
    session = logging.getLogger("asyncua.client.ua_session.UaSession")
    for _ in range(times):
        try:
            raise ConnectionError("Connection is closed")
        except ConnectionError:
            session.exception("Publish iteration crashed; retrying in 1s")
        session.warning("close_session was called but connection is closed")
        logging.getLogger("asyncua.client.ua_client.UaClient").warning(
            "close_secure_channel was called but connection is closed"
        )
        try:  # asyncua 2.1's Client.disconnect of a client whose server is gone
            raise ConnectionError("Connection is closed")
        except ConnectionError:
            logging.getLogger("asyncua.client.client").exception(
                "close_session raised during disconnect; continuing teardown"
            )


def test_asyncua_reconnect_noise_is_one_line_of_ours(capsys: pytest.CaptureFixture[str]) -> None:
    """Eight lost sessions give one info line of ours and no error, warning or traceback."""
    configure_logging(json=True)
    _lose_sessions(8)
    logging.getLogger("asyncua.client.ua_client").warning("something else")
    lines = json_lines(capsys.readouterr().err)
    assert [(line["event"], line["level"]) for line in lines] == [
        ("opcua.session_lost", "info"),
        ("something else", "warning"),
    ]
    assert lines[0]["error"] == "ConnectionError: Connection is closed"
    assert "exception" not in lines[0]


def test_asyncua_reconnect_noise_is_kept_at_debug_level(capsys: pytest.CaptureFixture[str]) -> None:
    """With --log-level debug the library's own records appear, at debug, traceback and all."""
    configure_logging(json=True, level="debug")
    _lose_sessions(2)
    lines = json_lines(capsys.readouterr().err)
    assert lines[0]["event"] == "opcua.session_lost"
    assert {line["level"] for line in lines[1:]} == {"debug"}
    assert len(lines) == 9
    assert "ConnectionError" in str(lines[1]["exception"])


def test_a_new_burst_of_noise_after_a_quiet_minute_is_summarised_again() -> None:
    """The summary line comes once per burst: again only after NOISE_QUIET quiet seconds."""
    now = [0.0]
    with capture_logs() as logs:
        noise = ReconnectNoise(
            threshold=logging.INFO, log=get_logger("wired"), clock=lambda: now[0]
        )
        record = logging.LogRecord(
            "asyncua.client.ua_session.UaSession", logging.ERROR, __file__, 1,
            "Publish iteration crashed; retrying in 1s", (), None,
        )  # fmt: skip
        for moment in (0.0, 1.0, 30.0, 89.0, 150.0):
            now[0] = moment
            assert noise.filter(logging.makeLogRecord(record.__dict__)) is False
    assert len(logs) == 2
    assert noise.demoted == 5
