"""Discovery against servers that answer garbage: findings or an error scan, never a crash.

Raw asyncua builds what no SDK would: an Organizes reference back up (a cycle), a folder
of thousands of objects, capabilities in a foreign namespace index, tiny operation limits,
wires behind a proxy that hands out continuation points, and TCP listeners that answer
nonsense or nothing.
"""

from __future__ import annotations

import asyncio
import itertools
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Any

import pytest
import pytest_asyncio
from asyncua import Server, ua

from wired.actor import endpoint_url, new_server, stop_server
from wired.contract import Native
from wired.model import FindingKind
from wired.opcua import Discoverer, DiscoveryOptions, discover, open_session
from wired.opcua.settings import ConnectionSettings

on_module_loop = pytest.mark.asyncio(loop_scope="module")
BIG = 1500


async def capability(folder: Any, ns: int, name: str, provided: bool = True) -> Any:
    """A plain native capability object (no SDK types) with an empty Wirings folder."""
    node = await folder.add_object(ns, name)
    await node.add_property(ns, Native.ID, name)
    await node.add_property(ns, Native.TYPE, "urn:test:t:1")
    await node.add_property(ns, Native.PROVIDED, provided)
    await node.add_folder(ns, Native.WIRINGS)
    return node


async def add_objects(server: Server, parent: ua.NodeId, ns: int, names: list[str]) -> None:
    """Many plain objects under ``parent`` in one AddNodes call (one by one takes seconds)."""
    items = []
    for name in names:
        item = ua.AddNodesItem()
        item.RequestedNewNodeId = ua.NodeId(f"big/{name}", ns)
        item.BrowseName = ua.QualifiedName(name, ns)
        item.NodeClass = ua.NodeClass.Object
        item.ParentNodeId = parent
        item.ReferenceTypeId = ua.NodeId(ua.ObjectIds.Organizes)
        item.TypeDefinition = ua.NodeId(ua.ObjectIds.BaseObjectType)
        attributes = ua.ObjectAttributes()
        attributes.DisplayName = ua.LocalizedText(name)
        item.NodeAttributes = attributes
        items.append(item)
    for result in await server.iserver.isession.add_nodes(items):
        result.StatusCode.check()


@dataclass
class Strange:
    """The running strange server and its URL."""

    server: Server
    url: str


@pytest_asyncio.fixture(scope="module", loop_scope="module")
async def strange() -> AsyncIterator[Strange]:
    """A server with a cycle, a huge folder and capabilities in an unusual namespace."""
    server: Server = await new_server(name="strange")
    ns = await server.register_namespace("urn:test:strange")
    other = await server.register_namespace("urn:test:other")
    objects = server.nodes.objects
    loop = await objects.add_object(ns, "Loop")
    inner = await loop.add_object(ns, "Inner")
    await inner.add_reference(loop.nodeid, ua.ObjectIds.Organizes)  # a cycle back up
    await inner.add_reference(objects.nodeid, ua.ObjectIds.Organizes)
    big = await objects.add_folder(ns, "Big")
    await add_objects(server, big.nodeid, ns, [f"Item{n}" for n in range(BIG)])
    plc = await objects.add_object(ns, "Plc")
    folder = await plc.add_folder(other, Native.CAPABILITIES)  # another namespace index
    for name in ("One", "Two", "Three", "Four"):
        await capability(folder, other, name)
    await server.start()
    yield Strange(server, endpoint_url(server))
    await stop_server(server)


@on_module_loop
async def test_cycles_and_big_folders_are_browsed_once(strange: Strange) -> None:
    """A cycle ends at the first visit and a 3000-node folder costs one more level."""
    cell = await discover([strange.url])
    [server] = cell.servers
    assert server.reachable
    assert {c.id for _, _, c in cell.capabilities()} == {"One", "Two", "Three", "Four"}
    assert server.nodes_browsed > BIG
    assert server.requests <= 10
    assert cell.findings == ()


@on_module_loop
async def test_node_limit_hit_in_a_big_folder_is_reported(strange: Strange) -> None:
    """Browsing stops at max_nodes and a node_limit_reached finding says so."""
    cell = await discover([strange.url], options=DiscoveryOptions(max_nodes=500))
    assert cell.servers[0].truncated
    assert cell.servers[0].nodes_browsed == 500
    assert [f.kind for f in cell.findings] == [FindingKind.NODE_LIMIT_REACHED]


@on_module_loop
async def test_operation_limits_split_requests_and_are_read_once(strange: Strange) -> None:
    """With tiny MaxNodesPerRead/Browse the answers are the same, in more requests."""
    plain = await discover([strange.url])
    limits = [
        ua.ObjectIds.Server_ServerCapabilities_OperationLimits_MaxNodesPerRead,
        ua.ObjectIds.Server_ServerCapabilities_OperationLimits_MaxNodesPerBrowse,
    ]
    for node in limits:
        await strange.server.get_node(ua.NodeId(node)).write_value(
            ua.Variant(50, ua.VariantType.UInt32)
        )
    discoverer = Discoverer()
    try:
        async with open_session(strange.url, ConnectionSettings(), request_timeout=5) as inner:
            session = ReadCounting(inner)
            split = await discoverer.discover([strange.url], sessions={strange.url: session})
            again = await discoverer.discover([strange.url], sessions={strange.url: session})
    finally:
        for node in limits:
            await strange.server.get_node(ua.NodeId(node)).write_value(
                ua.Variant(10000, ua.VariantType.UInt32)
            )
    assert split.model_dump(exclude={"servers"}) == plain.model_dump(exclude={"servers"})
    assert split.servers[0].requests >= BIG // 50  # the 3000 objects, 50 at a time
    assert again.model_dump(exclude={"servers"}) == plain.model_dump(exclude={"servers"})
    assert session.reads[limits[0]] == 1  # limits read once
    assert again.servers[0].requests >= BIG // 50  # the layout's guess split at the limits too


class ReadCounting:
    """A real session that counts how often each numeric NodeId is read."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.reads: dict[int, int] = {}

    async def browse(self, parameters: Any) -> list[Any]:
        """Browse, passed through."""
        return list(await self.inner.browse(parameters))

    async def browse_next(self, parameters: Any) -> list[Any]:
        """BrowseNext, passed through."""
        return list(await self.inner.browse_next(parameters))

    async def read(self, parameters: Any) -> list[Any]:
        """Read, counted."""
        for item in parameters.NodesToRead:
            if isinstance(item.NodeId.Identifier, int) and item.NodeId.NamespaceIndex == 0:
                key = item.NodeId.Identifier
                self.reads[key] = self.reads.get(key, 0) + 1
        return list(await self.inner.read(parameters))


class ChoppingSession:
    """A real session that hands out at most ``per_answer`` references, then continuation points."""

    def __init__(self, inner: Any, per_answer: int) -> None:
        self.inner = inner
        self.per_answer = per_answer
        self.rest: dict[bytes, list[Any]] = {}
        self.counter = itertools.count()
        self.browse_next_calls = 0

    def _chop(self, result: Any) -> Any:
        references = list(result.References)
        result.References = references[: self.per_answer]
        if len(references) > self.per_answer:
            point = f"cp{next(self.counter)}".encode()
            self.rest[point] = references[self.per_answer :]
            result.ContinuationPoint = point
        return result

    async def browse(self, parameters: Any) -> list[Any]:
        """Browse, cut to ``per_answer`` references per node."""
        return [self._chop(r) for r in await self.inner.browse(parameters)]

    async def browse_next(self, parameters: Any) -> list[Any]:
        """The next piece of each continuation point."""
        self.browse_next_calls += 1
        results = []
        for point in parameters.ContinuationPoints:
            result = ua.BrowseResult()
            result.References = self.rest.pop(point)
            results.append(self._chop(result))
        return results

    async def read(self, parameters: Any) -> list[Any]:
        """Read, passed through."""
        return list(await self.inner.read(parameters))


@on_module_loop
async def test_continuation_points_are_followed_with_browse_next(strange: Strange) -> None:
    """References handed out in pieces are all collected through BrowseNext."""
    async with open_session(strange.url, ConnectionSettings(), request_timeout=5) as session:
        chopping = ChoppingSession(session, per_answer=200)
        cell = await discover([strange.url], sessions={strange.url: chopping})
    assert {c.id for _, _, c in cell.capabilities()} == {"One", "Two", "Three", "Four"}
    assert cell.servers[0].nodes_browsed > BIG
    assert chopping.browse_next_calls >= BIG // 200
    assert not chopping.rest


async def serve(handler: Any) -> tuple[asyncio.Server, str]:
    """A loopback TCP listener running ``handler`` per connection, and its opc.tcp URL."""
    listener = await asyncio.start_server(handler, "127.0.0.1", 0)
    port = listener.sockets[0].getsockname()[1]
    return listener, f"opc.tcp://127.0.0.1:{port}"


async def test_garbage_and_silent_listeners_become_unreachable_findings() -> None:
    """A listener answering nonsense and one answering nothing are findings, not crashes."""

    async def nonsense(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        await reader.read(100)
        writer.write(b"HTTP/1.1 400 Bad Request\r\n\r\n" + bytes(range(256)) * 4)
        await writer.drain()
        writer.close()

    async def silent(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        await reader.read(100)
        await asyncio.sleep(5)

    garbage, garbage_url = await serve(nonsense)
    quiet, quiet_url = await serve(silent)
    try:
        cell = await discover(
            [garbage_url, quiet_url, "not a url at all"], options=DiscoveryOptions(timeout=0.5)
        )
    finally:
        for listener in (garbage, quiet):
            listener.close()
    assert [s.reachable for s in cell.servers] == [False, False, False]
    assert {f.kind for f in cell.findings} == {FindingKind.SERVER_UNREACHABLE}
    quiet_finding = next(f for f in cell.findings if f.server == quiet_url)
    assert "no answer within 0.5 s" in quiet_finding.message
