"""Configure structlog for the process: JSON lines or a console, UTC timestamps, secrets redacted.

Our own code logs through structlog; libraries that use the standard library's ``logging``
(asyncua) are routed through the same processors, so every line on stderr has one format
and no line can bypass :func:`redact_secrets`.

JSON lines are for machines (journald, the e2e harness): every field, ``event``, ``level``
and ``timestamp``. The console is for people (``wired.observability.console``): a sentence
first, then the fields that say something; in colour only on a terminal and never with
``NO_COLOR`` set (https://no-color.org). asyncua's own messages when a session is lost (it
retries by itself) go to debug level, with one line of ours per burst (``ReconnectNoise``).
"""

from __future__ import annotations

import logging
import os
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TextIO, cast

import structlog
from structlog.typing import EventDict, FilteringBoundLogger, Processor, WrappedLogger

from wired.observability import console

REDACTED = "***"

# Keys whose value is a secret whatever it looks like: db_password, api_token, client_secret,
# credentials, X-Auth-Token, Authorization, api_key... but not a bare "key" (events use it to
# name the wire or server they are about).
SECRET_KEY = re.compile(
    r"passw(or)?d|secret|token|credential|authori[sz]ation|(api|private|access)_?key",
    re.IGNORECASE,
)

# The userinfo part of a URL ("scheme://user:password@host"). Only the password is masked, so
# the line still tells which account was used.
URL_PASSWORD = re.compile(r"(?P<head>[A-Za-z][A-Za-z0-9+.\-]*://[^\s/@:]*):[^\s/@]*@")

# The name of the handler configure_logging installs on the root logger, so that calling it
# again replaces that handler instead of adding a second one.
HANDLER_NAME = "wired"

# asyncua logs every session step at INFO; its warnings and errors are what an operator needs
# (less its reconnect noise, see RECONNECT_NOISE). watchfiles says "1 change detected" at INFO
# for every save of the spec's folder; our spec.loaded says what counts.
CHATTY_LIBRARIES = ("asyncua", "watchfiles")

# What asyncua logs, at warning or error and with a traceback, each time a session it holds is
# lost: its publish loop retries every second until the session is closed. Our server.down
# event says which server and why, once; these go to debug level (``ReconnectNoise``).
RECONNECT_NOISE = (
    "Publish iteration crashed",
    "Connection supervisor iteration crashed",
    "Reconnect attempt failed",
    "close_session was called but connection is closed",
    "close_secure_channel was called but connection is closed",
    # asyncua 2.1 goes on closing a client whose server is gone, with a traceback each:
    "close_session raised during disconnect",
    "close_secure_channel raised during disconnect",
)

# A burst of reconnect noise (many servers lost at once, a session retrying) gets one summary
# line; the next one after this many quiet seconds gets another.
NOISE_QUIET = 60.0


def _mask_urls(text: str) -> str:
    """``text`` with the password of every URL in it replaced by "***"."""
    return URL_PASSWORD.sub(rf"\g<head>:{REDACTED}@", text)


def _mask(value: object) -> object:
    """``value`` with secrets masked: URLs in strings, secret keys in nested containers."""
    if isinstance(value, str):
        return _mask_urls(value)
    if isinstance(value, Mapping):
        return {
            k: REDACTED if isinstance(k, str) and SECRET_KEY.search(k) else _mask(v)
            for k, v in value.items()
        }
    if isinstance(value, list | tuple):
        return type(value)(_mask(v) for v in value)
    if value is None or isinstance(value, bool | int | float):
        return value
    # Anything else (an exception, a URL object) is rendered through str() or repr() later;
    # if that text holds a password, the masked text is logged instead of the object.
    text = str(value)
    return _mask_urls(text) if URL_PASSWORD.search(text) else value


def redact_secrets(_logger: WrappedLogger, _method: str, event_dict: EventDict) -> EventDict:
    """Replace the values of secret-named keys by "***" and mask passwords in URLs."""
    for key, value in list(event_dict.items()):
        if SECRET_KEY.search(key):
            event_dict[key] = REDACTED
        else:
            event_dict[key] = _mask(value)
    return event_dict


class _NamedWriteLogger(structlog.WriteLogger):
    """A WriteLogger that knows the name it was created for."""

    def __init__(self, file: TextIO, name: str) -> None:
        super().__init__(file)
        self.name = name


class _NamedWriteLoggerFactory:
    """Makes loggers writing to ``file``, named by the argument of ``structlog.get_logger``."""

    def __init__(self, file: TextIO) -> None:
        self._file = file

    def __call__(self, *args: object) -> _NamedWriteLogger:
        return _NamedWriteLogger(self._file, str(args[0]) if args else "")


def add_logger_name(logger: WrappedLogger, _method: str, event_dict: EventDict) -> EventDict:
    """Add ``logger=<name>`` for loggers made by :func:`get_logger`."""
    name = getattr(logger, "name", None)
    if name:
        event_dict.setdefault("logger", name)
    return event_dict


def _level_number(level: str) -> int:
    """The stdlib level number for a name like "info" or "WARNING"."""
    number = logging.getLevelNamesMapping().get(level.upper())
    if number is None:
        raise ValueError(f"unknown log level {level!r}: use debug, info, warning or error")
    return number


def _shared_processors() -> list[Processor]:
    """The processors every line goes through before it is rendered, ours and foreign ones."""
    return [
        structlog.contextvars.merge_contextvars,
        structlog.processors.add_log_level,
        structlog.processors.TimeStamper(fmt="iso", utc=True),
        structlog.processors.StackInfoRenderer(),
        # Tracebacks become text before redaction, so a URL in an exception message is masked
        # too; on a console this costs the pretty traceback, which is the safer trade.
        structlog.processors.format_exc_info,
        redact_secrets,
    ]


def wants_colour(stream: TextIO, environ: Mapping[str, str] | None = None) -> bool:
    """Whether to colour lines written to ``stream``: only on a terminal, never with NO_COLOR.

    NO_COLOR set to any non-empty value turns colour off (https://no-color.org).
    """
    if (os.environ if environ is None else environ).get("NO_COLOR"):
        return False
    return _is_terminal(stream)


def _is_terminal(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (ValueError, OSError):  # closed, or not a file at all
        return False


def configure_logging(
    *, json: bool | None = None, level: str = "info", stream: TextIO | None = None
) -> None:
    """Set up structlog and the stdlib root logger to write to ``stream`` (default stderr).

    ``json`` None means: JSON lines unless the stream is a terminal, where the console
    renderer is easier on the eyes. Calling it again reconfigures from scratch.
    """
    threshold = _level_number(level)
    out = sys.stderr if stream is None else stream
    as_json = not _is_terminal(out) if json is None else json
    renderer: Processor
    finishing: list[Processor]
    if as_json:
        renderer, finishing = structlog.processors.JSONRenderer(), []
    else:
        renderer, finishing = console.renderer(colors=wants_colour(out)), console.processors()
    shared = _shared_processors()
    structlog.configure(
        processors=[add_logger_name, *shared, *finishing, renderer],
        wrapper_class=structlog.make_filtering_bound_logger(threshold),
        logger_factory=_NamedWriteLoggerFactory(out),
        # Not cached: tests and a reload may reconfigure, and loggers are few and long-lived.
        cache_logger_on_first_use=False,
    )
    _route_stdlib(out, threshold, shared, [*finishing, renderer])


def _route_stdlib(
    out: TextIO, threshold: int, shared: Sequence[Processor], rendering: Sequence[Processor]
) -> None:
    """Send the standard library's log records through the same processors and renderer."""
    handler = logging.StreamHandler(out)
    handler.set_name(HANDLER_NAME)
    handler.addFilter(ReconnectNoise(threshold=threshold, log=get_logger("wired")))
    handler.setFormatter(
        structlog.stdlib.ProcessorFormatter(
            foreign_pre_chain=[structlog.stdlib.add_logger_name, *shared],
            processors=[structlog.stdlib.ProcessorFormatter.remove_processors_meta, *rendering],
        )
    )
    root = logging.getLogger()
    for old in [h for h in root.handlers if h.get_name() == HANDLER_NAME]:
        root.removeHandler(old)
    root.addHandler(handler)
    root.setLevel(threshold)
    for name in CHATTY_LIBRARIES:
        logging.getLogger(name).setLevel(max(threshold, logging.WARNING))


class ReconnectNoise(logging.Filter):
    """Demotes asyncua's reconnect noise (``RECONNECT_NOISE``) to debug level.

    The first record of a burst is replaced by one line of ours, ``opcua.session_lost``, at
    info level; the records themselves, tracebacks included, are kept for ``--log-level
    debug``. A record that is not noise passes unchanged.
    """

    def __init__(
        self,
        *,
        threshold: int,
        log: FilteringBoundLogger,
        clock: Callable[[], float] = time.monotonic,
        quiet: float = NOISE_QUIET,
    ) -> None:
        super().__init__()
        self._threshold = threshold
        self._log = log
        self._clock = clock
        self._quiet = quiet
        self._last: float | None = None
        self.demoted = 0
        """How many records were demoted so far."""

    def filter(self, record: logging.LogRecord) -> bool:
        """False to drop ``record``; a noise record is demoted to debug level first."""
        if not record.name.startswith("asyncua") or record.levelno <= logging.DEBUG:
            return True
        if not str(record.msg).startswith(RECONNECT_NOISE):
            return True
        now = self._clock()
        if self._last is None or now - self._last >= self._quiet:
            self._summarise(record)
        self._last = now
        self.demoted += 1
        record.levelno, record.levelname = logging.DEBUG, "DEBUG"
        return self._threshold <= logging.DEBUG

    def _summarise(self, record: logging.LogRecord) -> None:
        error = record.exc_info[1] if record.exc_info else None
        self._log.info(
            "opcua.session_lost",
            error=f"{type(error).__name__}: {error}".rstrip(": ") if error else record.getMessage(),
        )


def get_logger(name: str) -> FilteringBoundLogger:
    """A structlog logger whose lines carry ``logger=name``; usable before configuration."""
    # structlog.get_logger is typed Any: it returns a lazy proxy that becomes whatever
    # wrapper_class configure_logging chose, a filtering bound logger. The name goes to the
    # logger factory rather than into .bind(), which would build the logger now, with the
    # configuration of the moment, instead of when a line is written.
    return cast(FilteringBoundLogger, structlog.get_logger(name))
