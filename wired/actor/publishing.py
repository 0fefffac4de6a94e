"""Publishing wires: show a capability's wires in the address space and announce the change.

Clients see a capability's wires under its ``Wirings`` folder (native) or in its unit's
wiring variables (prototype), and learn that they changed from the standard
GeneralModelChangeEvent, emitted by the Server object and naming the capability. A
capability declared with ``publish_resolved`` also has its ``Resolved`` variables written
(``resolved``): logic that is not Python reads its wire's members there.
"""

from __future__ import annotations

import logging
from typing import Any

from asyncua import Server, ua

from wired.actor import markup
from wired.actor.capability import Capability
from wired.actor.resolved import write_resolved
from wired.contract import TypeIds

log = logging.getLogger(__name__)


class Publisher:
    """Shows wires on one server and announces each change. Build it with ``Publisher.on``."""

    def __init__(self, server: Server, ns: int, model_change: Any) -> None:
        self.server = server
        self.ns = ns
        self._model_change = model_change
        """asyncua's event generator of GeneralModelChangeEvent (None: announce nothing)."""

    @classmethod
    async def on(cls, server: Server, ns: int) -> Publisher:
        """A publisher on ``server`` (initialised), whose wired types live in namespace ``ns``."""
        generator = await server.get_event_generator(ua.ObjectIds.GeneralModelChangeEventType)
        # asyncua 2.1 leaves these unset or typed by DataType NodeId, which makes every
        # subscriber's event filter fail; give them a Variant type and empty values.
        generator.event.data_types["Changes"] = ua.VariantType.ExtensionObject
        generator.event.ConditionClassName = ua.LocalizedText("")
        generator.event.ConditionSubClassName = ua.LocalizedText("")
        return cls(server, ns, generator)

    async def show(self, capability: Capability) -> None:
        """Write the capability's current wires into the address space, then announce it."""
        await self.list_wires(capability)
        await self.announce(capability)

    async def list_wires(self, capability: Capability) -> None:
        """Write the capability's current wires (and resolved members) into the address space."""
        rows = [
            (
                a.wire.remote_capability_id,
                a.wire.remote_endpoint,
                a.wire.remote_node_id,
                a.wire.remote_role,
            )
            for a in capability.wires.values()
        ]
        if isinstance(capability.nodes, markup.NativeNodes):
            await markup.replace_native_wires(
                self.server, self.ns, capability.nodes, capability.id, rows
            )
        else:
            await markup.write_prototype_wire(capability.nodes, rows[0] if rows else ("",) * 4)
        if capability.resolved is not None:
            await write_resolved(self.server, capability.resolved, capability.wires.values())

    async def announce(self, capability: Capability) -> None:
        """Emit a GeneralModelChangeEvent naming the capability whose wires changed."""
        if self._model_change is None:
            return
        change = ua.ModelChangeStructureDataType()
        change.Affected = capability.nodes.capability.nodeid
        change.AffectedType = ua.NodeId(TypeIds.CAPABILITY_TYPE, self.ns)
        change.Verb = 0x04 | 0x08  # references added and deleted: the wire list changed
        self._model_change.event.Changes = [change]
        self._model_change.event.Message = ua.LocalizedText(f"wirings of {capability.id} changed")
        try:
            await self._model_change.trigger()
        except Exception:  # an event nobody can receive must not undo a wire
            log.exception("could not announce the change of %s", capability.id)
