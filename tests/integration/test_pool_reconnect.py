"""The session pool sees a restarted machine again at once, and backs off from a dead one."""

from __future__ import annotations

import random
import socket

from wired.opcua.pool import RECENT, RECENT_CAP, RECONNECT_CAP, SessionPool
from wired.opcua.settings import ConnectionSettings


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def closed_endpoint() -> str:
    """An endpoint on 127.0.0.1 where nothing listens."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"opc.tcp://127.0.0.1:{probe.getsockname()[1]}"


async def failures(pool: SessionPool, clock: Clock, count: int) -> list[float]:
    """Waits before the next attempt after each of ``count`` failed connects."""
    waits = []
    for _ in range(count):
        link = pool._links["m"]
        clock.now = max(clock.now, link.not_before)
        await pool.connect_all()
        waits.append(pool._links["m"].not_before - clock.now)
    return waits


def pool_on(endpoint: str, clock: Clock) -> SessionPool:
    pool = SessionPool(
        settings=lambda name: ConnectionSettings(),
        timeout=lambda name: 1.0,
        on_change=lambda name: None,
        clock=clock,
        rng=random.Random(1),
        subscribe=False,
    )
    pool.set_servers({"m": endpoint})
    return pool


async def test_a_lost_server_is_retried_every_few_seconds_for_two_minutes() -> None:
    """After a session is lost, reconnects wait at most RECENT_CAP seconds, however many
    attempts fail; long after the loss the wait grows to the full cap again."""
    clock = Clock()
    pool = pool_on(closed_endpoint(), clock)
    link = pool._links["m"]
    link.lost_at = clock.now  # as ``lost`` leaves it
    waits = await failures(pool, clock, 8)
    assert max(waits) <= RECENT_CAP
    clock.now = link.lost_at + RECENT + 1
    later = await failures(pool, clock, 8)
    assert max(later) > RECENT_CAP
    assert max(later) <= RECONNECT_CAP
    await pool.close()


async def test_a_server_never_seen_backs_off_to_the_full_cap() -> None:
    """A server that never answered is not hammered: its waits double past RECENT_CAP."""
    clock = Clock()
    pool = pool_on(closed_endpoint(), clock)
    waits = await failures(pool, clock, 8)
    assert max(waits) > RECENT_CAP
    await pool.close()
