"""One session per governed server, reused across passes and reconnected with backoff.

``connect_all`` brings every server of the spec up concurrently, each bounded by its own
timeout, so a dead server never holds up the others; a server that failed is not tried
again before its backoff (jittered, doubling to 30 s; to 2 s in the two minutes after a
session was lost, so a restarted machine is seen again at once) has passed. Each session also
carries a subscription to the server's GeneralModelChangeEvents, whose notifications
call ``on_change(name)``: a wire removed behind the daemon's back wakes it at once.

The subscription is also what proves an idle session alive: the server answers a
publish request at least every ``KEEPALIVE`` seconds (a keep-alive when nothing
happened), and asyncua's subscription watchdog declares the link lost when those answers
stop (a cable pulled, a box that froze), which ends the session here like any loss. No
other probe of a quiet session is made: with one, every server cost a request every few
seconds twice over.
"""

from __future__ import annotations

import asyncio
import random
import time
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

from asyncua import Client, ua

from wired.opcua.errors import describe
from wired.opcua.session import SESSION_TIMEOUT_MS, configure
from wired.opcua.settings import ConnectionSettings
from wired.session_close import close_quietly

PUBLISHING_INTERVAL_MS = 50
"""How often a server may report model changes: the floor of the repair latency."""
KEEPALIVE = 10.0
"""Seconds at most between a server's answers to the subscription's publish requests when
nothing happens (its keep-alives). A link that went silent is declared lost about 1.5
keep-alives later, plus the request timeout of the watchdog's last try; a closed
connection is seen at once. Each keep-alive costs one small exchange per server: 100 a
second on a plant of 1,000 machines."""
NO_PROBE = 24 * 3600.0
"""asyncua's own probe of a quiet session (a Read of ServerState every so many seconds):
off, for the subscription's keep-alive proves the same (asyncua's default is every 1 s)."""
STALE_CHECK = 0.5
"""asyncua's own interval between looks for a stale subscription: the least we use."""
RECONNECT_BASE = 0.5
RECONNECT_CAP = 30.0
RECENT = 120.0
"""Seconds after a session is lost during which reconnects stay quick: a machine restarted
for maintenance is usually back within a minute or two, and is seen at once."""
RECENT_CAP = 2.0
"""The longest wait between reconnects of a server lost less than ``RECENT`` seconds ago."""
RECONNECT_SHARE = 8
"""At most one server in this many is reconnected at once (at least two)."""
RECONNECT_SPREAD = 1.0
"""Seconds over which the others are spread again."""


@dataclass(slots=True)
class _Link:
    endpoint: str
    client: Client | None = None
    failures: int = 0
    not_before: float = 0.0
    error: str | None = None
    lost_at: float | None = None
    """When the session was lost (None: never had one, or connected since)."""
    subscription: Any = None
    lost: asyncio.Event = field(default_factory=asyncio.Event)


class SessionPool:
    """The daemon's sessions, by server name."""

    def __init__(
        self,
        *,
        settings: Callable[[str], ConnectionSettings],
        timeout: Callable[[str], float],
        on_change: Callable[[str], None],
        clock: Callable[[], float] = time.monotonic,
        rng: random.Random | None = None,
        subscribe: bool = True,
        client_name: str = "wired",
        keepalive: float = KEEPALIVE,
        on_event: Callable[[str, tuple[str, ...]], None] | None = None,
    ) -> None:
        """``client_name``: the application and session name servers see (``wired box-a``);
        ``keepalive``: seconds between the servers' keep-alives (``KEEPALIVE``);
        ``on_event``: told of each model-change event instead of ``on_change``, with the
        NodeIds its changes name as Affected (empty when it names none)."""
        self.subscribe = subscribe
        self.on_event = on_event
        self.keepalive = keepalive
        self.client_name = client_name
        self.settings = settings
        self.timeout = timeout
        self.on_change = on_change
        self.clock = clock
        self.rng = rng or random.Random()
        self._links: dict[str, _Link] = {}
        self._closing: set[asyncio.Task[None]] = set()
        self._event_filter: ua.EventFilter | None = None
        self.connects = 0

    def set_servers(self, endpoints: Mapping[str, str]) -> list[str]:
        """Follow the spec's servers; return names whose session was closed (gone or moved)."""
        dropped = [n for n, link in self._links.items() if endpoints.get(n) != link.endpoint]
        for name in dropped:
            link = self._links.pop(name)
            if link.client is not None:
                self._retire(link.client)
        for name, endpoint in endpoints.items():
            self._links.setdefault(name, _Link(endpoint))
        return dropped

    def drop(self, name: str) -> None:
        """Forget ``name``'s session and backoff (its settings changed): connect it afresh."""
        link = self._links.pop(name, None)
        if link is not None and link.client is not None:
            self._retire(link.client)

    def client(self, name: str) -> Client | None:
        """The connected client of ``name``, if it has one."""
        link = self._links.get(name)
        return link.client if link else None

    def error(self, name: str) -> str | None:
        """Why ``name`` has no session, if it has none."""
        link = self._links.get(name)
        return link.error if link else None

    def up(self) -> dict[str, bool]:
        """Which servers have a session."""
        return {name: link.client is not None for name, link in self._links.items()}

    def next_attempt(self) -> float | None:
        """When the next server without a session may be tried (each has its own jitter)."""
        times = [link.not_before for link in self._links.values() if link.client is None]
        return min(times) if times else None

    async def connect_all(self) -> None:
        """Connect the servers without a session whose backoff has passed (``due``), at once."""
        async with asyncio.TaskGroup() as group:
            for name in self.due():
                group.create_task(self.connect(name))

    def due(self, *, busy: Collection[str] = ()) -> list[str]:
        """The servers to connect now: each without a session whose backoff has passed.

        Servers never tried are all due at once. Of those that failed or were lost, at most
        a share (``RECONNECT_SHARE``, at least 2): when many servers come back at once, the
        rest get new jittered times instead of one burst. ``busy``: servers whose connection
        attempt is still under way (not due again meanwhile).
        """
        now = self.clock()
        waiting = [
            (link.not_before, n)
            for n, link in self._links.items()
            if link.client is None and n not in busy
        ]
        fresh = [n for _, n in waiting if self._links[n].failures == 0]
        due = sorted(w for w in waiting if now >= w[0] and self._links[w[1]].failures > 0)
        share = max(2, len(self._links) // RECONNECT_SHARE)
        for _, name in due[share:]:
            self._links[name].not_before = now + RECONNECT_SPREAD * (0.1 + 0.9 * self.rng.random())
        return [*fresh, *(n for _, n in due[:share])]

    async def connect(self, name: str) -> bool:
        """Try to give ``name`` a session (bounded by its timeout); True if it has one."""
        if name not in self._links:
            return False
        await self._connect(name)
        link = self._links.get(name)
        return link is not None and link.client is not None

    async def _connect(self, name: str) -> None:
        link = self._links[name]
        # Without a subscription, nothing else would see a link that went silent.
        probe = NO_PROBE if self.subscribe else self.keepalive
        client = Client(link.endpoint, timeout=self.timeout(name), watchdog_intervall=probe)
        client.session_timeout = SESSION_TIMEOUT_MS
        # asyncua looks for a stale subscription every 0.5 s and per client (a private
        # setting, with no public one): 2,000 wake-ups a second at 1,000 servers, 19 % of
        # the daemon's idle CPU there. A subscription is stale only after 1.5 keep-alives
        # (15 s), so a look every quarter keep-alive finds it as surely.
        client._stale_check_interval = max(STALE_CHECK, self.keepalive / 4)

        async def connection_lost(exc: Exception) -> None:
            # asyncua's watchdogs saw the link die (the socket closed, or the keep-alives
            # stopped and the subscription could not be made again).
            if self._links.get(name) is link and link.client is client:
                self.lost(name, f"the link to the server was lost ({describe(exc)})")

        client.connection_lost_callback = connection_lost
        # What a server's session list (and an actor's call record) shows: who is connected.
        client.name = client.description = self.client_name
        try:
            await configure(client, self.settings(name))
            async with asyncio.timeout(self.timeout(name)):
                await client.connect()
                if self.subscribe:
                    link.subscription = await self._subscribe(name, client)
        except Exception as exc:  # each server's failure is its own; the others go on
            link.failures += 1
            link.error = describe(exc, timeout=self.timeout(name))
            now = self.clock()
            recent = link.lost_at is not None and now - link.lost_at < RECENT
            cap = RECENT_CAP if recent else RECONNECT_CAP
            delay = min(RECONNECT_BASE * 2 ** (link.failures - 1), cap)
            link.not_before = now + delay * (0.5 + 0.5 * self.rng.random())
            client.disconnect_socket()
            return
        if self._links.get(name) is not link:  # dropped from the spec while connecting
            self._retire(client)
            return
        self.connects += 1
        link.client, link.failures, link.error, link.lost_at = client, 0, None, None

    async def _subscribe(self, name: str, client: Client) -> Any:
        pool = self

        class Handler:
            def event_notification(self, event: Any) -> None:
                if pool.on_event is None:
                    pool.on_change(name)
                    return
                changes = getattr(event, "Changes", None) or []
                named = (getattr(change, "Affected", None) for change in changes)
                affected = tuple(str(n.to_string()) for n in named if isinstance(n, ua.NodeId))
                pool.on_event(name, affected)

            def status_change_notification(self, status: Any) -> None:
                pool.lost(name, "the subscription reported a status change")

        parameters = ua.CreateSubscriptionParameters(
            RequestedPublishingInterval=PUBLISHING_INTERVAL_MS,
            RequestedLifetimeCount=10_000,
            RequestedMaxKeepAliveCount=max(
                1, round(self.keepalive * 1000 / PUBLISHING_INTERVAL_MS)
            ),
            MaxNotificationsPerPublish=10_000,
            PublishingEnabled=True,
            Priority=0,
        )
        subscription = await client.create_subscription(parameters, Handler())
        await self._keep_alive_every(subscription)
        if self._event_filter is None:
            # Built from the standard event type's definition (namespace 0, the same on every
            # server): browsed once, not once per server (a handful of requests each).
            self._event_filter = await subscription._create_eventfilter(
                ua.NodeId(ua.ObjectIds.GeneralModelChangeEventType), True
            )
        await subscription.subscribe_events(
            client.nodes.server,
            ua.NodeId(ua.ObjectIds.GeneralModelChangeEventType),
            evfilter=self._event_filter,
        )
        return subscription

    async def _keep_alive_every(self, subscription: Any) -> None:
        """Ask again for a keep-alive every ``keepalive`` seconds if the server revised the
        publishing interval (asyncua then stretches the keep-alive to most of the session's
        lifetime, and a silent link would be seen only after a minute)."""
        asked = subscription.parameters
        interval = float(asked.RequestedPublishingInterval) or PUBLISHING_INTERVAL_MS
        count = max(1, round(self.keepalive * 1000 / interval))
        if asked.RequestedMaxKeepAliveCount == count:
            return
        await subscription.update(
            ua.ModifySubscriptionParameters(
                SubscriptionId=subscription.subscription_id,
                RequestedPublishingInterval=interval,
                RequestedLifetimeCount=max(3 * count, int(asked.RequestedLifetimeCount)),
                RequestedMaxKeepAliveCount=count,
                MaxNotificationsPerPublish=asked.MaxNotificationsPerPublish,
                Priority=asked.Priority,
            )
        )

    def lost(self, name: str, reason: str) -> None:
        """Mark ``name``'s session broken: it is closed and reconnected on the next pass."""
        link = self._links.get(name)
        if link is None or link.client is None:
            return
        client, link.client, link.subscription = link.client, None, None
        link.error = reason
        link.lost_at = self.clock()
        link.failures += 1
        link.not_before = self.clock() + RECONNECT_BASE * (0.5 + 0.5 * self.rng.random())
        self._retire(client)
        self.on_change(name)

    def _retire(self, client: Client) -> None:
        """Close a dropped client in the background; ``close`` waits for every such close."""
        task = asyncio.get_running_loop().create_task(close_quietly(client))
        self._closing.add(task)
        task.add_done_callback(self._closing.discard)

    async def close(self) -> None:
        """Close every session, concurrently and bounded."""
        clients = [link.client for link in self._links.values() if link.client is not None]
        for link in self._links.values():
            link.client = None
        async with asyncio.TaskGroup() as group:
            for client in clients:
                group.create_task(close_quietly(client))
        if self._closing:
            await asyncio.wait(set(self._closing), timeout=2.0)
