"""The discovery browser: one server's capabilities in a few large requests.

Level by level from the Root, every node of a level is browsed in one Browse request
(split only at the server's MaxNodesPerBrowse; continuation points fetched with
BrowseNext), following hierarchical references forward and skipping the standard
Server, Types and Views subtrees. Each node is recorded once (cycles end there), at most
``max_nodes`` of them. Then every capability and wire property is read in one Read
(split only at MaxNodesPerRead), and the server's NamespaceArray with them: what each
``ns=<index>`` means there, so that NodeIds compare as nodes. The operation limits are
read once per session.
"""

from __future__ import annotations

import contextlib
import weakref
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from asyncua import ua

from wired.model.address_space import BrowsedNode, BrowsedTree, assemble, variables_to_read
from wired.model.address_space import wants_variables as _wants_variables
from wired.model.scan import Scalar, ServerScan, Value
from wired.opcua.session import Session
from wired.opcua.settings import DiscoveryOptions

ROOT = ua.NodeId(ua.ObjectIds.RootFolder)
_NAMESPACE_ARRAY = ua.NodeId(ua.ObjectIds.Server_NamespaceArray)
_SERVER_ARRAY = ua.NodeId(ua.ObjectIds.Server_ServerArray)
_HIERARCHICAL = ua.NodeId(ua.ObjectIds.HierarchicalReferences)
_STRUCTURE = ua.NodeClass.Object | ua.NodeClass.Method
_EVERYTHING = _STRUCTURE | ua.NodeClass.Variable
_RESULTS = ua.BrowseResultMask.BrowseName | ua.BrowseResultMask.DisplayName
_RESULTS |= ua.BrowseResultMask.NodeClass
_LIMIT_NODES = (
    ua.ObjectIds.Server_ServerCapabilities_OperationLimits_MaxNodesPerRead,
    ua.ObjectIds.Server_ServerCapabilities_OperationLimits_MaxNodesPerBrowse,
)


@dataclass(frozen=True, slots=True)
class Limits:
    """The server's operation limits that discovery splits at (0: no limit)."""

    max_nodes_per_read: int = 0
    max_nodes_per_browse: int = 0


class LimitsCache:
    """Operation limits by session, so that a kept session reads them only once."""

    def __init__(self) -> None:
        self._by_session: weakref.WeakKeyDictionary[Any, Limits] = weakref.WeakKeyDictionary()

    def get(self, session: Session) -> Limits | None:
        """The limits read earlier on ``session``, if any."""
        try:
            return self._by_session.get(session)
        except TypeError:  # a session that cannot be weakly referenced is never cached
            return None

    def put(self, session: Session, limits: Limits) -> None:
        """Remember ``limits`` for as long as ``session`` lives."""
        with contextlib.suppress(TypeError):
            self._by_session[session] = limits


def _chunks(items: Sequence[Any], size: int) -> Iterable[Sequence[Any]]:
    step = size if size > 0 else max(len(items), 1)
    for start in range(0, len(items), step):
        yield items[start : start + step]


def _plain(node_id: ua.NodeId) -> ua.NodeId:
    """A NodeId without the ExpandedNodeId parts a Browse answer may carry."""
    return ua.NodeId(node_id.Identifier, node_id.NamespaceIndex, node_id.NodeIdType)


def _scalar(value: Any) -> Scalar:
    if value is None or isinstance(value, str | bool | int | float):
        return value
    if isinstance(value, ua.NodeId):
        return str(value.to_string())
    if isinstance(value, ua.LocalizedText):
        return str(value.Text)
    if isinstance(value, ua.QualifiedName):
        return str(value.to_string())
    return repr(value)


def _status_name(status: ua.StatusCode) -> str:
    try:
        return str(status.name)
    except Exception:  # a code asyncua does not know, from a strange server
        return f"0x{int(status.value):08X}"


def _uris(value: Value | None) -> tuple[str, ...]:
    """An array of URIs as read (the NamespaceArray, the ServerArray); empty when
    unreadable or not an array of strings."""
    if value is None or not value.array or not isinstance(value.value, tuple):
        return ()
    if not all(isinstance(uri, str) for uri in value.value):
        return ()
    return tuple(str(uri) for uri in value.value)


def _value(data: ua.DataValue) -> Value:
    status = data.StatusCode
    if status is not None and not status.is_good():
        return Value(type="Null", status=_status_name(status))
    variant = data.Value
    if variant is None:
        return Value(type="Null")
    raw = variant.Value
    if isinstance(raw, list):
        return Value(
            type=variant.VariantType.name, value=tuple(_scalar(v) for v in raw), array=True
        )
    return Value(type=variant.VariantType.name, value=_scalar(raw), array=variant.is_array)


class ServerBrowser:
    """Scans one server through one session; counts the requests it sends."""

    def __init__(self, session: Session, *, options: DiscoveryOptions, limits: LimitsCache):
        self.session = session
        self.options = options
        self.cache = limits
        self.requests = 0
        self._ids: dict[str, ua.NodeId] = {}
        """The NodeId behind each recorded string: never re-parsed from text."""

    async def limits(self) -> Limits:
        """The server's operation limits, read once per session (0 where unreadable)."""
        known = self.cache.get(self.session)
        if known is not None:
            return known
        params = ua.ReadParameters()
        params.TimestampsToReturn = ua.TimestampsToReturn.Neither
        params.NodesToRead = [self._read_id(ua.NodeId(node)) for node in _LIMIT_NODES]
        self.requests += 1
        values = [_value(dv) for dv in await self.session.read(params)]
        numbers = [v.value if isinstance(v.value, int) and v.value > 0 else 0 for v in values]
        limits = Limits(max_nodes_per_read=int(numbers[0]), max_nodes_per_browse=int(numbers[1]))
        self.cache.put(self.session, limits)
        return limits

    @staticmethod
    def _read_id(node_id: ua.NodeId) -> ua.ReadValueId:
        item = ua.ReadValueId()
        item.NodeId = node_id
        item.AttributeId = ua.AttributeIds.Value
        return item

    async def browse(
        self, nodes: Sequence[tuple[ua.NodeId, bool]], limits: Limits
    ) -> list[list[Any]]:
        """The forward hierarchical references of each node (variables too where asked)."""
        references: list[list[Any]] = [[] for _ in nodes]
        pending: list[tuple[int, bytes]] = []
        offset = 0
        for chunk in _chunks(nodes, limits.max_nodes_per_browse):
            params = ua.BrowseParameters()
            params.RequestedMaxReferencesPerNode = self.options.max_references_per_node
            params.NodesToBrowse = [self._description(node, full) for node, full in chunk]
            self.requests += 1
            results = await self.session.browse(params)
            for index, result in enumerate(results[: len(chunk)]):
                self._collect(references, pending, offset + index, result)
            offset += len(chunk)
        while pending:
            batch, pending = pending, []
            for chunk in _chunks(batch, limits.max_nodes_per_browse):
                params = ua.BrowseNextParameters()
                params.ReleaseContinuationPoints = False
                params.ContinuationPoints = [point for _, point in chunk]
                self.requests += 1
                results = await self.session.browse_next(params)
                for (index, _), result in zip(chunk, results, strict=False):
                    self._collect(references, pending, index, result)
        return references

    @staticmethod
    def _collect(
        references: list[list[Any]], pending: list[tuple[int, bytes]], index: int, result: Any
    ) -> None:
        if result.StatusCode is not None and not result.StatusCode.is_good():
            return  # a node the server cannot browse contributes nothing
        references[index].extend(result.References or [])
        if result.ContinuationPoint:
            pending.append((index, result.ContinuationPoint))

    @staticmethod
    def _description(node_id: ua.NodeId, full: bool) -> ua.BrowseDescription:
        description = ua.BrowseDescription()
        description.NodeId = node_id
        description.BrowseDirection = ua.BrowseDirection.Forward
        description.ReferenceTypeId = _HIERARCHICAL
        description.IncludeSubtypes = True
        description.NodeClassMask = int(_EVERYTHING if full else _STRUCTURE)
        description.ResultMask = int(_RESULTS)
        return description

    async def read(self, node_ids: Sequence[str], limits: Limits) -> dict[str, Value]:
        """The values of ``node_ids``: one Read, split only at MaxNodesPerRead."""
        values: dict[str, Value] = {}
        for chunk in _chunks(node_ids, limits.max_nodes_per_read):
            params = ua.ReadParameters()
            params.TimestampsToReturn = ua.TimestampsToReturn.Neither
            params.NodesToRead = [self._read_id(self._ids[n]) for n in chunk]
            self.requests += 1
            answers = await self.session.read(params)
            for node_id, data in zip(chunk, answers, strict=False):
                values[node_id] = _value(data)
        return values

    async def scan(self, endpoint: str) -> ServerScan:
        """Browse the whole tree level by level, then read every property in one go."""
        limits = await self.limits()
        tree = BrowsedTree()
        root_id = str(ROOT.to_string())
        tree.add(BrowsedNode(root_id, None, "Root", "Root", "Object"))
        frontier: list[tuple[ua.NodeId, bool]] = [(ROOT, False)]
        frontier_ids = [root_id]
        truncated = False
        skipped = self.options.skipped
        while frontier and not truncated:
            answers = await self.browse(frontier, limits)
            next_frontier: list[tuple[ua.NodeId, bool]] = []
            next_ids: list[str] = []
            for parent_id, references in zip(frontier_ids, answers, strict=True):
                parent = tree.nodes[parent_id]
                for reference in references:
                    target = reference.NodeId
                    if getattr(target, "ServerIndex", 0):
                        continue  # a node on another server: never followed
                    node_id = str(target.to_string())
                    if node_id in tree.nodes or node_id in skipped:
                        continue
                    if len(tree.nodes) >= self.options.max_nodes:
                        truncated = True
                        break
                    name = reference.BrowseName.Name if reference.BrowseName else None
                    shown = reference.DisplayName.Text if reference.DisplayName else None
                    node = BrowsedNode(
                        node_id=node_id,
                        parent=parent_id,
                        browse_name=str(name or ""),
                        display_name=str(shown or name or ""),
                        node_class=ua.NodeClass(reference.NodeClass).name,
                    )
                    tree.add(node)
                    self._ids[node_id] = _plain(target)
                    if node.node_class == "Object":
                        next_frontier.append((_plain(target), _wants_variables(node, parent)))
                        next_ids.append(node_id)
                if truncated:
                    break
            frontier, frontier_ids = next_frontier, next_ids
        namespace_array = str(_NAMESPACE_ARRAY.to_string())
        server_array = str(_SERVER_ARRAY.to_string())
        self._ids.setdefault(namespace_array, _NAMESPACE_ARRAY)  # Server is never browsed
        self._ids.setdefault(server_array, _SERVER_ARRAY)
        values = await self.read([*variables_to_read(tree), namespace_array, server_array], limits)
        namespaces = _uris(values.get(namespace_array))
        stated = _uris(values.get(server_array))  # index 0 is the server itself
        scan = assemble(
            endpoint,
            tree,
            values,
            truncated=truncated,
            max_nodes=self.options.max_nodes,
            requests=self.requests,
        )
        return replace(scan, namespaces=namespaces, application_uri=stated[0] if stated else None)
