"""Secured SDK servers, a PKI per test, and a listening socket that counts who knocks."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asyncua import Client, ua

from tests.integration.sdk_cell import GRIPPER, GRIPPER_URI, Gripper, Robot, _noop
from wired.actor import ActorHost, UserDirectory, WiringChange, endpoint_url, stop_server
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
    server = await _secured(pki, "gripper")
    host = await ActorHost.attach(server, definitions=[GRIPPER])
    idx = await server.register_namespace("urn:example:gripper")
    device = await server.nodes.objects.add_object(idx, "Gripper")
    grip = await device.add_method(idx, "Grip", _noop, [], [])
    opened = await device.add_variable(idx, "Opened", True)
    actor = await host.actor(device)
    capability = await actor.provide(
        "GripServer", GRIPPER_URI, role="Default", implemented_by=[grip, opened], max_wirings=1
    )
    await server.start()
    try:
        yield Gripper(server, host, capability, endpoint_url(server))
    finally:
        await host.stop()
        await stop_server(server)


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
    server = await _secured(pki, "robot") if secured else await new_server(name="robot")
    host = await ActorHost.attach(
        server,
        definitions=[GRIPPER],
        users=users,
        allowed_endpoints=allowed_endpoints,
        client_setup=client_setup,
    )
    idx = await server.register_namespace("urn:example:robot")
    actor = await host.actor(await server.nodes.objects.add_object(idx, "Robot"))
    changes: list[WiringChange] = []

    async def remember(change: WiringChange) -> None:
        changes.append(change)

    client_cap = await actor.require(
        "GripperClient", GRIPPER_URI, role="Default", on_change=remember
    )
    pick = await actor.provide("PickServer", "urn:example:capability:pick:1")
    wiring = await actor.enable_wiring()
    await server.start()
    await host.start()
    try:
        yield Robot(server, host, client_cap, pick, wiring, endpoint_url(server), changes)
    finally:
        await host.stop()
        await stop_server(server)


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
