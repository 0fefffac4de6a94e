"""The vendor SDK: expose capabilities and a Wiring endpoint on your own asyncua server.

    server = await new_server(name="robot")                      # or your own Server
    host = await ActorHost.attach(server, state_dir=Path("/var/lib/robot"),
                                  definitions=[GRIPPER])
    robot = await host.actor(await server.nodes.objects.add_object(idx, "Robot"))
    await robot.require("GripperClient", GRIPPER.type_uri, on_change=use_gripper)
    await robot.provide("PickServer", PICK_URI, implemented_by=[pick_method], max_wirings=1)
    await robot.enable_wiring()
    async with server:
        await host.start()                                          # restore wirings

See docs/sdk.md for the whole API.
"""

from wired.actor.access import Account, UserDirectory, hash_password
from wired.actor.bootstrap import endpoint_url, new_server, stop_server
from wired.actor.capability import Capability, OnChange, WiringChange
from wired.actor.definitions import CapabilityDefinition, DefinitionRegistry, Member, MemberKind
from wired.actor.delay import WiringDelay
from wired.actor.host import Actor, ActorHost
from wired.actor.pki import create_pki
from wired.actor.remote import ActiveWire, RemoteCapability
from wired.actor.security import SECURE_POLICIES, secure_server, wiring_client_setup
from wired.actor.store import StoreIssue
from wired.actor.wire import Refused, Wire

__all__ = [
    "SECURE_POLICIES",
    "Account",
    "ActiveWire",
    "Actor",
    "ActorHost",
    "Capability",
    "CapabilityDefinition",
    "DefinitionRegistry",
    "Member",
    "MemberKind",
    "OnChange",
    "Refused",
    "RemoteCapability",
    "StoreIssue",
    "UserDirectory",
    "Wire",
    "WiringChange",
    "WiringDelay",
    "create_pki",
    "endpoint_url",
    "hash_password",
    "new_server",
    "secure_server",
    "stop_server",
    "wiring_client_setup",
]
