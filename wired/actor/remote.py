"""The internal wiring client: checks the remote end of a wire before the actor records it.

Given a local capability and a proposed wire, it connects to the remote endpoint (bounded
in time), reads the remote node (``ns=<index>;...``, or ``nsu=<uri>;...`` resolved through
the remote's NamespaceArray) and accepts it only if it is a capability (of either
dialect) with the given Id, the opposite direction and a compatible type; for a required
local capability it also resolves every member the type's definition names, through
ImplementedBy or by browse name beside the capability, and checks each one's signature
(a method's arguments, a variable's data type) as ``signatures`` judges it. Any failure is
a ``Refused``.

This is a client inside the vendor's actor, as in the paper (Figure 1, step 3); it is
not the daemon's client, which lives in ``wired.opcua``.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable, Collection, Mapping
from dataclasses import dataclass

from asyncua import Client, Node, ua

from wired.actor.definitions import DATA_TYPES, Argument, DefinitionRegistry, Member, MemberKind
from wired.actor.signatures import FoundSignature, checks_signature, mismatch
from wired.actor.wire import Refused, Wire, normalise_endpoint
from wired.contract import Dialect, Native, Prototype, Refusal
from wired.session_close import close_quietly

SESSION_TIMEOUT_MS = 30_000
"""A check lasts seconds; a short session lifetime frees the server if we vanish."""
BUILT_IN_TYPES: Mapping[int, str] = {getattr(ua.ObjectIds, name): name for name in DATA_TYPES}
"""The namespace 0 DataType node of each built-in type a definition may name."""
SUBTYPE_DEPTH = 8
"""How far up a remote's DataType hierarchy a data type is followed to its built-in type."""

ClientSetup = Callable[[Client], Awaitable[None]]
"""Called on each new client before it connects: set security, certificates, a user."""


@dataclass(frozen=True, slots=True)
class LocalCapability:
    """What the checker needs to know of the local side of a wire."""

    id: str
    type: str
    provided: bool


@dataclass(frozen=True, slots=True)
class RemoteCapability:
    """The remote end of a wire as checked: its facts and its resolved members."""

    node_id: str
    id: str
    type: str
    provided: bool
    dialect: Dialect
    members: Mapping[str, str]
    """Browse name of each member to the NodeId string it resolved to."""


@dataclass(frozen=True, slots=True)
class ActiveWire:
    """A recorded wire and what the check found at its remote end.

    ``remote`` is None for a wire restored from the store whose remote end could not be
    reached yet: it stays listed (the plant's intent survives a restart) and the host
    keeps re-checking it in the background.
    """

    wire: Wire
    remote: RemoteCapability | None

    @property
    def members(self) -> Mapping[str, str]:
        """Browse name of each remote member to its NodeId string (empty until checked)."""
        return self.remote.members if self.remote else {}


class RemoteChecker:
    """Connects to a wire's remote end and checks it; one short session per check."""

    def __init__(
        self,
        *,
        definitions: DefinitionRegistry,
        timeout: float = 2.0,
        allowed_endpoints: Collection[str] | None = None,
        client_setup: ClientSetup | None = None,
    ) -> None:
        self.definitions = definitions
        self.timeout = timeout
        self.allowed = (
            None
            if allowed_endpoints is None
            else frozenset(normalise_endpoint(url) for url in allowed_endpoints)
        )
        self.client_setup = client_setup

    async def check(self, local: LocalCapability, wire: Wire) -> RemoteCapability:
        """The checked remote capability, or Refused saying why the wire is not acceptable."""
        if (
            self.allowed is not None
            and normalise_endpoint(wire.remote_endpoint) not in self.allowed
        ):
            raise Refused(
                Refusal.INVALID_ARGUMENT,
                f"endpoint {wire.remote_endpoint} is not in this actor's allow-list",
                2,
            )
        client = Client(wire.remote_endpoint, timeout=self.timeout)
        client.session_timeout = SESSION_TIMEOUT_MS
        if self.client_setup is not None:
            await self.client_setup(client)
        try:
            async with asyncio.timeout(self.timeout):
                await client.connect()
        except Exception as exc:  # any failure to reach the remote is one refusal
            raise Refused(
                Refusal.COMMUNICATION_ERROR,
                f"cannot reach {wire.remote_endpoint}: {_describe(exc)}",
                2,
            ) from None
        try:
            async with asyncio.timeout(self.timeout):
                return await self._inspect(client, local, wire)
        except Refused:
            raise
        except ua.UaStatusCodeError as exc:
            if exc.code == ua.StatusCodes.BadNodeIdUnknown:
                raise Refused(
                    Refusal.NODE_ID_UNKNOWN,
                    f"{wire.remote_node_id} does not exist on {wire.remote_endpoint}",
                    3,
                ) from None
            raise Refused(
                Refusal.COMMUNICATION_ERROR,
                f"{wire.remote_endpoint} answered {_describe(exc)}",
                2,
            ) from None
        except (TimeoutError, OSError, ua.UaError) as exc:
            raise Refused(
                Refusal.COMMUNICATION_ERROR,
                f"{wire.remote_endpoint} failed during the check: {_describe(exc)}",
                2,
            ) from None
        finally:
            await close_quietly(client)

    async def _inspect(
        self, client: Client, local: LocalCapability, wire: Wire
    ) -> RemoteCapability:
        node = await _remote_node(client, wire)
        where = f"{wire.remote_node_id} on {wire.remote_endpoint}"
        browse_name = await node.read_browse_name()  # BadNodeIdUnknown when missing
        children = await _children(node)
        if {Native.ID, Native.TYPE, Native.PROVIDED} <= children.keys():
            dialect = Dialect.NATIVE
            names = (Native.ID, Native.TYPE, Native.PROVIDED)
        elif (
            browse_name.Name == Prototype.CAPABILITY
            and {
                Prototype.ID,
                Prototype.TYPE,
                Prototype.ROLE,
            }
            <= children.keys()
        ):
            dialect = Dialect.PROTOTYPE
            names = (Prototype.ID, Prototype.TYPE, Prototype.ROLE)
        else:
            raise Refused(Refusal.TYPE_MISMATCH, f"{where} is not a capability", 3)
        values = await client.read_values(
            [client.get_node(children[name].NodeId) for name in names]
        )
        remote_id, remote_type, direction = values
        if not isinstance(remote_id, str) or not isinstance(remote_type, str):
            raise Refused(Refusal.TYPE_MISMATCH, f"{where} has a malformed Id or Type", 3)
        if dialect is Dialect.NATIVE:
            if not isinstance(direction, bool):
                raise Refused(Refusal.TYPE_MISMATCH, f"{where}: Provided is not a Boolean", 3)
            provided = direction
        elif direction in (Prototype.ROLE_PROVIDED, Prototype.ROLE_REQUIRED):
            provided = direction == Prototype.ROLE_PROVIDED
        else:
            raise Refused(Refusal.TYPE_MISMATCH, f"{where}: ROLE {direction!r} is not a role", 3)
        if remote_id != wire.remote_capability_id:
            raise Refused(
                Refusal.TYPE_MISMATCH,
                f"{where} is capability {remote_id!r}, not {wire.remote_capability_id!r}",
                1,
            )
        if provided == local.provided:
            side = "provided" if provided else "required"
            raise Refused(
                Refusal.TYPE_MISMATCH,
                f"{local.id} and {remote_id} are both {side}: a wire joins a required and a"
                " provided capability",
                3,
            )
        if not self.definitions.compatible(local.type, remote_type):
            raise Refused(
                Refusal.TYPE_MISMATCH,
                f"{remote_id} is of type {remote_type}, which {local.id} ({local.type}) cannot use",
                3,
            )
        members: dict[str, str] = {}
        if not local.provided:
            wanted = self.definitions.members(local.type)
            if wanted:
                members = await self._resolve(client, node, children, dialect, wanted, where)
        return RemoteCapability(
            node_id=wire.remote_node_id,
            id=remote_id,
            type=remote_type,
            provided=provided,
            dialect=dialect,
            members=members,
        )

    async def _resolve(
        self,
        client: Client,
        node: Node,
        children: Mapping[str, ua.ReferenceDescription],
        dialect: Dialect,
        wanted: tuple[Member, ...],
        where: str,
    ) -> dict[str, str]:
        """Find each wanted member: via ImplementedBy, else beside the capability."""
        candidates: dict[str, tuple[ua.NodeId, ua.NodeClass]] = {}
        if dialect is Dialect.NATIVE and Native.IMPLEMENTED_BY in children:
            implemented = await client.get_node(children[Native.IMPLEMENTED_BY].NodeId).read_value()
            for target in implemented or []:
                if not isinstance(target, ua.NodeId):
                    raise Refused(Refusal.TYPE_MISMATCH, f"{where}: ImplementedBy is malformed", 3)
                target_node = client.get_node(target)
                qualified, node_class = await asyncio.gather(
                    target_node.read_browse_name(), target_node.read_node_class()
                )
                candidates.setdefault(qualified.Name, (target, node_class))
        else:
            for child_name, description in children.items():
                candidates.setdefault(child_name, (description.NodeId, description.NodeClass))
            folder = await node.get_parent()
            actor = await folder.get_parent() if folder is not None else None
            if actor is not None:
                for child_name, description in (await _children(actor)).items():
                    candidates.setdefault(child_name, (description.NodeId, description.NodeClass))
        resolved: dict[str, str] = {}
        for member in wanted:
            found = candidates.get(member.browse_name)
            if found is None or found[1].name != member.kind.value:
                raise Refused(
                    Refusal.TYPE_MISMATCH,
                    f"{where} lacks the {member.kind.value.lower()} {member.browse_name}"
                    " that its type requires",
                    3,
                )
            resolved[member.browse_name] = found[0].to_string()
        names = _TypeNames(client)
        for member in wanted:
            if not checks_signature(member):
                continue
            node_id = candidates[member.browse_name][0]
            why = mismatch(member, await _signature(client, member, node_id, names, where))
            if why is not None:
                raise Refused(Refusal.TYPE_MISMATCH, f"{where}: {why}, as its type states", 3)
        return resolved


async def _remote_node(client: Client, wire: Wire) -> Node:
    """The node the wire names; a namespace URI is looked up in the remote's NamespaceArray.

    asyncua parses ``nsu=<uri>;s=x`` into an ExpandedNodeId that a Read would send as
    ``ns=0;s=x``: the URI must become the remote's own index first.
    """
    node_id = ua.NodeId.from_string(wire.remote_node_id)
    uri = getattr(node_id, "NamespaceUri", None)
    if uri is None:
        return client.get_node(node_id)
    namespaces = await client.get_namespace_array()
    if uri not in namespaces:
        raise Refused(
            Refusal.NODE_ID_UNKNOWN,
            f"{wire.remote_node_id} does not exist on {wire.remote_endpoint}: it has no"
            f" namespace {uri}",
            3,
        )
    return client.get_node(ua.NodeId(node_id.Identifier, namespaces.index(uri), node_id.NodeIdType))


async def _signature(
    client: Client, member: Member, node_id: ua.NodeId, names: _TypeNames, where: str
) -> FoundSignature:
    """What the remote member at ``node_id`` says of its data type or arguments."""
    node = client.get_node(node_id)
    if member.kind is MemberKind.VARIABLE:
        return FoundSignature(data_type=await names.name(await node.read_data_type()))
    properties = await _children(node)
    lists: dict[str, tuple[Argument, ...]] = {}
    for name in ("InputArguments", "OutputArguments"):
        lists[name] = ()
        if name not in properties:
            continue  # a method without the property has no such arguments
        value = await client.get_node(properties[name].NodeId).read_value()
        if value is not None and not isinstance(value, list):
            value = [value]
        found = []
        for item in value or []:
            # Duck-typed: asyncua decodes into uaprotocol_auto.Argument, not ua.Argument.
            data_type, argument_name = getattr(item, "DataType", None), getattr(item, "Name", "")
            if not isinstance(data_type, ua.NodeId) or not isinstance(argument_name, str | None):
                raise Refused(
                    Refusal.TYPE_MISMATCH,
                    f"{where}: {name} of method {member.browse_name} is malformed",
                    3,
                )
            found.append(Argument(argument_name or "", await names.name(data_type)))
        lists[name] = tuple(found)
    return FoundSignature(inputs=lists["InputArguments"], outputs=lists["OutputArguments"])


class _TypeNames:
    """Names a remote's DataType NodeIds by built-in type, following HasSubtype upwards.

    A subtype (``Duration`` of ``Double``, ``LocaleId`` of ``String``) is encoded as its
    built-in type, so it is named by it; a type that derives from none (a structure, an
    enumeration, an abstract type) is named by its NodeId text. One per check: the remote's
    answers are kept only as long as its session.
    """

    def __init__(self, client: Client) -> None:
        self.client = client
        self._known: dict[ua.NodeId, str] = {}

    async def name(self, data_type: ua.NodeId) -> str:
        """The built-in type name of ``data_type`` on the remote, else its NodeId text."""
        if data_type not in self._known:
            self._known[data_type] = await self._lookup(data_type)
        return self._known[data_type]

    async def _lookup(self, data_type: ua.NodeId) -> str:
        current = data_type
        for _ in range(SUBTYPE_DEPTH):
            if current.NamespaceIndex == 0 and current.Identifier in BUILT_IN_TYPES:
                return BUILT_IN_TYPES[int(current.Identifier)]
            try:
                parents = await self.client.get_node(current).get_references(
                    ua.ObjectIds.HasSubtype, ua.BrowseDirection.Inverse, includesubtypes=False
                )
            except ua.UaStatusCodeError:  # a DataType the remote cannot browse is no built-in
                break
            if not parents:
                break
            current = parents[0].NodeId
        return str(data_type.to_string())


async def _children(node: Node) -> dict[str, ua.ReferenceDescription]:
    """The hierarchical children of ``node`` by browse name (first one wins on repeats)."""
    found: dict[str, ua.ReferenceDescription] = {}
    for description in await node.get_children_descriptions():
        found.setdefault(description.BrowseName.Name, description)
    return found


def _describe(exc: BaseException) -> str:
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
