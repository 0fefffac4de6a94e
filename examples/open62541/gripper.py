"""A gripper actor on open62541, through its Python binding o6 (PyPI ``o6``), written from
docs/information-model.md (model 1.0) and the published capability types alone: no code of
wired's is used. Rule numbers (IM-n) say which rule each part implements.

    python gripper.py --port PORT --state FILE --types DIR [--host 127.0.0.1]

Starts one server on PORT and prints one JSON line {"gripper": URL, "pid": N} once it
listens. SIGUSR2 restarts the server on the same port, its wires read back from FILE
(IM-41), and prints {"restarted": true}; SIGTERM stops it.

Limits of o6 2.2.0 this example lives with (README.md): the server listens on every
interface (``--host`` only names the endpoint printed), port 0 cannot be told back, a method
callback cannot return InputArgumentResults (IM-29 allows none), and without an o6
Credential the process exits after ten minutes (Script Mode).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import re
import signal
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import o6
from o6.ns import ns0

GRIPPER_TYPE = "urn:example:capability:gripper:1"
WIRING_TYPE = "urn:wired:capability:wiring:1"
APPLICATION_URI = "urn:wired:example:open62541:gripper"
"""Namespace 1 of the server, so its NodeIds keep one namespace URI across restarts (IM-11)."""
CONNECT_BUDGET = 2.0  # IM-27: 2 s to connect, 2 s to inspect, under the caller's 5 s
INSPECT_BUDGET = 2.0
SET_WIRING_ARGS = (
    "LocalCapabilityId",
    "RemoteCapabilityId",
    "RemoteEndpoint",
    "RemoteNodeId",
    "RemoteRole",
)
CLEAR_WIRING_ARGS = ("LocalCapabilityId", "RemoteEndpoint", "RemoteNodeId")
S = o6.StatusCode

# ------------------------------------------------------------- published types (IM-43, IM-44)


def load_types(folder: Path) -> dict[str, list[str]]:
    """Each published type URI with the URIs its definition says it is compatible with."""
    types = {}
    for path in sorted(folder.glob("*.capability.json")):
        document = json.loads(path.read_text(encoding="utf-8"))
        types[document["type"]] = list(document.get("compatibleWith", []))
    return types


def compatible(types: dict[str, list[str]], one: str, other: str) -> bool:
    """IM-10, IM-44: equal strings, or either definition lists the other."""
    return one == other or other in types.get(one, []) or one in types.get(other, [])


# ------------------------------------------------------------- endpoints and NodeIds (IM-15)

ENDPOINT = re.compile(r"^opc\.tcp://(\[[^\]]+\]|[^/:\[\]]+):(\d{1,5})(/.*)?$", re.IGNORECASE)
NODE_ID = re.compile(r"^(?:(?:ns=(\d+)|nsu=([^;]+));)?([isgb])=(.+)$", re.DOTALL)
GUID = re.compile(r"^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$", re.I)


def normal_endpoint(url: str) -> str | None:
    """The endpoint in its normal form, or None when it is not opc.tcp://host:port."""
    match = ENDPOINT.match(url)
    if match is None or not 1 <= int(match[2]) <= 65535:
        return None
    path = (match[3] or "").rstrip("/")
    return f"opc.tcp://{match[1].lower()}:{int(match[2])}{path}"


def parse_node_id(text: str) -> tuple[int | None, str | None, str] | None:
    """(index, uri, "kind=identifier") of a NodeId's text, or None when it is not one."""
    match = NODE_ID.match(text)
    if match is None:
        return None
    index, uri, kind, identifier = match.groups()
    if kind == "i" and not identifier.isdigit():
        return None
    if kind == "g" and not GUID.match(identifier):
        return None
    if index is None and uri is None:
        index = "0"
    return (int(index) if index is not None else None), uri, f"{kind}={identifier}"


class Refusal(Exception):
    """A refused call: its status code and the argument at fault (IM-21, IM-29)."""

    def __init__(self, code: int, argument: int | None, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.argument = argument


# ------------------------------------------------------------- the remote check (IM-22)


@dataclass
class Wire:
    """One wire as sent (IM-13), with its endpoint's normal form for comparing (IM-16)."""

    capability_id: str
    endpoint: str
    node_id: str
    role: str

    @property
    def key(self) -> tuple[str, str]:
        return normal_endpoint(self.endpoint) or self.endpoint, self.node_id


checks = 0
"""How many remote checks ran: each check's client gets a name of its own."""


async def check_remote(types: dict[str, list[str]], local: Capability, wire: Wire) -> None:
    """Steps 6 to 11 of IM-21: connect within 2 s, then inspect the remote node within 2 s.

    A provided capability resolves no members (IM-23): that is the consumer's concern.
    """
    global checks
    checks += 1
    name = f"check{checks}"
    client = o6.Client(normal_endpoint(wire.endpoint) or wire.endpoint, name=name)
    try:
        try:
            async with asyncio.timeout(CONNECT_BUDGET):
                await client.connect(createDefaultSubscription=False)
        except (TimeoutError, o6.StatusCodeError, OSError, RuntimeError) as error:
            raise Refusal(S.BAD_COMMUNICATION_ERROR, 2, f"cannot reach it: {error}") from None
        try:
            async with asyncio.timeout(INSPECT_BUDGET):
                await inspect(client, name, types, local, wire)
        except (TimeoutError, o6.StatusCodeError, RuntimeError) as error:
            raise Refusal(
                S.BAD_COMMUNICATION_ERROR, 2, f"failed during the check: {error}"
            ) from None
    finally:
        with contextlib.suppress(Exception):
            async with asyncio.timeout(1.0):
                await client.disconnect()


def o6_namespace(client: str, uri: str) -> str:
    """o6's short name of the remote namespace ``uri`` as mapped for the client so named.

    Each o6 client registers the namespaces of its server process-wide under its own name
    (``<client>_<name>``), and keeps them after it disconnects: a ``nsu=`` NodeId of a URI that
    two clients have seen is ambiguous to o6, so the mapping is picked by the client's name.
    A URI o6 ships a companion specification for is mapped to that one.
    """
    found = o6.ns.filter(uri=uri)
    own = [m.shortname for m in found if m.shortname.startswith(f"{client}_")]
    if own or len(found) == 1:
        return (own or [found[0].shortname])[0]
    raise Refusal(S.BAD_NODE_ID_UNKNOWN, 3, f"the namespace {uri} is not mapped by o6")


async def inspect(
    client: o6.Client, name: str, types: dict[str, list[str]], local: Capability, wire: Wire
) -> None:
    """Steps 7 to 11 of IM-21 on a connected client."""
    parsed = parse_node_id(wire.node_id)
    assert parsed is not None  # step 2 checked it
    index, uri, rest = parsed
    # o6 numbers namespaces process-wide, not as the remote does: find the node's namespace
    # URI in the remote's own NamespaceArray (IM-16), then o6's name for it on this client.
    namespaces = [str(n) for n in await client.read("i=2255")]
    if uri is None:
        assert index is not None
        if index >= len(namespaces):
            raise Refusal(S.BAD_NODE_ID_UNKNOWN, 3, f"no namespace {index} there")
        uri = namespaces[index]
    elif uri not in namespaces:
        raise Refusal(S.BAD_NODE_ID_UNKNOWN, 3, f"no namespace {uri} there")
    node = o6.NodeId(rest if uri == namespaces[0] else f"ns={o6_namespace(name, uri)};{rest}")
    try:
        browse_name = await client.read(node, attr=o6.AttributeId.BROWSE_NAME)
    except o6.StatusCodeError as error:
        if error.code == S.BAD_NODE_ID_UNKNOWN:
            raise Refusal(S.BAD_NODE_ID_UNKNOWN, 3, f"{wire.node_id} does not exist") from None
        raise
    children: dict[str, Any] = {}
    for reference in await client.browse(node, resultMask=63):
        children.setdefault(reference.browseName.name, reference.nodeId)
    if {"Id", "Type", "Provided"} <= children.keys():  # IM-49: the native dialect
        names = ("Id", "Type", "Provided")
    elif browse_name.name == "CAPABILITY" and {"ID", "TYPE", "ROLE"} <= children.keys():
        names = ("ID", "TYPE", "ROLE")  # the prototype dialect (IM-47)
    else:
        raise Refusal(S.BAD_TYPE_MISMATCH, 3, f"{wire.node_id} is not a capability")
    capability_id, capability_type, direction = await client.read([children[n] for n in names])
    if not isinstance(capability_id, str) or not isinstance(capability_type, str):
        raise Refusal(S.BAD_TYPE_MISMATCH, 3, "its Id or Type is not a String")
    if names[2] == "Provided":
        if not isinstance(direction, bool):
            raise Refusal(S.BAD_TYPE_MISMATCH, 3, "its Provided is not a Boolean")
        provided = direction
    elif direction in ("Provided", "Required"):
        provided = direction == "Provided"
    else:
        raise Refusal(S.BAD_TYPE_MISMATCH, 3, f"its ROLE {direction!r} is not a direction")
    if capability_id != wire.capability_id:
        raise Refusal(S.BAD_TYPE_MISMATCH, 1, f"it is {capability_id}")  # step 9
    if provided == local.provided:
        raise Refusal(S.BAD_TYPE_MISMATCH, 3, "it has the same direction")  # step 10
    if not compatible(types, local.type, capability_type):
        raise Refusal(S.BAD_TYPE_MISMATCH, 3, f"its type is {capability_type}")  # step 11


# ------------------------------------------------------------- the actor's address space


@dataclass
class Capability:
    """A native capability of the actor and the wires it lists."""

    id: str
    type: str
    provided: bool
    node: o6.NodeId
    wirings: o6.NodeId
    max_wirings: int | None = None
    wires: dict[tuple[str, str], Wire] = field(default_factory=dict)
    shown: dict[tuple[str, str], tuple[Wire, o6.NodeId]] = field(default_factory=dict)
    counter: int = 0


def string_arguments(names: tuple[str, ...]) -> list[Any]:
    return [argument(name, ns0.datatypes.String) for name in names]


def argument(name: str, data_type: Any) -> Any:
    described = ns0.datatypes.Argument()
    described.name = name
    described.dataType = o6.NodeId(data_type)
    described.valueRank = -1
    return described


class Gripper:
    """The gripper actor on one o6 server: its members, its capability, its Wiring one."""

    def __init__(self, server: o6.Server, types: dict[str, list[str]], store: Path) -> None:
        self.server = server
        self.types = types
        self.store = store
        self.capabilities: dict[str, Capability] = {}
        self.opened = True
        self.lock = asyncio.Lock()

    async def property(self, parent: Any, name: str, value: Any, data_type: Any) -> Any:
        """A HasProperty child (IM-3) of an explicit data type (IM-4, IM-8, IM-9)."""
        return await self.server.addVariable(
            name,
            parent,
            value,
            nodeId=o6.NodeId(f"{o6.NodeId(parent)}/{name}"),
            dataType=data_type,
            typeDefinition=ns0.vartypes.PropertyType,
            parentReference=ns0.reftypes.HasProperty,
            writable=False,
        )

    async def folder(self, parent: Any, name: str, reference: Any) -> Any:
        return await self.server.addObject(
            name,
            parent,
            nodeId=o6.NodeId(f"{o6.NodeId(parent)}/{name}"),
            typeDefinition=ns0.objtypes.FolderType,
            parentReference=reference,
        )

    async def capability_node(
        self, folder: Any, capability_id: str, capability_type: str, provided: bool
    ) -> tuple[Any, Any]:
        """A capability (IM-4, IM-6: browse name = Id) and its Wirings folder (IM-3)."""
        node = await self.server.addObject(
            capability_id,
            folder,
            nodeId=o6.NodeId(f"ns=1;s=Gripper/{capability_id}"),
            parentReference=ns0.reftypes.Organizes,
        )
        await self.property(node, "Id", capability_id, ns0.datatypes.String)
        await self.property(node, "Type", capability_type, ns0.datatypes.String)
        await self.property(node, "Provided", provided, ns0.datatypes.Boolean)
        wirings = await self.folder(node, "Wirings", ns0.reftypes.HasComponent)
        return node, wirings

    async def build(self, saved: dict[str, list[dict[str, str]]]) -> None:
        server = self.server
        actor = await server.addObject("Gripper", server.objectsNode, nodeId="ns=1;s=Gripper")
        mechanics = await server.addObject(
            "Mechanics",
            actor,
            nodeId="ns=1;s=Gripper/Mechanics",
            parentReference=ns0.reftypes.HasComponent,
        )
        # The members of urn:example:capability:gripper:1, as its published definition has them.
        self.opened_node = await server.addVariable(
            "Opened",
            mechanics,
            self.opened,
            nodeId="ns=1;s=Gripper/Mechanics/Opened",
            dataType=ns0.datatypes.Boolean,
            parentReference=ns0.reftypes.HasComponent,
            writable=False,
        )
        grip = await server.addMethod(
            "Grip",
            mechanics,
            self.grip,
            inputArgs=[argument("Close", ns0.datatypes.Boolean)],
            outputArgs=[],
            nodeId=o6.NodeId("ns=1;s=Gripper/Mechanics/Grip"),
        )
        # IM-1, IM-3: the Capabilities folder under the actor, capabilities organised by it.
        folder = await self.folder(actor, "Capabilities", ns0.reftypes.Organizes)
        node, wirings = await self.capability_node(folder, "GripperServer", GRIPPER_TYPE, True)
        await self.property(node, "MaxWirings", o6.UInt32(2), ns0.datatypes.UInt32)  # IM-9
        members = [o6.NodeId(grip), o6.NodeId(self.opened_node)]
        await self.property(node, "ImplementedBy", members, ns0.datatypes.NodeId)  # IM-8
        served = Capability(
            "GripperServer", GRIPPER_TYPE, True, o6.NodeId(node), o6.NodeId(wirings), 2
        )
        self.capabilities[served.id] = served
        # IM-17, IM-18: one Wiring capability, Provided = true, an empty Wirings folder and
        # the two methods as HasComponent children (addMethod's reference).
        wiring, _ = await self.capability_node(folder, "GripperWiring", WIRING_TYPE, True)
        await server.addMethod(
            "SetWiring",
            wiring,
            self.set_wiring,
            inputArgs=string_arguments(SET_WIRING_ARGS),
            outputArgs=[],
            nodeId=o6.NodeId("ns=1;s=Gripper/GripperWiring/SetWiring"),
        )
        await server.addMethod(
            "ClearWiring",
            wiring,
            self.clear_wiring,
            inputArgs=string_arguments(CLEAR_WIRING_ARGS),
            outputArgs=[],
            nodeId=o6.NodeId("ns=1;s=Gripper/GripperWiring/ClearWiring"),
        )
        # IM-41: the stored wires come back at the start.
        for capability in self.capabilities.values():
            for values in saved.get(capability.id, []):
                wire = Wire(**values)
                capability.wires[wire.key] = wire
            await self.show(capability)

    async def announce_restored(self) -> None:
        """IM-38: the restore at the start is a change of listed wires too."""
        for capability in self.capabilities.values():
            if capability.wires:
                await self.announce(capability)

    # --------------------------------------------------------- the member

    async def grip(self, node: Any, close: bool) -> tuple[Any, ...]:
        self.opened = not close
        await self.server.write(self.opened_node, self.opened)
        return (S.GOOD,)

    # --------------------------------------------------------- the Wiring capability

    async def set_wiring(self, node: Any, *arguments: Any) -> tuple[Any, ...]:
        return await self.answer(arguments, len(SET_WIRING_ARGS), self.set_wire)

    async def clear_wiring(self, node: Any, *arguments: Any) -> tuple[Any, ...]:
        return await self.answer(arguments, len(CLEAR_WIRING_ARGS), self.clear_wire)

    async def answer(self, arguments: tuple[Any, ...], count: int, operation: Any) -> tuple[Any]:
        """IM-28: Good without outputs, or the Bad status code.

        open62541 itself refuses a call of another number of arguments
        (BadArgumentsMissing, BadTooManyArguments) or with one that is not a String, a Null
        included (BadInvalidArgument, its InputArgumentResults BadTypeMismatch there): IM-21
        step 1, except that a Null does not count as empty here. o6 gives a callback no way
        to return InputArgumentResults, so this actor's own refusals carry none (IM-29 allows
        that; it SHOULD give them).
        """
        values = ["" if a is None else a for a in arguments]
        if len(values) != count or not all(isinstance(v, str) for v in values):
            return (S.BAD_INVALID_ARGUMENT,)
        try:
            async with self.lock:  # one wiring change at a time: each sees the last one's wires
                await operation(*values)
        except Refusal as refusal:
            return (refusal.code,)
        except Exception as error:  # the call must have an answer; say what went wrong
            print(f"internal error: {error!r}", file=sys.stderr, flush=True)
            return (S.BAD_INTERNAL_ERROR,)
        return (S.GOOD,)

    def local(self, capability_id: str) -> Capability:
        """IM-19: a capability of this actor, never the Wiring capability itself."""
        capability = self.capabilities.get(capability_id)
        if capability is None:
            raise Refusal(S.BAD_INVALID_ARGUMENT, 0, f"{capability_id!r} is not mine")
        return capability

    async def set_wire(
        self, local_id: str, capability_id: str, endpoint: str, node_id: str, role: str
    ) -> None:
        # IM-21 steps 2 to 4 need no network.
        if not capability_id:
            raise Refusal(S.BAD_INVALID_ARGUMENT, 1, "empty RemoteCapabilityId")
        if normal_endpoint(endpoint) is None:
            raise Refusal(S.BAD_INVALID_ARGUMENT, 2, f"{endpoint!r} is not opc.tcp://host:port")
        if parse_node_id(node_id) is None:
            raise Refusal(S.BAD_INVALID_ARGUMENT, 3, f"{node_id!r} is not a NodeId")
        capability = self.local(local_id)
        wire = Wire(capability_id, endpoint, node_id, role)
        full = (
            capability.max_wirings is not None and len(capability.wires) >= capability.max_wirings
        )
        if capability.provided and wire.key not in capability.wires and full:
            raise Refusal(S.BAD_TOO_MANY_OPERATIONS, 0, "MaxWirings reached")  # IM-35
        await check_remote(self.types, capability, wire)
        # IM-25: a required capability's wire is replaced; IM-26: a provided one adds one.
        wires = dict(capability.wires) if capability.provided else {}
        old = capability.wires.get(wire.key)
        wires[wire.key] = wire
        if old == wire and len(wires) == len(capability.wires):
            return  # IM-40: nothing changed, no event
        await self.commit(capability, wires)

    async def clear_wire(self, local_id: str, endpoint: str, node_id: str) -> None:
        capability = self.local(local_id)  # IM-31: in this order
        wires: dict[tuple[str, str], Wire] = {}  # IM-33: an empty endpoint clears them all
        if endpoint:
            normal = normal_endpoint(endpoint)
            if normal is None:
                raise Refusal(S.BAD_INVALID_ARGUMENT, 1, f"{endpoint!r} is not opc.tcp://host:port")
            if parse_node_id(node_id) is None:
                raise Refusal(S.BAD_INVALID_ARGUMENT, 2, f"{node_id!r} is not a NodeId")
            wires = {k: w for k, w in capability.wires.items() if k != (normal, node_id)}  # IM-32
        if len(wires) != len(capability.wires):  # IM-34: not listed, nothing to do
            await self.commit(capability, wires)

    async def commit(self, capability: Capability, wires: dict[tuple[str, str], Wire]) -> None:
        """IM-42: stored before Good (a failure refuses, changing nothing); then listed
        (IM-13); then announced (IM-38)."""
        try:
            self.save({**self.saved_now(), capability.id: [asdict(w) for w in wires.values()]})
        except OSError as error:
            raise Refusal(S.BAD_INTERNAL_ERROR, None, f"cannot store the wire: {error}") from None
        capability.wires = wires
        await self.show(capability)
        await self.announce(capability)

    def saved_now(self) -> dict[str, list[dict[str, str]]]:
        return {c.id: [asdict(w) for w in c.wires.values()] for c in self.capabilities.values()}

    def save(self, content: dict[str, list[dict[str, str]]]) -> None:
        """One atomic, durable write of the whole file."""
        temporary = self.store.with_name(self.store.name + ".tmp")
        with open(temporary, "w", encoding="utf-8") as out:
            json.dump(content, out, indent=1)
            out.flush()
            os.fsync(out.fileno())
        os.replace(temporary, self.store)

    async def show(self, capability: Capability) -> None:
        """List the capability's wires under its Wirings folder (IM-12), one object each."""
        for key, (wire, node) in list(capability.shown.items()):
            if capability.wires.get(key) != wire:
                await self.server.deleteNode(node)  # with its properties
                del capability.shown[key]
        for key, wire in capability.wires.items():
            if key in capability.shown:
                continue
            capability.counter += 1
            node = await self.server.addObject(
                f"Wiring{capability.counter}",
                capability.wirings,
                nodeId=o6.NodeId(f"{o6.NodeId(capability.wirings)}/{capability.counter}"),
                parentReference=ns0.reftypes.HasComponent,
            )
            for name, value in (
                ("RemoteCapabilityId", wire.capability_id),
                ("RemoteEndpoint", wire.endpoint),
                ("RemoteNodeId", wire.node_id),
                ("RemoteRole", wire.role),
            ):
                await self.property(node, name, value, ns0.datatypes.String)
            capability.shown[key] = (wire, o6.NodeId(node))

    async def announce(self, capability: Capability) -> None:
        """IM-38: a GeneralModelChangeEvent from the Server object naming the capability."""
        change = ns0.datatypes.ModelChangeStructureDataType()
        change.affected = capability.node
        change.affectedType = o6.NodeId(ns0.objtypes.BaseObjectType)
        change.verb = 0x0C  # ReferenceAdded | ReferenceDeleted
        await self.server.createEvent(
            ns0.objtypes.GeneralModelChangeEventType,
            message=f"wirings of {capability.id} changed",
            fields={"/Changes": [change]},
        )


# ------------------------------------------------------------- the server


def read_store(store: Path) -> dict[str, list[dict[str, str]]]:
    if not store.exists():
        return {}
    content: dict[str, list[dict[str, str]]] = json.loads(store.read_text(encoding="utf-8"))
    return content


async def start(port: int, types: dict[str, list[str]], store: Path) -> o6.Server:
    """A started server with the gripper on it, its wires read back from ``store``."""
    server = o6.Server(port=port, applicationUri=APPLICATION_URI)
    server.start()
    await server.waitReady()  # raises when the port cannot be bound
    gripper = Gripper(server, types, store)
    await gripper.build(read_store(store))
    await gripper.announce_restored()
    return server


async def stop(server: o6.Server) -> None:
    stopping = server.stop()  # on the server's own loop: a task to await
    if stopping is not None:
        await stopping


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--port", type=int, required=True, help="TCP port (o6 cannot tell 0 back)")
    parser.add_argument("--state", type=Path, required=True, help="the JSON file of the wires")
    parser.add_argument("--types", type=Path, required=True, help="the *.capability.json folder")
    parser.add_argument("--host", default="127.0.0.1", help="the host of the endpoint printed")
    args = parser.parse_args()
    args.state.parent.mkdir(parents=True, exist_ok=True)
    types = load_types(args.types)
    server = await start(args.port, types, args.state)
    print(json.dumps({"gripper": f"opc.tcp://{args.host}:{args.port}", "pid": os.getpid()}))
    sys.stdout.flush()
    loop = asyncio.get_running_loop()
    stopping = asyncio.Event()
    restarts: asyncio.Queue[None] = asyncio.Queue()
    loop.add_signal_handler(signal.SIGTERM, stopping.set)
    loop.add_signal_handler(signal.SIGINT, stopping.set)
    loop.add_signal_handler(signal.SIGUSR2, restarts.put_nowait, None)

    async def restart_on_signal() -> None:
        nonlocal server
        while True:
            await restarts.get()
            await stop(server)
            server = await start(args.port, types, args.state)
            print(json.dumps({"restarted": True}), flush=True)

    restarter = asyncio.create_task(restart_on_signal())
    await stopping.wait()
    restarter.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await restarter
    await stop(server)


if __name__ == "__main__":
    asyncio.run(main())
