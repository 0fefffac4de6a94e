"""sd_notify over a real Unix datagram socket: order, abstract names, reload, send errors."""

from __future__ import annotations

import socket
import time
import uuid
from collections.abc import Iterator, MutableMapping
from pathlib import Path
from typing import Any

import pytest
from structlog.testing import capture_logs

from wired.observability.logging import get_logger
from wired.observability.sdnotify import Notifier


@pytest.fixture
def listener(tmp_path: Path) -> Iterator[tuple[socket.socket, str]]:
    """A bound datagram socket in tmp_path playing systemd, and its path."""
    path = str(tmp_path / "notify.sock")
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind(path)
        sock.settimeout(2)
        yield sock, path


def received(sock: socket.socket, count: int) -> list[str]:
    """The next ``count`` datagrams, decoded."""
    return [sock.recv(4096).decode() for _ in range(count)]


def test_messages_arrive_in_order(
    listener: tuple[socket.socket, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each notify() is one datagram, its states one a line, in the order they were sent."""
    sock, path = listener
    monkeypatch.setenv("NOTIFY_SOCKET", path)
    notifier = Notifier.from_environment()
    assert notifier.enabled
    notifier.notify("READY=1", "STATUS=Watching 3 servers")
    notifier.notify("WATCHDOG=1")
    notifier.notify("STOPPING=1")
    assert received(sock, 3) == ["READY=1\nSTATUS=Watching 3 servers", "WATCHDOG=1", "STOPPING=1"]


def test_abstract_socket_names_are_supported(monkeypatch: pytest.MonkeyPatch) -> None:
    """NOTIFY_SOCKET=@name addresses the abstract socket of that name."""
    name = f"wired-test-{uuid.uuid4().hex}"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind("\0" + name)
        sock.settimeout(2)
        monkeypatch.setenv("NOTIFY_SOCKET", "@" + name)
        Notifier.from_environment().notify("READY=1")
        assert received(sock, 1) == ["READY=1"]


def test_reloading_carries_the_monotonic_time(listener: tuple[socket.socket, str]) -> None:
    """RELOADING=1 is sent with MONOTONIC_USEC, the monotonic clock now, as notify-reload asks."""
    sock, path = listener
    before = time.clock_gettime_ns(time.CLOCK_MONOTONIC) // 1000
    Notifier.from_environment({"NOTIFY_SOCKET": path}).notify("RELOADING=1")
    after = time.clock_gettime_ns(time.CLOCK_MONOTONIC) // 1000
    reloading, stamp = received(sock, 1)[0].split("\n")
    assert reloading == "RELOADING=1"
    key, _, usec = stamp.partition("=")
    assert key == "MONOTONIC_USEC"
    assert before <= int(usec) <= after


def test_a_given_monotonic_time_is_kept(listener: tuple[socket.socket, str]) -> None:
    """A caller's own MONOTONIC_USEC is sent as is, not doubled."""
    sock, path = listener
    Notifier.from_environment({"NOTIFY_SOCKET": path}).notify("RELOADING=1", "MONOTONIC_USEC=5")
    assert received(sock, 1) == ["RELOADING=1\nMONOTONIC_USEC=5"]


def test_send_errors_never_raise_and_are_logged_once(tmp_path: Path) -> None:
    """With nobody listening, notify() raises nothing and logs one warning for many sends."""
    entries: list[MutableMapping[str, Any]]
    with capture_logs() as entries:
        notifier = Notifier.from_environment(
            {"NOTIFY_SOCKET": str(tmp_path / "gone.sock")}, log=get_logger("wired.test")
        )
        for _ in range(3):
            notifier.notify("WATCHDOG=1")
    assert [(e["event"], e["log_level"]) for e in entries] == [("sdnotify.send_failed", "warning")]


def test_unsupported_socket_address_disables_with_one_warning() -> None:
    """A NOTIFY_SOCKET that is neither a path nor @name disables notifying, with a warning."""
    entries: list[MutableMapping[str, Any]]
    with capture_logs() as entries:
        notifier = Notifier.from_environment(
            {"NOTIFY_SOCKET": "vsock:2:1234"}, log=get_logger("wired.test")
        )
        notifier.notify("READY=1")
    assert notifier.enabled is False
    assert [e["event"] for e in entries] == ["sdnotify.unsupported_socket"]
