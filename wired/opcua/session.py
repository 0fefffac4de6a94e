"""Sessions to servers: the small interface discovery needs, and opening one with settings.

Discovery only Browses, BrowseNexts and Reads, so a ``Session`` is any object with those
three services taking asyncua's parameter structures; ``client.uaclient`` of a connected
asyncua ``Client`` is one. The daemon keeps its own clients and passes their sessions in;
the CLI opens one per server with ``open_session``. Certificates are read and trusted
with the SDK's helpers (``wired.actor.pki``, ``wired.actor.security``), so that the daemon
and the actors apply the same checks.
"""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from typing import Any, Protocol

from asyncua import Client

from wired.actor.pki import certificate_uri
from wired.actor.security import trust_validator
from wired.opcua.settings import ConnectionSettings, SettingsError
from wired.session_close import close_quietly

SESSION_TIMEOUT_MS = 60_000
"""Asked of the server: a discovery lasts seconds, so a session we lose is freed soon."""


class Session(Protocol):
    """The OPC UA services discovery uses, as asyncua's ``UaClient`` offers them."""

    async def browse(self, parameters: Any) -> list[Any]:
        """The Browse service: one BrowseResult per BrowseDescription."""
        ...

    async def browse_next(self, parameters: Any) -> list[Any]:
        """The BrowseNext service: one BrowseResult per continuation point."""
        ...

    async def read(self, parameters: Any) -> list[Any]:
        """The Read service: one DataValue per ReadValueId."""
        ...


async def configure(client: Client, settings: ConnectionSettings) -> None:
    """Apply security, trust and user to a client that is not connected yet."""
    security = settings.security_string()
    if security is not None:
        if settings.certificate is not None:
            # The server checks that our ApplicationUri is the one our certificate names.
            try:
                client.application_uri = certificate_uri(settings.certificate)
            except ValueError as exc:
                raise SettingsError(str(exc)) from None
        await client.set_security_string(security)
        if settings.trust_list is not None:
            client.certificate_validator = await trust_validator(
                [settings.trust_list], peer="server"
            )
    if settings.username is not None:
        client.set_user(settings.username)
        password = settings.password()
        if password is not None:
            client.set_password(password)


@contextlib.asynccontextmanager
async def open_session(
    endpoint: str, settings: ConnectionSettings, *, request_timeout: float
) -> AsyncIterator[Session]:
    """A connected session to ``endpoint``, closed (bounded in time) on exit.

    ``request_timeout`` bounds each request; the caller bounds the whole with a deadline.
    """
    client = Client(endpoint, timeout=request_timeout)
    client.session_timeout = SESSION_TIMEOUT_MS
    await configure(client, settings)
    await client.connect()
    try:
        yield client.uaclient
    finally:
        await close_quietly(client)
