"""Sessions to servers: the small interface discovery needs, and opening one with settings.

Discovery only Browses, BrowseNexts and Reads, so a ``Session`` is any object with those
three services taking asyncua's parameter structures; ``client.uaclient`` of a connected
asyncua ``Client`` is one. The daemon keeps its own clients and passes their sessions in;
the CLI opens one per server with ``open_session``.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any, Protocol

from asyncua import Client
from asyncua.crypto.truststore import TrustStore
from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions
from cryptography import x509

from wired.opcua.settings import ConnectionSettings, SettingsError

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
            client.application_uri = certificate_uri(settings.certificate)
        await client.set_security_string(security)
        if settings.trust_list is not None:
            store = TrustStore([settings.trust_list], [])
            await store.load()
            options = (
                CertificateValidatorOptions.TRUSTED_VALIDATION
                | CertificateValidatorOptions.PEER_SERVER
            )
            client.certificate_validator = CertificateValidator(options, store)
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


async def close_quietly(client: Client) -> None:
    """Close session and socket; a server that vanished must not hang or fail us here."""
    try:
        async with asyncio.timeout(1.0):
            await client.disconnect()
    except Exception:  # the scan already has its answer; a failed goodbye changes nothing
        client.disconnect_socket()


def certificate_uri(certificate: Path) -> str:
    """The ApplicationUri a certificate names (its first SubjectAltName URI)."""
    data = certificate.read_bytes()
    loaded = (
        x509.load_pem_x509_certificate(data)
        if data.lstrip().startswith(b"-----")
        else x509.load_der_x509_certificate(data)
    )
    names = loaded.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    uris = names.get_values_for_type(x509.UniformResourceIdentifier)
    if not uris:
        raise SettingsError(f"{certificate} names no ApplicationUri (SubjectAltName URI)")
    return str(uris[0])
