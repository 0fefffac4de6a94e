"""The information model: every browse name, type URI, method and argument list of wiring.

This module is the one place where the OPC UA shape of capabilities and wires is written
down. The SDK (``wired.actor``), the simulator, discovery and the actuator all import
their names from here, so that they cannot disagree. ``docs/information-model.md`` is the
prose version of the same facts.

Two dialects exist in real cells:

* ``native``: the paper's meta-model (sections IV and V) as wired exposes it;
* ``prototype``: the public Java/Eclipse Milo prototype "factory-in-a-box", whose cells
  name things differently (upper-case names, String variables, one wire per unit).

Browse names are matched on their *name* only. Their namespace index is the exposing
server's business, so that folders and objects created by any OPC UA stack are found.
It imports nothing but the standard library: it is data, not behaviour.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Final

# --------------------------------------------------------------------------- namespaces

#: Namespace of the ObjectTypes in the shipped NodeSet2 file (CapabilityType, ...).
TYPES_NAMESPACE_URI: Final = "urn:wired:opcua:types"

#: Type URI of the Wiring capability: the mark of an actor that can be rewired.
WIRING_TYPE_URI: Final = "urn:wired:capability:wiring:1"

#: File name of the NodeSet2 XML with the ObjectTypes, inside the ``wired.actor`` package.
NODESET_FILE: Final = "wired-types.NodeSet2.xml"


class TypeIds:
    """Numeric identifiers of the ObjectTypes inside ``TYPES_NAMESPACE_URI``.

    Discovery never depends on them (it works by browse names); they let the SDK give
    its objects a precise type definition, and other stacks import the same types.
    """

    CAPABILITY_TYPE: Final = 1001
    WIRING_CAPABILITY_TYPE: Final = 1002
    WIRING_TYPE: Final = 1003


class Dialect(enum.StrEnum):
    """How a capability is exposed: the paper's names, or the public prototype's."""

    NATIVE = "native"
    PROTOTYPE = "prototype"


# ------------------------------------------------------------------ native dialect


class Native:
    """Browse names of the native dialect (the paper's meta-model)."""

    CAPABILITIES: Final = "Capabilities"
    """Folder at any level; its parent node is an actor, its children are capabilities."""

    # Capability properties.
    ID: Final = "Id"
    TYPE: Final = "Type"
    PROVIDED: Final = "Provided"
    ROLE: Final = "Role"
    IMPLEMENTED_BY: Final = "ImplementedBy"
    MAX_WIRINGS: Final = "MaxWirings"

    WIRINGS: Final = "Wirings"
    """Folder under each capability: one object per wire."""

    # Wire properties.
    REMOTE_CAPABILITY_ID: Final = "RemoteCapabilityId"
    REMOTE_ENDPOINT: Final = "RemoteEndpoint"
    REMOTE_NODE_ID: Final = "RemoteNodeId"
    REMOTE_ROLE: Final = "RemoteRole"

    # Methods of the Wiring capability.
    SET_WIRING: Final = "SetWiring"
    CLEAR_WIRING: Final = "ClearWiring"

    # ObjectType browse names in the shipped NodeSet2.
    CAPABILITY_TYPE: Final = "CapabilityType"
    WIRING_CAPABILITY_TYPE: Final = "WiringCapabilityType"
    WIRING_TYPE: Final = "WiringType"


@dataclass(frozen=True, slots=True)
class Argument:
    """One method argument: its name, OPC UA built-in type name, and what it means."""

    name: str
    data_type: str
    description: str


SET_WIRING_INPUTS: Final = (
    Argument("LocalCapabilityId", "String", "Id of the local capability to wire."),
    Argument("RemoteCapabilityId", "String", "Id of the remote counterpart capability."),
    Argument("RemoteEndpoint", "String", "opc.tcp URL of the server exposing the remote one."),
    Argument("RemoteNodeId", "String", "NodeId of the remote capability node, e.g. ns=1;s=C1."),
    Argument("RemoteRole", "String", "Informational role of the remote capability."),
)
"""SetWiring: on a required capability it replaces the wire; on a provided one it adds one."""

CLEAR_WIRING_INPUTS: Final = (
    Argument("LocalCapabilityId", "String", "Id of the local capability to unwire."),
    Argument("RemoteEndpoint", "String", "Endpoint of the wire to remove; empty removes all."),
    Argument(
        "RemoteNodeId", "String", "NodeId of the wire to remove; empty with an empty endpoint."
    ),
)
"""ClearWiring: removes one wire, or every wire of the capability when RemoteEndpoint is empty."""

NATIVE_CAPABILITY_PROPERTIES: Final = (
    Native.ID,
    Native.TYPE,
    Native.PROVIDED,
    Native.ROLE,
    Native.IMPLEMENTED_BY,
    Native.MAX_WIRINGS,
)
NATIVE_REQUIRED_PROPERTIES: Final = (Native.ID, Native.TYPE, Native.PROVIDED)
NATIVE_WIRE_PROPERTIES: Final = (
    Native.REMOTE_CAPABILITY_ID,
    Native.REMOTE_ENDPOINT,
    Native.REMOTE_NODE_ID,
    Native.REMOTE_ROLE,
)

# --------------------------------------------------------------- prototype dialect


class Prototype:
    """Browse names of the prototype dialect (the public factory-in-a-box code base)."""

    CAPABILITIES: Final = "CAPABILITIES"
    """Folder whose parent is the functional unit (the actor)."""
    CAPABILITY: Final = "CAPABILITY"
    """The capability object inside ``CAPABILITIES``."""

    # Capability variables (all String).
    ID: Final = "ID"
    TYPE: Final = "TYPE"
    ROLE: Final = "ROLE"

    ROLE_REQUIRED: Final = "Required"
    ROLE_PROVIDED: Final = "Provided"

    WIRING_INFO: Final = "WIRING_INFO"
    """Folder in the functional unit holding the unit's single wire (empty strings: unwired)."""
    REMOTE_CAPABILITY_ID: Final = "REMOTE_CAPABILITYID"
    REMOTE_ENDPOINT: Final = "REMOTE_ENDPOINT"
    REMOTE_NODE_ID: Final = "REMOTE_NODEID"
    REMOTE_ROLE: Final = "REMOTE_ROLE"

    SET_WIRING: Final = "SET_WIRING"
    """Method in the functional unit: five String inputs, one String output."""
    WIRING_COMPLETED: Final = "Wiring completed"
    """The output of a successful SET_WIRING; any other text is the error."""


PROTOTYPE_CAPABILITY_VARIABLES: Final = (Prototype.ID, Prototype.TYPE, Prototype.ROLE)
PROTOTYPE_WIRE_VARIABLES: Final = (
    Prototype.REMOTE_CAPABILITY_ID,
    Prototype.REMOTE_ENDPOINT,
    Prototype.REMOTE_NODE_ID,
    Prototype.REMOTE_ROLE,
)
SET_WIRING_PROTOTYPE_INPUTS: Final = (
    Argument("LocalCapabilityId", "String", "ID of the local CAPABILITY."),
    Argument("RemoteCapabilityId", "String", "ID of the remote CAPABILITY."),
    Argument("RemoteEndpoint", "String", "opc.tcp URL of the remote server; empty unsets."),
    Argument("RemoteNodeId", "String", "NodeId of the remote CAPABILITY node."),
    Argument("RemoteRole", "String", "ROLE of the remote capability."),
)
SET_WIRING_PROTOTYPE_OUTPUTS: Final = (
    Argument("Result", "String", '"Wiring completed" on success, otherwise the error text.'),
)

# --------------------------------------------------------------------------- refusals


class Refusal(enum.StrEnum):
    """Why a Wiring endpoint refuses a call: the OPC UA status code name it answers with.

    A method callback must *return* the status code (raising one reaches the client
    as BadUnexpectedError in asyncua).
    """

    INVALID_ARGUMENT = "BadInvalidArgument"
    """Unknown local capability, or an argument that does not parse."""
    NODE_ID_UNKNOWN = "BadNodeIdUnknown"
    """The remote node does not exist."""
    TYPE_MISMATCH = "BadTypeMismatch"
    """The remote is not a capability, has the wrong type or direction, or another Id."""
    COMMUNICATION_ERROR = "BadCommunicationError"
    """The remote endpoint could not be reached in time."""
    TOO_MANY_OPERATIONS = "BadTooManyOperations"
    """The provided capability already serves MaxWirings consumers."""
    USER_ACCESS_DENIED = "BadUserAccessDenied"
    """The caller is not allowed to rewire this actor."""


#: Name of the user role allowed to call SetWiring / ClearWiring (OPC UA FX: ConnectionAdmin).
WIRING_ROLE: Final = "ConnectionAdmin"

#: URL scheme of every endpoint a wire may name.
ENDPOINT_SCHEME: Final = "opc.tcp"
