"""Configure structlog for the process: JSON lines or a console, UTC timestamps, secrets redacted.

Our own code logs through structlog; libraries that use the standard library's ``logging``
(asyncua) are routed through the same processors, so every line on stderr has one format
and no line can bypass :func:`redact_secrets`.
"""

from __future__ import annotations

import logging
import re
import sys
from collections.abc import Mapping, Sequence
from typing import TextIO, cast

import structlog
from structlog.typing import EventDict, FilteringBoundLogger, Processor, WrappedLogger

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

# asyncua logs every session step at INFO; its warnings and errors are what an operator needs.
CHATTY_LIBRARIES = ("asyncua",)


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


def configure_logging(*, json: bool | None = None, level: str = "info") -> None:
    """Set up structlog and the stdlib root logger to write to stderr.

    ``json`` None means: JSON lines unless stderr is a terminal, where a coloured console
    renderer is easier on the eyes. Calling it again reconfigures from scratch.
    """
    threshold = _level_number(level)
    as_json = not sys.stderr.isatty() if json is None else json
    renderer: Processor = (
        structlog.processors.JSONRenderer()
        if as_json
        else structlog.dev.ConsoleRenderer(colors=True)
    )
    shared = _shared_processors()
    structlog.configure(
        processors=[add_logger_name, *shared, renderer],
        wrapper_class=structlog.make_filtering_bound_logger(threshold),
        logger_factory=_NamedWriteLoggerFactory(sys.stderr),
        # Not cached: tests and a reload may reconfigure, and loggers are few and long-lived.
        cache_logger_on_first_use=False,
    )
    _route_stdlib(threshold, shared, renderer)


def _route_stdlib(threshold: int, shared: Sequence[Processor], renderer: Processor) -> None:
    """Send the standard library's log records through the same processors and renderer."""
    handler = logging.StreamHandler(sys.stderr)
    handler.set_name(HANDLER_NAME)
    handler.setFormatter(
        structlog.stdlib.ProcessorFormatter(
            foreign_pre_chain=[structlog.stdlib.add_logger_name, *shared],
            processors=[structlog.stdlib.ProcessorFormatter.remove_processors_meta, renderer],
        )
    )
    root = logging.getLogger()
    for old in [h for h in root.handlers if h.get_name() == HANDLER_NAME]:
        root.removeHandler(old)
    root.addHandler(handler)
    root.setLevel(threshold)
    for name in CHATTY_LIBRARIES:
        logging.getLogger(name).setLevel(max(threshold, logging.WARNING))


def get_logger(name: str) -> FilteringBoundLogger:
    """A structlog logger whose lines carry ``logger=name``; usable before configuration."""
    # structlog.get_logger is typed Any: it returns a lazy proxy that becomes whatever
    # wrapper_class configure_logging chose, a filtering bound logger. The name goes to the
    # logger factory rather than into .bind(), which would build the logger now, with the
    # configuration of the moment, instead of when a line is written.
    return cast(FilteringBoundLogger, structlog.get_logger(name))
