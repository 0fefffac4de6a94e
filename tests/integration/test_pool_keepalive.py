"""An idle session is kept alive by its subscription's keep-alives alone, and a link that
goes silent is declared lost from their absence."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace
from typing import Any
from urllib.parse import urlsplit

from asyncua import ua

from tests.integration.sdk_cell import gripper_server
from wired.opcua.pool import PUBLISHING_INTERVAL_MS, SessionPool
from wired.opcua.settings import ConnectionSettings
from wired.sim.proxy import LatencyProxy

KEEPALIVE = 1.0
"""Seconds between keep-alives asked of the server in these tests (the daemon asks 10)."""
TIMEOUT = 1.0


def pool_through(url: str, changes: list[str], told: asyncio.Event | None = None) -> SessionPool:
    def on_change(name: str) -> None:
        changes.append(name)
        if told is not None:
            told.set()

    pool = SessionPool(
        settings=lambda name: ConnectionSettings(),
        timeout=lambda name: TIMEOUT,
        on_change=on_change,
        keepalive=KEEPALIVE,
    )
    pool.set_servers({"gripper": url})
    return pool


async def test_an_idle_session_lives_on_keep_alives_and_a_silent_link_is_lost() -> None:
    """Through four keep-alive periods of silence from the daemon's side the session stays
    the same and keep-alives keep arriving; once the link stops carrying answers (the
    server's replies held for an hour), the session is declared lost within 1.5
    keep-alives plus one request timeout, and the pool is told."""
    async with gripper_server() as gripper:
        port = urlsplit(gripper.url).port
        assert port is not None
        proxy = LatencyProxy(host="127.0.0.1")
        public = await proxy.start(port)
        changes: list[str] = []
        told = asyncio.Event()
        pool = pool_through(f"opc.tcp://127.0.0.1:{public}", changes, told)
        try:
            assert await pool.connect("gripper")
            client = pool.client("gripper")
            subscription = pool._links["gripper"].subscription
            assert subscription.parameters.RequestedMaxKeepAliveCount == round(
                KEEPALIVE * 1000 / PUBLISHING_INTERVAL_MS
            )
            first = subscription.last_publish_at
            await asyncio.sleep(4 * KEEPALIVE)  # the idle time under test
            assert pool.client("gripper") is client
            assert changes == []
            assert subscription.last_publish_at is not None
            assert first is None or subscription.last_publish_at > first
            proxy.latency = 3600.0  # the link goes silent: nothing comes back
            loop = asyncio.get_running_loop()
            silent_at = loop.time()
            await asyncio.wait_for(told.wait(), 1.5 * KEEPALIVE + TIMEOUT + 3.0)
            assert pool.client("gripper") is None
            assert loop.time() - silent_at >= KEEPALIVE  # not before a keep-alive was missed
            assert changes == ["gripper"]
            assert pool.error("gripper") is not None
        finally:
            await pool.close()
            await proxy.stop()


async def test_a_revised_publishing_interval_keeps_the_asked_keep_alive() -> None:
    """A server that revises the publishing interval gets the keep-alive asked again for
    the interval it chose, so that a silent link is still seen within seconds."""
    updates: list[Any] = []

    async def update(parameters: Any) -> None:
        updates.append(parameters)

    revised = SimpleNamespace(
        parameters=ua.CreateSubscriptionParameters(
            RequestedPublishingInterval=200.0,
            RequestedLifetimeCount=10_000,
            RequestedMaxKeepAliveCount=225,  # what asyncua stretches it to: 45 s
            MaxNotificationsPerPublish=10_000,
        ),
        subscription_id=7,
        update=update,
    )
    pool = pool_through("opc.tcp://127.0.0.1:4840", [])
    await pool._keep_alive_every(revised)
    assert len(updates) == 1
    assert updates[0].SubscriptionId == 7
    assert updates[0].RequestedPublishingInterval == 200.0
    assert updates[0].RequestedMaxKeepAliveCount == round(KEEPALIVE * 1000 / 200.0)
    assert updates[0].RequestedLifetimeCount >= 3 * updates[0].RequestedMaxKeepAliveCount
    asked = SimpleNamespace(
        parameters=ua.CreateSubscriptionParameters(
            RequestedPublishingInterval=float(PUBLISHING_INTERVAL_MS),
            RequestedMaxKeepAliveCount=round(KEEPALIVE * 1000 / PUBLISHING_INTERVAL_MS),
        ),
        subscription_id=8,
        update=update,
    )
    await pool._keep_alive_every(asked)
    assert len(updates) == 1  # granted as asked: nothing more to say
