"""What the daemon tells the outside: structured logs, events, metrics, probes and systemd."""

from wired.observability.events import EventLog
from wired.observability.http import ControlServer
from wired.observability.logging import configure_logging, get_logger, redact_secrets
from wired.observability.metrics import Metrics, StateSnapshot
from wired.observability.sdnotify import Notifier

__all__ = [
    "ControlServer",
    "EventLog",
    "Metrics",
    "Notifier",
    "StateSnapshot",
    "configure_logging",
    "get_logger",
    "redact_secrets",
]
