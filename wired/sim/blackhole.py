"""A black hole: a TCP port that accepts connections and never answers (a stalled box).

    async with black_hole() as hole:        # 127.0.0.1, a port the OS picks
        ...                                 # list hole.url as a server in the spec
        await hole.connected.wait()         # someone connected
        hole.accepted                       # how many connections it took

What a client meets when a box hangs or a link is half open: the connect succeeds, then
nothing comes back, ever; only the client's own timeout ends the wait. What arrives is read
and dropped (so that a client's writes never block either). On exit the port closes and
every accepted connection is closed.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager


class BlackHole:
    """The listening port, and what it swallowed so far."""

    def __init__(self, host: str) -> None:
        self.host = host
        self.port = 0
        """The port it listens on (known once started)."""
        self.accepted = 0
        """Connections accepted since it started."""
        self.received = 0
        """Bytes received (and dropped) on all connections."""
        self.connected = asyncio.Event()
        """Set when a connection is accepted (never cleared here: clear it to await the next)."""
        self._transports: set[asyncio.Transport] = set()
        self._all_closed = asyncio.Event()
        self._all_closed.set()
        self._closing = False

    @property
    def url(self) -> str:
        """Its opc.tcp endpoint URL."""
        return f"opc.tcp://{self.host}:{self.port}"

    @property
    def open(self) -> int:
        """Connections open now."""
        return len(self._transports)

    def _protocol(self) -> asyncio.Protocol:
        return _Swallow(self)

    async def _close_all(self) -> None:
        """Close every accepted connection and wait until their sockets are closed."""
        self._closing = True
        for transport in list(self._transports):
            transport.close()
        await self._all_closed.wait()


class _Swallow(asyncio.Protocol):
    """One accepted connection: reads everything, answers nothing."""

    def __init__(self, hole: BlackHole) -> None:
        self.hole = hole
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        if self.hole._closing:  # accepted just before the port closed: not swallowed
            transport.close()
            return
        self.transport = transport
        self.hole._transports.add(transport)
        self.hole._all_closed.clear()
        self.hole.accepted += 1
        self.hole.connected.set()

    def data_received(self, data: bytes) -> None:
        self.hole.received += len(data)

    def connection_lost(self, exc: Exception | None) -> None:
        if self.transport is not None:
            self.hole._transports.discard(self.transport)
        if not self.hole._transports:
            self.hole._all_closed.set()


@asynccontextmanager
async def black_hole(host: str = "127.0.0.1", port: int = 0) -> AsyncIterator[BlackHole]:
    """Listen on ``host:port`` (0: the OS picks), swallow every connection, close all on exit."""
    hole = BlackHole(host)
    loop = asyncio.get_running_loop()
    server = await loop.create_server(hole._protocol, host, port)
    hole.port = int(server.sockets[0].getsockname()[1])
    try:
        yield hole
    finally:
        server.close()
        await hole._close_all()
        await server.wait_closed()
