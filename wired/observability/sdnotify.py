"""Tell systemd how the daemon is doing over the sd_notify datagram protocol.

The protocol is a few ``KEY=value`` lines in one datagram to the Unix socket named by
NOTIFY_SOCKET, so it is written here in a few lines rather than taken as a dependency. Outside
systemd (no NOTIFY_SOCKET) every call is a no-op. A failed send is logged once and otherwise
ignored: telling systemd is never a reason for the daemon itself to fail.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Mapping

from structlog.typing import FilteringBoundLogger

from wired.observability.logging import get_logger


def _socket_address(value: str) -> str | None:
    """The address to send to: a path, or an abstract name ("@name" becomes "\\0name")."""
    if value.startswith("@") and len(value) > 1:
        return "\0" + value[1:]
    if value.startswith("/"):
        return value
    return None  # vsock: and other families are not used by our deployments


def _watchdog_usec(environ: Mapping[str, str]) -> int | None:
    """WATCHDOG_USEC when it is a positive integer meant for this process, else None."""
    pid = environ.get("WATCHDOG_PID")
    if pid is not None and pid.strip() != str(os.getpid()):
        return None  # the watchdog is meant for another process (e.g. our parent)
    try:
        usec = int(environ.get("WATCHDOG_USEC", ""))
    except ValueError:
        return None
    return usec if usec > 0 else None


class Notifier:
    """Sends sd_notify messages to one socket, or does nothing when there is none."""

    def __init__(
        self,
        address: str | None,
        *,
        watchdog_usec: int | None = None,
        log: FilteringBoundLogger | None = None,
    ) -> None:
        self._address = address
        self._watchdog_usec = watchdog_usec
        self._log = log if log is not None else get_logger("wired.sdnotify")
        self._warned = False

    @classmethod
    def from_environment(
        cls,
        environ: Mapping[str, str] | None = None,
        *,
        log: FilteringBoundLogger | None = None,
    ) -> Notifier:
        """A notifier for NOTIFY_SOCKET and WATCHDOG_USEC (of ``os.environ`` by default)."""
        env = os.environ if environ is None else environ
        raw = env.get("NOTIFY_SOCKET", "")
        address = _socket_address(raw) if raw else None
        notifier = cls(address, watchdog_usec=_watchdog_usec(env), log=log)
        if raw and address is None:
            notifier._warn_once("sdnotify.unsupported_socket", notify_socket=raw)
        return notifier

    @property
    def enabled(self) -> bool:
        """Whether there is a socket to notify."""
        return self._address is not None

    def notify(self, *states: str) -> None:
        """Send ``states`` ("READY=1", "STATUS=...") as one datagram; never raises.

        "RELOADING=1" gets the "MONOTONIC_USEC=" line that systemd's Type=notify-reload
        requires unless the caller gave one.
        """
        if self._address is None or not states:
            return
        lines = list(states)
        if "RELOADING=1" in lines and not any(s.startswith("MONOTONIC_USEC=") for s in lines):
            lines.append(f"MONOTONIC_USEC={time.clock_gettime_ns(time.CLOCK_MONOTONIC) // 1000}")
        message = "\n".join(lines).encode()
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
                # Never wait on a full queue of a stuck systemd: drop the message instead.
                sock.setblocking(False)
                sock.sendto(message, self._address)
        except OSError as error:
            self._warn_once("sdnotify.send_failed", error=str(error), states=lines)

    def watchdog_interval(self) -> float | None:
        """Seconds between WATCHDOG=1 pings (half of WATCHDOG_USEC), None without a watchdog."""
        if self._watchdog_usec is None:
            return None
        return self._watchdog_usec / 2 / 1_000_000

    def _warn_once(self, event: str, **fields: object) -> None:
        """Log the first problem only: the next ping would log the same every few seconds."""
        if not self._warned:
            self._warned = True
            self._log.warning(event, **fields)
