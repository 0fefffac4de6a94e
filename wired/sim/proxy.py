"""A TCP proxy in front of a machine's server: its public endpoint, with adjustable latency.

Clients connect to the proxy's port, which stays the same when the server behind it is
restarted; the proxy forwards bytes both ways and delays what the server sends back by
``latency`` seconds (order and throughput are kept: each chunk is due ``latency`` after
it arrived). Stopping the proxy closes its port and every connection, so a stopped machine
looks stopped to its clients.

asyncio's ``start_server`` owns the per-connection tasks; the proxy tracks them and cancels
them on stop (they end quietly), and each connection's two directions run in one TaskGroup.
"""

from __future__ import annotations

import asyncio
import logging

from wired.sim.tasks import cancel_and_wait

log = logging.getLogger(__name__)

CHUNK = 65536


class LatencyProxy:
    """One listening port forwarding to ``host:target_port``."""

    def __init__(self, *, host: str, port: int = 0) -> None:
        self.host = host
        self.port = port
        """The public port (0 until first started; then kept for restarts)."""
        self.latency = 0.0
        """Seconds added to every response from now on."""
        self.target_port: int | None = None
        self._listener: asyncio.Server | None = None
        self._connections: set[asyncio.Task[None]] = set()

    async def start(self, target_port: int) -> int:
        """Listen (on the same port as before, if any) and forward to ``target_port``."""
        self.target_port = target_port
        self._listener = await asyncio.start_server(self._handle, self.host, self.port)
        self.port = int(self._listener.sockets[0].getsockname()[1])
        return self.port

    async def stop(self) -> None:
        """Close the port and every connection through it."""
        listener, self._listener = self._listener, None
        if listener is not None:
            listener.close()
        tasks = list(self._connections)
        for task in tasks:
            await cancel_and_wait(task)
        if listener is not None:
            await listener.wait_closed()

    async def _handle(
        self, client_in: asyncio.StreamReader, client_out: asyncio.StreamWriter
    ) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._connections.add(task)
        server_out: asyncio.StreamWriter | None = None
        try:
            assert self.target_port is not None
            server_in, server_out = await asyncio.open_connection(self.host, self.target_port)
            await self._pipe(client_in, client_out, server_in, server_out)
        except OSError as exc:  # the server is gone: the connection is over
            log.debug("proxy connection ended: %s", exc)
        except asyncio.CancelledError:
            # Only stop() cancels these; the task belongs to asyncio's stream server, which
            # would log a cancelled handler as an error. Ending it normally is the intent.
            pass
        finally:
            self._connections.discard(task)
            for writer in (client_out, server_out):
                if writer is not None:
                    writer.close()

    async def _pipe(
        self,
        client_in: asyncio.StreamReader,
        client_out: asyncio.StreamWriter,
        server_in: asyncio.StreamReader,
        server_out: asyncio.StreamWriter,
    ) -> None:
        try:
            async with asyncio.TaskGroup() as group:
                group.create_task(self._forward(client_in, server_out))
                group.create_task(self._delay(server_in, client_out))
        except* OSError as errors:  # either end went away: the connection is over
            log.debug("proxy connection ended: %s", errors.exceptions[0])

    async def _forward(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        while data := await reader.read(CHUNK):
            writer.write(data)
            await writer.drain()
        writer.close()

    async def _delay(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        loop = asyncio.get_running_loop()
        queue: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()

        async def receive() -> None:
            while data := await reader.read(CHUNK):
                queue.put_nowait((loop.time() + self.latency, data))
            queue.put_nowait((loop.time() + self.latency, b""))

        async def send() -> None:
            while True:
                due, data = await queue.get()
                if (wait := due - loop.time()) > 0:
                    await asyncio.sleep(wait)
                if not data:
                    writer.close()
                    return
                writer.write(data)
                await writer.drain()

        async with asyncio.TaskGroup() as group:
            group.create_task(receive())
            group.create_task(send())
