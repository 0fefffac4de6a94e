"""The requiring side of pallet sync: an asyncua client on the NodeIds a wire resolved.

A ``Link`` is what a turntable side uses to drive handovers with the machine its wire
names: it connects to the wire's endpoint, finds the objects the Initiate and Start
methods belong to, and then reads State and calls the methods. Every failure to
communicate is a ``LinkError``: the outcome of that call is unknown to the caller.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Mapping
from typing import Any

from asyncua import Client, ua

from wired.actor.remote import ClientSetup
from wired.sim.protocol import Direction, Pallet, Reply

SESSION_TIMEOUT_MS = 30_000
"""A short session lifetime frees the provider soon if this side vanishes."""


class LinkError(Exception):
    """Talking to the wired machine failed; whether the call took effect is unknown."""


class Link:
    """One side's connection to the provider its wire names."""

    def __init__(
        self,
        *,
        endpoint: str,
        members: Mapping[str, str],
        timeout: float,
        client_setup: ClientSetup | None = None,
    ) -> None:
        self.endpoint = endpoint
        self.client_setup = client_setup
        """Security for the link's client (the secured cell); None: unsecured."""
        self.members = dict(members)
        self.timeout = timeout
        self._client: Client | None = None
        self._objects: dict[str, ua.NodeId] = {}
        self._open_lock = asyncio.Lock()
        self.closed = False
        self.users = 0
        """Reservations still to be started or aborted on this link (keep it open)."""

    async def open(self) -> None:
        """Connect (once) and find the parent object of each method; LinkError on failure."""
        async with self._open_lock:
            if self._client is not None:
                return
            if self.closed:
                raise LinkError("link closed")
            client = Client(self.endpoint, timeout=self.timeout, watchdog_intervall=5.0)
            client.session_timeout = SESSION_TIMEOUT_MS
            try:
                async with asyncio.timeout(self.timeout):
                    if self.client_setup is not None:
                        await self.client_setup(client)
                    await client.connect()
                    for name in ("Initiate", "Start"):
                        parent = await client.get_node(self.members[name]).get_parent()
                        if parent is None:
                            raise LinkError(f"{name} has no parent object")
                        self._objects[name] = parent.nodeid
            except Exception as exc:
                await _drop(client)
                raise LinkError(f"cannot reach {self.endpoint}: {_describe(exc)}") from None
            self._client = client

    async def state(self) -> str:
        """The provider's State."""
        client = await self._connected()
        try:
            async with asyncio.timeout(self.timeout):
                value = await client.get_node(self.members["State"]).read_value()
        except Exception as exc:
            await self._broken()
            raise LinkError(f"reading State at {self.endpoint}: {_describe(exc)}") from None
        return str(value)

    async def initiate(self, direction: Direction, consumer: str, argument: str = "") -> Reply:
        """Call Initiate; the provider's result."""
        return await self._call("Initiate", direction.value, consumer, argument)

    async def load(self, consumer: str, pallet: Pallet) -> Reply:
        """Initiate a LOAD of ``pallet``."""
        return await self.initiate(Direction.LOAD, consumer, pallet.encode())

    async def abort(self, consumer: str, token: str) -> None:
        """Drop a READY handover; failures are ignored (it expires by itself)."""
        with contextlib.suppress(LinkError):
            await self.initiate(Direction.ABORT, consumer, token)

    async def start(self, token: str, consumer: str) -> Reply:
        """Call Start; the provider's result."""
        return await self._call("Start", token, consumer)

    async def close(self) -> None:
        """Close the session (bounded); the link cannot be used afterwards."""
        self.closed = True
        client, self._client = self._client, None
        if client is not None:
            await _drop(client)

    async def _connected(self) -> Client:
        if self._client is None:
            await self.open()
        assert self._client is not None
        return self._client

    async def _call(self, method: str, *args: str) -> Reply:
        client = await self._connected()
        try:
            async with asyncio.timeout(self.timeout):
                result: Any = await client.get_node(self._objects[method]).call_method(
                    ua.NodeId.from_string(self.members[method]),
                    *(ua.Variant(arg, ua.VariantType.String) for arg in args),
                )
        except Exception as exc:
            await self._broken()
            raise LinkError(f"{method} at {self.endpoint}: {_describe(exc)}") from None
        try:
            return Reply.decode(str(result))
        except ValueError as exc:
            raise LinkError(f"{method} at {self.endpoint} answered nonsense: {exc}") from None

    async def _broken(self) -> None:
        """Forget the session after a failure, so that the next call reconnects."""
        client, self._client = self._client, None
        if client is not None:
            await _drop(client)


async def _drop(client: Client) -> None:
    try:
        async with asyncio.timeout(1.0):
            await client.disconnect()
    except Exception:  # the server may be gone; closing the socket is all that is left
        client.disconnect_socket()


def _describe(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
