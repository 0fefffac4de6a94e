"""Closing an OPC UA client session, bounded: a server that vanished must not hang or fail us.

Both sides close sessions: the daemon's client package (``wired.opcua``) after a scan or a
call, and the SDK (``wired.actor.remote``) after checking a counterpart. Neither may import
the other, so the one close lives here, below both.
"""

from __future__ import annotations

import asyncio

from asyncua import Client

CLOSE_TIMEOUT = 1.0
"""Seconds the goodbye may take before the socket is simply dropped."""


async def close_quietly(client: Client) -> None:
    """Close session and socket; a server that vanished must not hang or fail us here."""
    try:
        async with asyncio.timeout(CLOSE_TIMEOUT):
            await client.disconnect()
    except Exception:  # the caller already has its answer; a failed goodbye changes nothing
        client.disconnect_socket()
