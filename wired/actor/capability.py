"""The capability record: one capability a host exposes, its wires, and the callback types.

What the other rooms of the SDK share: the wiring book keeps these records and their wires,
publishing shows them, the host declares them. Nothing here does I/O.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from wired.actor import markup
from wired.actor.remote import ActiveWire, LocalCapability
from wired.actor.resolved import ResolvedNodes
from wired.contract import Dialect


@dataclass(frozen=True, slots=True)
class WiringChange:
    """What the subsystem logic is told after a capability's wires changed: all of them."""

    capability_id: str
    provided: bool
    wires: tuple[ActiveWire, ...]


OnChange = Callable[[WiringChange], Awaitable[None]]


class Capability:
    """One capability instance exposed by the host, with its current wires."""

    def __init__(
        self,
        *,
        capability_id: str,
        type_uri: str,
        provided: bool,
        role: str | None,
        max_wirings: int | None,
        dialect: Dialect,
        scope: object,
        nodes: markup.NativeNodes | markup.PrototypeNodes,
        on_change: OnChange | None,
        resolved: ResolvedNodes | None = None,
    ) -> None:
        self.id = capability_id
        self.type = type_uri
        self.provided = provided
        self.role = role
        self.max_wirings = max_wirings
        self.dialect = dialect
        self.scope = scope
        self.nodes = nodes
        self.on_change = on_change
        self.resolved = resolved
        """The variables its wire's resolved members are written into (``publish_resolved``)."""
        self.wires: dict[tuple[str, str], ActiveWire] = {}
        self.lock = asyncio.Lock()

    @property
    def node_id(self) -> str:
        """The capability node's NodeId as a string: what a wire's RemoteNodeId names."""
        return str(self.nodes.capability.nodeid.to_string())

    @property
    def local(self) -> LocalCapability:
        """The facts the internal wiring client checks a remote against."""
        return LocalCapability(id=self.id, type=self.type, provided=self.provided)

    @property
    def single_wire(self) -> bool:
        """Whether a new wire replaces the old one (required; any prototype unit)."""
        return not self.provided or self.dialect is Dialect.PROTOTYPE

    def __repr__(self) -> str:
        side = "provided" if self.provided else "required"
        return f"<Capability {self.id} {side} {self.type} wires={len(self.wires)}>"
