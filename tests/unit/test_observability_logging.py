"""structlog set-up: JSON or console lines, UTC timestamps, context, and secrets redacted."""

from __future__ import annotations

import io
import json
import logging
from collections.abc import Iterator
from datetime import datetime, timedelta

import pytest
import structlog

from wired.observability.logging import (
    CHATTY_LIBRARIES,
    HANDLER_NAME,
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
