"""What every simulated machine is: logic that outlives its OPC UA server.

A machine's logic (what it holds, what it counted) is built once per cell. Its OPC UA
side is built again on every start: ``build`` adds the machine's node set and
capabilities to a fresh server, ``run`` is its work until cancelled (the machine is
switched off), and ``switched_off`` tidies up what was in progress. A switched-off machine
keeps its pallets: they are physical.
"""

from __future__ import annotations

import abc
from typing import ClassVar

from asyncua import Server

from wired.actor import ActorHost, Capability
from wired.actor.remote import ClientSetup
from wired.sim.handover import HandoverServer, Provider
from wired.sim.incidents import IncidentLog
from wired.sim.physics import Physics
from wired.sim.protocol import SYNC_TYPE_URI
from wired.sim.topology import Kind, Timing


class Machine(abc.ABC):
    """One machine of the cell."""

    kind: ClassVar[Kind]
    client_setup: ClientSetup | None = None
    """How this machine's clients to other machines are secured (the secured cell)."""
    namespace_uri: ClassVar[str]

    def __init__(
        self, *, machine_id: str, timing: Timing, physics: Physics, incidents: IncidentLog
    ) -> None:
        self.id = machine_id
        self.timing = timing
        self.physics = physics
        self.incidents = incidents
        self.capabilities: dict[str, Capability] = {}
        self.server: Server | None = None
        self.sync_type = SYNC_TYPE_URI
        """The type URI of its sync capability (its variant; takes effect on the next start)."""

    def handover_server(self, provider: Provider) -> HandoverServer:
        """The sync capability of a station or plotter: it stands at its own position."""
        return HandoverServer(
            machine=self.id,
            position=self.id,
            provider=provider,
            physics=self.physics,
            incidents=self.incidents,
            reservation=self.timing.reservation,
        )

    async def build(self, server: Server, host: ActorHost) -> None:
        """Add this machine's node set and capabilities to a fresh (not yet started) server."""
        self.server = server
        ns = await server.register_namespace(self.namespace_uri)
        await self.expose(server, host, ns)

    @abc.abstractmethod
    async def expose(self, server: Server, host: ActorHost, ns: int) -> None:
        """Build the node set in namespace ``ns`` and declare the capabilities."""

    @abc.abstractmethod
    async def run(self) -> None:
        """The machine's work; runs until cancelled."""

    async def switched_off(self) -> None:
        """Called after ``run`` was cancelled: drop what was in progress (not the pallets)."""
        self.server = None

    @abc.abstractmethod
    def pallets_on_record(self) -> set[str]:
        """The ids of the pallets this machine's own records say it holds."""

    @abc.abstractmethod
    def status(self) -> str:
        """A few words on what the machine is doing."""
