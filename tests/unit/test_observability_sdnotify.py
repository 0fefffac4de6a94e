"""sd_notify without a socket: a no-op outside systemd, and the watchdog interval."""

from __future__ import annotations

import os
import socket

import pytest

from wired.observability.sdnotify import Notifier


def test_unset_notify_socket_is_a_no_op(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without NOTIFY_SOCKET, notify() opens no socket and raises nothing."""
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)

    def no_socket(*_args: object) -> socket.socket:
        raise AssertionError("a socket was opened")

    monkeypatch.setattr(socket, "socket", no_socket)
    notifier = Notifier.from_environment()
    assert notifier.enabled is False
    notifier.notify("READY=1", "STATUS=Reconciling")


def test_watchdog_interval_is_half_of_watchdog_usec() -> None:
    """WATCHDOG_USEC=10 s gives a ping every 5 s."""
    notifier = Notifier.from_environment({"WATCHDOG_USEC": "10000000"})
    assert notifier.watchdog_interval() == 5.0


def test_watchdog_interval_is_none_without_a_watchdog() -> None:
    """No WATCHDOG_USEC, or one that is not a positive integer, means no watchdog."""
    assert Notifier.from_environment({}).watchdog_interval() is None
    assert Notifier.from_environment({"WATCHDOG_USEC": "soon"}).watchdog_interval() is None
    assert Notifier.from_environment({"WATCHDOG_USEC": "0"}).watchdog_interval() is None


def test_watchdog_for_another_process_is_ignored() -> None:
    """WATCHDOG_PID naming another process means the watchdog is not ours."""
    env = {"WATCHDOG_USEC": "10000000", "WATCHDOG_PID": str(os.getpid() + 1)}
    assert Notifier.from_environment(env).watchdog_interval() is None
    env["WATCHDOG_PID"] = str(os.getpid())
    assert Notifier.from_environment(env).watchdog_interval() == 5.0
