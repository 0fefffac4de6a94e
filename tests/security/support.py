"""Secured SDK servers, a PKI per test, and a listening socket that counts who knocks."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asyncua import Client, ua

from tests.integration.sdk_cell import Gripper, Robot, gripper_server, robot_server
from wired.actor import UserDirectory
from wired.actor.bootstrap import new_server
from wired.actor.pki import Identity, Pki, create_pki
from wired.actor.remote import ClientSetup
from wired.actor.security import wiring_client_setup

NAMES = ("robot", "gripper")


def make_pki(root: Path) -> Pki:
    """A PKI with robot, gripper and the daemon's client certificate."""
    return create_pki(root, NAMES, client="daemon")


def setup_of(pki: Pki, name: str) -> ClientSetup:
    """The internal wiring client's setup for one application of ``pki``."""
    identity = pki.identity(name)
    return wiring_client_setup(
        certificate=identity.certificate,
        private_key=identity.private_key,
        trust=[pki.trust_dir],
    )


async def _secured(pki: Pki, name: str) -> Any:
    identity = pki.identity(name)
    return await new_server(
        name=name,
        certificate=identity.certificate,
        private_key=identity.private_key,
        trust=[pki.trust_dir],
    )


@asynccontextmanager
async def secured_gripper(pki: Pki) -> AsyncIterator[Gripper]:
    """A started, secured gripper server providing GripServer."""
    async with gripper_server(server=await _secured(pki, "gripper")) as gripper:
        yield gripper


@asynccontextmanager
async def secured_robot(
    pki: Pki,
    *,
    users: UserDirectory | None = None,
    allowed_endpoints: Sequence[str] | None = None,
    client_setup: ClientSetup | None = None,
    secured: bool = True,
) -> AsyncIterator[Robot]:
    """A started robot server (secured unless ``secured=False``) with a Wiring endpoint."""
    server = await _secured(pki, "robot") if secured else None
    async with robot_server(
        server=server, users=users, allowed_endpoints=allowed_endpoints, client_setup=client_setup
    ) as robot:
        yield robot


async def secure_client(
    url: str,
    identity: Identity,
    *,
    policy: str = "Basic256Sha256",
    user: str | None = None,
    password: str | None = None,
) -> Client:
    """A SignAndEncrypt client (not yet connected) presenting ``identity``."""
    client = Client(url, timeout=5)
    client.application_uri = identity.uri
    await client.set_security_string(
        f"{policy},SignAndEncrypt,{identity.certificate},{identity.private_key}"
    )
    if user is not None:
        client.set_user(user)
        client.set_password(password or "")
    return client


@dataclass
class Listener:
    """A TCP socket on loopback that records every connection it accepts (and drops it)."""

    server: asyncio.Server
    accepted: list[str] = field(default_factory=list)

    @property
    def url(self) -> str:
        port = self.server.sockets[0].getsockname()[1]
        return f"opc.tcp://127.0.0.1:{port}"


@asynccontextmanager
async def listener() -> AsyncIterator[Listener]:
    """A listening socket that proves whether anyone contacted its endpoint."""
    holder: list[Listener] = []

    async def accept(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        holder[0].accepted.append(str(writer.get_extra_info("peername")))
        writer.close()

    server = await asyncio.start_server(accept, "127.0.0.1", 0)
    holder.append(Listener(server))
    try:
        yield holder[0]
    finally:
        server.close()
        await server.wait_closed()


def raw_session_request(url: str, client: Client) -> ua.CreateSessionParameters:
    """CreateSession parameters a client sends when it skips the endpoint check."""
    params = ua.CreateSessionParameters()
    params.ClientNonce = b"\0" * 32
    params.ClientDescription = ua.ApplicationDescription()
    params.ClientDescription.ApplicationUri = client.application_uri
    params.ClientDescription.ApplicationType = ua.ApplicationType.Client
    params.EndpointUrl = url
    params.SessionName = "raw"
    params.RequestedSessionTimeout = 30_000
    params.MaxResponseMessageSize = 0
    return params
