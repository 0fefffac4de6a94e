"""How a log line reads on a console: a sentence first, then only the fields that say something.

structlog's own ``ConsoleRenderer`` draws the line; the processors here prepare what it draws.
A line is, in this order:

1. the time (UTC, to the second) and the level, ``[warning ]``;
2. a sentence a plant engineer reads without knowing the code: ``wired turntable1/NORTH_CLIENT
   -> plotter1/SyncServer``, ``server plotter2 is down: connection refused``, ``drift
   turntable1/NORTH_CLIENT: MissingWire``. It is made from the event's fields (see
   ``SENTENCES``), and the fields it uses are not repeated. A line of a library or an event
   without a sentence shows its own text, then the logger's name if it is not ours;
3. the other fields, in the order the code passes them, then the long texts
   (``LAST_FIELDS``: ``message``, ``reason``, ``error``, ``errors``) last. Fields with no
   value (None, "", [], {}) and those for machines (``INTERNAL_FIELDS``: ``key``, the dedup
   key of the event log, and ``reconcile_id``, both in JSON lines) are left out, and so are
   the fields the sentence already says;
4. at most ``width`` characters (160): a long last text is cut with "…" (JSON lines and
   ``/status`` keep it whole); a traceback follows on its own lines.

Colour is the caller's choice (``configure_logging``: a terminal, and ``NO_COLOR`` unset).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, MutableMapping
from typing import Any

import structlog
from structlog.dev import Column, ConsoleRenderer, KeyValueColumnFormatter, LogLevelColumnFormatter
from structlog.typing import EventDict, Processor, WrappedLogger

WIDTH = 160
"""The longest console line, tracebacks aside."""

LAST_FIELDS = ("message", "reason", "error", "errors")
"""Long texts, shown last so that they are the part a narrow terminal or the cut hides."""

INTERNAL_FIELDS = ("key", "reconcile_id")
"""For machines, in JSON lines only: the event log's dedup key (it groups repeats) and the
pass a line comes from (on a console, the time says which lines belong together)."""

OUR_LOGGERS = ("wired",)
"""Loggers whose name is not shown: the sentence says what happened."""

LEVELS = ("debug", "info", "warning", "error", "critical")

ELLIPSIS = "…"

Sentence = Callable[[MutableMapping[str, Any]], str]


def _pop(fields: MutableMapping[str, Any], key: str) -> Any:
    return fields.pop(key, None)


def _subject(fields: MutableMapping[str, Any]) -> str:
    """``server/capability`` (or what there is of it), taken out of ``fields``."""
    server, capability = _pop(fields, "server"), _pop(fields, "capability")
    if server and capability:
        return f"{server}/{capability}"
    return str(server or capability or fields.get("key") or "?")


def _wire(fields: MutableMapping[str, Any], *, ok: bool) -> str:
    target = _subject(fields)
    op, remote = _pop(fields, "op"), _pop(fields, "remote")
    action = _pop(fields, "action")
    if op == "ClearWiring":
        what = f"{target} from {remote}" if remote else f"{target} (every wire)"
        verb = "unwired" if ok else "could not unwire"
    elif remote:
        what, verb = f"{target} -> {remote}", "wired" if ok else "could not wire"
    else:  # an event of an older shape: the action's own text
        what, verb = str(action or target), "applied" if ok else "could not apply"
    status, reason = _pop(fields, "status"), _pop(fields, "reason")
    permanent = bool(_pop(fields, "permanent"))
    if ok:
        return f"{verb} {what}"
    if reason and reason != status and reason != str(status).removeprefix("Bad"):
        fields["reason"] = reason
    then = "permanent" if permanent else "will retry"
    return f"{verb} {what}: {status} ({then})"


def _server(fields: MutableMapping[str, Any], *, up: bool) -> str:
    server = _pop(fields, "server") or fields.get("key")
    previous = _pop(fields, "previous")
    _pop(fields, "value")
    if up:
        return f"server {server} is up" + (" again" if previous == "down" else "")
    reason = _pop(fields, "reason")
    return f"server {server} is down" + (f": {reason}" if reason else "")


def _spec_loaded(fields: MutableMapping[str, Any]) -> str:
    servers, wires = _pop(fields, "servers"), _pop(fields, "wires")
    generation = _pop(fields, "generation")
    return f"spec loaded: {servers} servers, {wires} wires (generation {generation})"


def _spec_unresolved(fields: MutableMapping[str, Any]) -> str:
    _pop(fields, "suggestions")  # the message says "did you mean ...?"
    return f"spec name {_subject(fields)} is not a capability of its server"


def _daemon_started(fields: MutableMapping[str, Any]) -> str:
    version, port = _pop(fields, "version"), _pop(fields, "port")
    return f"wired {version} started: /status and /metrics on port {port}"


SENTENCES: Mapping[str, Sentence] = {
    "daemon.started": _daemon_started,
    "daemon.stopping": lambda f: "stopping: no new calls, closing the sessions",
    "daemon.stopped": lambda f: "stopped",
    "spec.loaded": _spec_loaded,
    "spec.rejected": lambda f: f"spec rejected: keeping generation {_pop(f, 'kept_generation')}",
    "spec.unresolved": _spec_unresolved,
    "spec.resolved": lambda f: f"spec name {_subject(f)} resolves again",
    "spec.watch_unavailable": lambda f: (
        f"cannot watch {_pop(f, 'folder')}: the spec file is polled instead"
    ),
    "drift.detected": lambda f: f"drift {_subject(f)}: {_pop(f, 'kind')}",
    "drift.resolved": lambda f: f"drift resolved {_subject(f)}: {_pop(f, 'kind')}",
    "wire.applied": lambda f: _wire(f, ok=True),
    "wire.failed": lambda f: _wire(f, ok=False),
    "server.up": lambda f: _server(f, up=True),
    "server.down": lambda f: _server(f, up=False),
    "reconcile.failed": lambda f: "a reconcile pass failed (a bug: keep this log)",
    "opcua.session_lost": lambda f: (
        "lost an OPC UA session; asyncua reconnects (details: --log-level debug)"
    ),
    "memory.loaded": lambda f: f"memory of down servers read from {_pop(f, 'path')}",
    "memory.saved": lambda f: f"memory of down servers written to {_pop(f, 'path')}",
}
"""The sentence of each of the daemon's events; each takes the fields it names."""


def sentence_of(event: Mapping[str, Any]) -> str:
    """The sentence a person reads for one event (as on the console), with its message or
    reason when it has one: for the page's lists."""
    fields = dict(event)
    name = str(fields.pop("event", ""))
    make = SENTENCES.get(name)
    text = make(fields) if make is not None else name
    detail = fields.get("message") or fields.get("reason")
    if isinstance(detail, str) and detail and detail != "Good" and detail not in text:
        text = f"{text}: {detail}"
    return text


def _empty(value: object) -> bool:
    return value is None or (isinstance(value, str | list | tuple | dict | set) and not value)


def _quoted(text: str) -> str:
    """``text`` as it is when it is one word, else in double quotes (JSON's escapes)."""
    if text and not any(c.isspace() or c in "\"'=" for c in text):
        return text
    return json.dumps(text, ensure_ascii=False)


def value_text(value: object) -> str:
    """How a field's value is written on a console line."""
    if isinstance(value, str):
        return _quoted(value)
    if isinstance(value, bool | int | float):
        return str(value).lower() if isinstance(value, bool) else str(value)
    if isinstance(value, list | tuple | set | frozenset):
        items = [str(v) for v in value]
        if all(item and "," not in item and _quoted(item) == item for item in items):
            return ",".join(items)
        return json.dumps(items, ensure_ascii=False)
    if isinstance(value, Mapping):
        return json.dumps(value, ensure_ascii=False, default=str)
    return _quoted(str(value))


def short_time(value: object) -> str:
    """An ISO timestamp to the second: ``2026-12-15T08:48:42Z``."""
    text = str(value)
    if len(text) > 19 and text[10] == "T":
        return text[:19] + "Z"
    return text


def humanize(_logger: WrappedLogger, _method: str, event_dict: EventDict) -> EventDict:
    """Turn a named event into its sentence and drop the fields that say nothing."""
    sentence = SENTENCES.get(str(event_dict.get("event")))
    if sentence is not None:
        event_dict["event"] = sentence(event_dict)
    for key in INTERNAL_FIELDS:
        event_dict.pop(key, None)
    logger = event_dict.get("logger")
    if isinstance(logger, str) and logger.split(".")[0] in OUR_LOGGERS:
        del event_dict["logger"]
    for key in [k for k, v in event_dict.items() if _empty(v)]:
        del event_dict[key]
    return event_dict


_COLUMNS = ("timestamp", "level", "event", "logger")
_AFTER_LINE = ("exception", "stack", "exc_info")


def order_fields(_logger: WrappedLogger, _method: str, event_dict: EventDict) -> EventDict:
    """The fields in the documented order: as given, then LAST_FIELDS."""
    tail = LAST_FIELDS
    middle = [k for k in event_dict if k not in tail]
    ordered = {k: event_dict[k] for k in (*middle, *tail) if k in event_dict}
    event_dict.clear()
    event_dict.update(ordered)
    return event_dict


def _length(event_dict: EventDict) -> int:
    """The length of the line ``ConsoleRenderer`` will write, without colours."""
    parts = [
        short_time(event_dict.get("timestamp", "")),
        f"[{'x' * max(len(level) for level in LEVELS)}]",
        str(event_dict.get("event", "")),
    ]
    if "logger" in event_dict:
        parts.append(f"[{event_dict['logger']}]")
    parts += [
        f"{k}={value_text(v)}"
        for k, v in event_dict.items()
        if k not in _COLUMNS and k not in _AFTER_LINE
    ]
    return len(" ".join(parts))


def fit(width: int = WIDTH) -> Processor:
    """A processor keeping the line within ``width``: the last long texts are cut first."""

    def fit_line(_logger: WrappedLogger, _method: str, event_dict: EventDict) -> EventDict:
        for key in reversed(LAST_FIELDS):
            over = _length(event_dict) - width
            if over <= 0:
                return event_dict
            if key not in event_dict:
                continue
            value = event_dict[key]
            text = "; ".join(map(str, value)) if isinstance(value, list | tuple) else str(value)
            keep = max(0, len(text) - over - len(ELLIPSIS) - 2)  # 2: quotes it may gain
            event_dict[key] = text[:keep] + ELLIPSIS if keep else ELLIPSIS
        over = _length(event_dict) - width
        if over > 0:
            text = str(event_dict.get("event", ""))
            event_dict["event"] = text[: max(8, len(text) - over - 1)] + ELLIPSIS
        return event_dict

    return fit_line


def processors(width: int = WIDTH) -> list[Processor]:
    """What runs before the renderer on a console, in order."""
    return [humanize, order_fields, fit(width)]


def renderer(*, colors: bool) -> ConsoleRenderer:
    """structlog's ConsoleRenderer with our columns: time, level, sentence, foreign logger."""
    styles = ConsoleRenderer.get_default_column_styles(colors)
    levels = {
        level: style + styles.bright
        for level, style in ConsoleRenderer.get_default_level_styles(colors).items()
        if level in LEVELS
    }
    return ConsoleRenderer(
        columns=[
            Column(
                "timestamp",
                KeyValueColumnFormatter(
                    key_style=None,
                    value_style=styles.timestamp,
                    reset_style=styles.reset,
                    value_repr=short_time,
                ),
            ),
            Column("level", LogLevelColumnFormatter(levels, reset_style=styles.reset)),
            Column(
                "event",
                KeyValueColumnFormatter(
                    key_style=None,
                    value_style=styles.bright,
                    reset_style=styles.reset,
                    value_repr=str,
                ),
            ),
            Column(
                "logger",
                KeyValueColumnFormatter(
                    key_style=None,
                    value_style=styles.logger_name,
                    reset_style=styles.reset,
                    value_repr=str,
                    prefix="[",
                    postfix="]",
                ),
            ),
            Column(
                "",
                KeyValueColumnFormatter(
                    key_style=styles.kv_key,
                    value_style="",
                    reset_style=styles.reset,
                    value_repr=value_text,
                ),
            ),
        ],
        sort_keys=False,
        exception_formatter=structlog.dev.plain_traceback,
    )
