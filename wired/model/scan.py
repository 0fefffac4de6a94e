"""What discovery brought back from one server, before any interpretation: the raw scan.

The browser (``wired.opcua``) fills these from Browse and Read results; the pure analysis
(``wired.model.analysis``) turns the scans of all servers into a ``Cell``. Nothing is
checked here: a capability whose ``Id`` is an Int32 arrives as it is, so that the
analysis can say so in a finding instead of the browser crashing or guessing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from wired.contract import Dialect

SCAN_CAUSES = ("session", "call", "event", "resync")
"""Why the daemon scans a server, strongest first: a new session (first contact, a
reconnect, a new spec's settings), a call of ours on it, a model-change event it sent, the
periodic resync. A scan asked for by several is counted under the strongest."""

Scalar = str | bool | int | float | None
"""A property value as Python sees it; NodeIds arrive as their string form."""


@dataclass(frozen=True, slots=True)
class Value:
    """One property as read: its OPC UA built-in type name, its value, and how it was found.

    ``type`` is the Variant type name (``String``, ``Boolean``, ``UInt32``, ``NodeId``,
    ``Null``...). ``node_class`` is the class of the node carrying the browse name: a
    property that is an Object instead of a Variable was never read (``type`` is empty).
    ``status`` is the Read's status code name (``Good`` or the Bad... reason).
    """

    type: str
    value: Scalar | tuple[Scalar, ...] = None
    array: bool = False
    node_class: str = "Variable"
    status: str = "Good"


@dataclass(frozen=True, slots=True)
class ScannedWire:
    """One wire object under a capability (native) or a unit's WIRING_INFO (prototype)."""

    node_id: str
    browse_path: tuple[str, ...]
    properties: Mapping[str, Value] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class ScannedCapability:
    """A node that sits where a capability belongs, with what was read of it."""

    node_id: str
    browse_path: tuple[str, ...]
    actor_node_id: str
    dialect: Dialect
    properties: Mapping[str, Value] = field(default_factory=dict)
    methods: tuple[str, ...] = ()
    """Browse names of the methods under the capability node (SetWiring, ClearWiring)."""
    wires: tuple[ScannedWire, ...] = ()
    lists_wires: bool = False
    """Whether a wire list exists at all (a Wirings folder, or a WIRING_INFO folder)."""


@dataclass(frozen=True, slots=True)
class ScannedActor:
    """The parent of a capabilities folder: an actor, with its place in the node tree."""

    node_id: str
    browse_path: tuple[str, ...]
    display_name: str
    ancestors: tuple[str, ...] = ()
    """NodeIds from the root down to the actor's parent, as the browse first reached it."""
    methods: tuple[str, ...] = ()
    """Browse names of the methods directly under the actor (the prototype's SET_WIRING)."""


@dataclass(frozen=True, slots=True)
class ServerScan:
    """Everything one server answered, or why it could not be asked."""

    endpoint: str
    error: str | None = None
    """Why the server could not be reached or scanned; None when it was."""
    actors: tuple[ScannedActor, ...] = ()
    capabilities: tuple[ScannedCapability, ...] = ()
    node_ids: frozenset[str] = frozenset()
    """Every NodeId seen while browsing: tells a missing wire target from a non-capability."""
    truncated: bool = False
    """The browse stopped at ``max_nodes`` before the whole tree was seen."""
    max_nodes: int = 0
    nodes_browsed: int = 0
    requests: int = 0
    """OPC UA requests the scan sent (Browse, BrowseNext, Read), not counting the session's."""
    namespaces: tuple[str, ...] = ()
    """The server's NamespaceArray (i=2255): the URI behind each ``ns=<index>``; empty when
    it could not be read, and then NodeIds compare only as written."""
    application_uri: str | None = None
    """The ApplicationUri the server states (its ServerArray's first entry, i=2254); None
    when it could not be read."""
