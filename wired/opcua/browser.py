"""The discovery browser: one server's capabilities in a few large requests.

Level by level from the Root, every node of a level is browsed in one Browse request
(split only at the server's MaxNodesPerBrowse; continuation points fetched with
BrowseNext), following hierarchical references forward and skipping the standard
Server, Types and Views subtrees. Each node is recorded once (cycles end there), at most
``max_nodes`` of them. Then every capability and wire property is read in one Read
(split only at MaxNodesPerRead), and the server's NamespaceArray with them: what each
``ns=<index>`` means there, so that NodeIds compare as nodes. The operation limits are
read once per session.

A kept session remembers the layout of its last scan (``SessionMemory``): the nodes it
browsed and the variables it read. The next scan of that session asks for all of them at
once, one Browse and one Read side by side, then walks the tree level by level as before
on those answers, asking only for what the guess missed (a new node, a new wire). The
layout is a guess of what to ask, never an answer: every node the scan records comes
from an answer of this scan, so the result is the level-by-level one, in two requests
instead of one per level when nothing moved. Without a layout, the Root and the Objects
folder are asked together (a level saved).

``rescan`` is the targeted scan of a model-change event: only the wire lists of the
capabilities it names are browsed and read again, and spliced into the last scan's tree;
``None`` when the event names nothing it can follow (then a full scan is due).
"""

from __future__ import annotations

import asyncio
import contextlib
import weakref
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from asyncua import ua

from wired.contract import Dialect, Native, Prototype
from wired.model.address_space import BrowsedNode, BrowsedTree, assemble, variables_to_read
from wired.model.address_space import wants_variables as _wants_variables
from wired.model.scan import Scalar, ServerScan, Value
from wired.opcua.answers import (
    BrowseAnswer,
    Reference,
    browse_answers,
    from_asyncua,
    read_values,
)
from wired.opcua.session import Session
from wired.opcua.settings import DiscoveryOptions

ROOT = ua.NodeId(ua.ObjectIds.RootFolder)
_OBJECTS = ua.NodeId(ua.ObjectIds.ObjectsFolder)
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


Ask = tuple[str, ua.NodeId, bool]
"""A node to browse: its NodeId as recorded, as sent, and whether its variables are wanted."""


@dataclass(slots=True)
class Layout:
    """What one scan of a session browsed and read: the guess of what the next scan will
    ask, and the tree that a targeted rescan splices new wire lists into."""

    scan: ServerScan
    tree: BrowsedTree
    browsed: dict[tuple[str, bool], ua.NodeId]
    """Every node browsed (by NodeId and whether its variables were asked for)."""
    read: dict[str, ua.NodeId]
    """Every variable read, the NamespaceArray and ServerArray with them."""
    values: dict[str, Value]
    repeats: frozenset[str] = frozenset()
    """Nodes that more than one reference reached: where the first path wins, a splice of
    part of the tree cannot tell which path a full browse would take."""


class SessionMemory:
    """What discovery learnt of each kept session: its operation limits (read once) and
    the layout of its last scan. Forgotten with the session."""

    def __init__(self) -> None:
        self._limits: weakref.WeakKeyDictionary[Any, Limits] = weakref.WeakKeyDictionary()
        self._layouts: weakref.WeakKeyDictionary[Any, Layout] = weakref.WeakKeyDictionary()

    def get(self, session: Session) -> Limits | None:
        """The limits read earlier on ``session``, if any."""
        try:
            return self._limits.get(session)
        except TypeError:  # a session that cannot be weakly referenced is never cached
            return None

    def put(self, session: Session, limits: Limits) -> None:
        """Remember ``limits`` for as long as ``session`` lives."""
        with contextlib.suppress(TypeError):
            self._limits[session] = limits

    def layout(self, session: Session) -> Layout | None:
        """The layout of the last scan made on ``session``, if any."""
        try:
            return self._layouts.get(session)
        except TypeError:
            return None

    def keep(self, session: Session, layout: Layout) -> None:
        """Remember ``layout`` as the last scan of ``session``."""
        with contextlib.suppress(TypeError):
            self._layouts[session] = layout

    def forget(self, session: Session) -> None:
        """Drop the layout of ``session`` (its next scan walks level by level)."""
        with contextlib.suppress(TypeError):
            self._layouts.pop(session, None)


LimitsCache = SessionMemory
"""The name the discoverer and the conformance probe know it by."""


def _chunks(items: Sequence[Any], size: int) -> Iterable[Sequence[Any]]:
    step = size if size > 0 else max(len(items), 1)
    for start in range(0, len(items), step):
        yield items[start : start + step]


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


def value_of(data: ua.DataValue) -> Value:
    """A property as read, from the DataValue asyncua decoded."""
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
        values = await self._read(params)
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
    ) -> list[list[Reference]]:
        """The forward hierarchical references of each node (variables too where asked)."""
        references: list[list[Reference]] = [[] for _ in nodes]
        pending: list[tuple[int, bytes]] = []
        offset = 0
        for chunk in _chunks(nodes, limits.max_nodes_per_browse):
            params = ua.BrowseParameters()
            params.RequestedMaxReferencesPerNode = self.options.max_references_per_node
            params.NodesToBrowse = [self._description(node, full) for node, full in chunk]
            self.requests += 1
            results = await self._browse(params)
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
                results = await self._browse(params)
                for (index, _), result in zip(chunk, results, strict=False):
                    self._collect(references, pending, index, result)
        return references

    @staticmethod
    def _collect(
        references: list[list[Reference]],
        pending: list[tuple[int, bytes]],
        index: int,
        result: BrowseAnswer,
    ) -> None:
        if not result.good:
            return  # a node the server cannot browse contributes nothing
        references[index].extend(result.references)
        if result.continuation:
            pending.append((index, result.continuation))

    async def _browse(self, params: Any) -> list[BrowseAnswer]:
        """One Browse or BrowseNext, its answer decoded for discovery (``answers``).

        asyncua's ``UaClient`` sends a request and hands back the answer's bytes in
        ``_send_request`` (what its own ``browse`` calls before decoding); another
        session (a test's wrapper) is asked through its services."""
        next_ = isinstance(params, ua.BrowseNextParameters)
        send = getattr(self.session, "_send_request", None)
        if send is None:
            service = self.session.browse_next if next_ else self.session.browse
            return [from_asyncua(result) for result in await service(params)]
        request: Any = ua.BrowseNextRequest() if next_ else ua.BrowseRequest()
        request.Parameters = params
        return browse_answers(await send(request), next_=next_)

    async def _read(self, params: ua.ReadParameters) -> list[Value]:
        """One Read, its answer decoded for discovery (as ``_browse``)."""
        send = getattr(self.session, "_send_request", None)
        if send is None:
            return [value_of(data) for data in await self.session.read(params)]
        request = ua.ReadRequest()
        request.Parameters = params
        return read_values(await send(request), value_of)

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
            answers = await self._read(params)
            for node_id, value in zip(chunk, answers, strict=False):
                values[node_id] = value
        return values

    async def _ask(
        self, nodes: Sequence[Ask], variables: Sequence[str], limits: Limits
    ) -> tuple[dict[tuple[str, bool], list[Reference]], dict[str, Value]]:
        """Browse ``nodes`` and read ``variables`` side by side: the answers of a guess.

        A server that refuses the larger requests of a guess (an operation limit it does
        not state) answers nothing here, and the walk asks level by level."""
        if not nodes and not variables:
            return {}, {}
        try:
            async with asyncio.TaskGroup() as group:
                browsed = group.create_task(self.browse([(n, f) for _, n, f in nodes], limits))
                read = group.create_task(self.read(variables, limits)) if variables else None
        except BaseExceptionGroup as failed:  # one request's error, as a walk would raise it
            first = failed.exceptions[0]
            if isinstance(first, ua.UaStatusCodeError):
                return {}, {}
            raise first from None
        answers = {(s, f): refs for (s, _, f), refs in zip(nodes, browsed.result(), strict=True)}
        return answers, (read.result() if read is not None else {})

    async def _walk(
        self,
        tree: BrowsedTree,
        frontier: list[Ask],
        known: Mapping[tuple[str, bool], list[Reference]],
        limits: Limits,
    ) -> _Walk:
        """Record the subtrees below ``frontier`` level by level, each level from the
        answers ``known`` or else from one Browse of what they lack."""
        walk = _Walk()
        skipped = self.options.skipped
        while frontier and not walk.truncated:
            missing = [ask for ask in frontier if (ask[0], ask[2]) not in known]
            answers = dict(known)
            if missing:
                fresh = await self.browse([(n, f) for _, n, f in missing], limits)
                answers.update(zip([(s, f) for s, _, f in missing], fresh, strict=True))
            next_frontier: list[Ask] = []
            for parent_id, parent_node_id, full in frontier:
                walk.browsed[(parent_id, full)] = parent_node_id
                parent = tree.nodes[parent_id]
                for reference in answers[(parent_id, full)]:
                    if reference.server_index:
                        continue  # a node on another server: never followed
                    node_id = reference.node_id
                    if node_id in tree.nodes:
                        walk.repeats.add(node_id)
                        continue
                    if node_id in skipped:
                        continue
                    if len(tree.nodes) >= self.options.max_nodes:
                        walk.truncated = True
                        break
                    name, shown = reference.browse_name, reference.display_name
                    node = BrowsedNode(
                        node_id=node_id,
                        parent=parent_id,
                        browse_name=str(name or ""),
                        display_name=str(shown or name or ""),
                        node_class=ua.NodeClass(reference.node_class).name,
                    )
                    tree.add(node)
                    walk.added.append(node_id)
                    plain = reference.target()
                    self._ids[node_id] = plain
                    if node.node_class == "Object":
                        next_frontier.append((node_id, plain, _wants_variables(node, parent)))
                if walk.truncated:
                    break
            frontier = next_frontier
        return walk

    async def _values(
        self, wanted: Sequence[str], known: Mapping[str, Value], limits: Limits
    ) -> dict[str, Value]:
        """The values of ``wanted``: those ``known`` as they are, the others read now."""
        missing = [node_id for node_id in dict.fromkeys(wanted) if node_id not in known]
        fresh = await self.read(missing, limits) if missing else {}
        return {
            node_id: fresh[node_id] if node_id in fresh else known[node_id] for node_id in wanted
        }

    async def scan(self, endpoint: str) -> ServerScan:
        """Browse the whole tree level by level, then read every property in one go (on
        the answers to the last scan's layout where this session has one)."""
        limits = await self.limits()
        layout = self.cache.layout(self.session)
        tree = BrowsedTree()
        root_id = str(ROOT.to_string())
        tree.add(BrowsedNode(root_id, None, "Root", "Root", "Object"))
        self._ids.setdefault(_NAMESPACE_ARRAY_ID, _NAMESPACE_ARRAY)  # Server is never browsed
        self._ids.setdefault(_SERVER_ARRAY_ID, _SERVER_ARRAY)
        if layout is None:
            # The Objects folder is where every machine's nodes are: asked with the Root.
            guess: list[Ask] = [(root_id, ROOT, False), (_OBJECTS_ID, _OBJECTS, False)]
            variables: list[str] = []
        else:
            guess = [(node_id, nid, full) for (node_id, full), nid in layout.browsed.items()]
            self._ids.update(layout.read)
            variables = list(layout.read)
        known, read = await self._ask(guess, variables, limits)
        walk = await self._walk(tree, [(root_id, ROOT, False)], known, limits)
        wanted = [*variables_to_read(tree), _NAMESPACE_ARRAY_ID, _SERVER_ARRAY_ID]
        values = await self._values(wanted, read, limits)
        stated = _uris(values.get(_SERVER_ARRAY_ID))  # index 0 is the server itself
        scan = assemble(
            endpoint,
            tree,
            values,
            truncated=walk.truncated,
            max_nodes=self.options.max_nodes,
            requests=self.requests,
        )
        scan = replace(
            scan,
            namespaces=_uris(values.get(_NAMESPACE_ARRAY_ID)),
            application_uri=stated[0] if stated else None,
        )
        self.cache.keep(
            self.session,
            Layout(
                scan=scan,
                tree=tree,
                browsed=walk.browsed,
                read={node_id: self._ids[node_id] for node_id in wanted},
                values=values,
                repeats=frozenset(walk.repeats),
            ),
        )
        return scan

    async def rescan(self, endpoint: str, affected: Collection[str]) -> ServerScan | None:
        """The last scan with the wire lists of the ``affected`` capabilities (or Wirings
        folders) browsed and read again; None when a full scan is due instead: no last
        scan, a node that is neither, a namespace array that moved, a wire list whose
        nodes other paths reach too, or more nodes than ``max_nodes``."""
        layout = self.cache.layout(self.session)
        if layout is None or layout.scan.truncated or not affected:
            return None
        folders = _wire_folders(layout, affected)
        if folders is None:
            return None
        old = _below(layout.tree, [folder for folder, _ in folders])
        if old & layout.repeats or any(f in layout.repeats for f, _ in folders):
            return None
        limits = await self.limits()
        frontier: list[Ask] = [(f, layout.browsed[(f, full)], full) for f, full in folders]
        guess = [
            (node_id, nid, full)
            for (node_id, full), nid in layout.browsed.items()
            if node_id in old
        ]
        self._ids.update(layout.read)
        self._ids[_NAMESPACE_ARRAY_ID] = _NAMESPACE_ARRAY
        variables = [node_id for node_id in layout.read if node_id in old]
        known, read = await self._ask(
            [*frontier, *guess], [*variables, _NAMESPACE_ARRAY_ID], limits
        )
        if _NAMESPACE_ARRAY_ID not in read:
            read.update(await self.read([_NAMESPACE_ARRAY_ID], limits))
        if _uris(read[_NAMESPACE_ARRAY_ID]) != layout.scan.namespaces:
            return None  # every NodeId may mean another node now
        tree = _without(layout.tree, old, [folder for folder, _ in folders])
        walk = await self._walk(tree, frontier, known, limits)
        if walk.truncated or any(node_id not in walk.added for node_id in walk.repeats):
            return None
        tree = _in_browse_order(tree)
        wanted = [*variables_to_read(tree), _NAMESPACE_ARRAY_ID, _SERVER_ARRAY_ID]
        added = set(walk.added)
        kept = {k: v for k, v in layout.values.items() if k not in old and k not in added}
        values = await self._values(wanted, {**kept, **read}, limits)
        scan = assemble(
            endpoint,
            tree,
            values,
            truncated=False,
            max_nodes=self.options.max_nodes,
            requests=self.requests,
        )
        scan = replace(
            scan, namespaces=layout.scan.namespaces, application_uri=layout.scan.application_uri
        )
        browsed = {k: v for k, v in layout.browsed.items() if k[0] not in old}
        browsed.update(walk.browsed)
        self.cache.keep(
            self.session,
            Layout(
                scan=scan,
                tree=tree,
                browsed=browsed,
                read={node_id: self._ids[node_id] for node_id in wanted},
                values=values,
                repeats=layout.repeats | walk.repeats,
            ),
        )
        return scan


_NAMESPACE_ARRAY_ID = str(_NAMESPACE_ARRAY.to_string())
_SERVER_ARRAY_ID = str(_SERVER_ARRAY.to_string())
_OBJECTS_ID = str(_OBJECTS.to_string())


@dataclass(slots=True)
class _Walk:
    """What one walk recorded."""

    browsed: dict[tuple[str, bool], ua.NodeId] = field(default_factory=dict)
    added: list[str] = field(default_factory=list)
    repeats: set[str] = field(default_factory=set)
    truncated: bool = False


def _wire_folders(layout: Layout, affected: Collection[str]) -> list[tuple[str, bool]] | None:
    """The folders that list the wires of the ``affected`` nodes (a capability, or a native
    capability's Wirings folder), each as it was browsed; None if one names neither."""
    tree = layout.tree
    by_node: dict[str, str | None] = {}
    for capability in layout.scan.capabilities:
        if capability.dialect is Dialect.NATIVE:
            folder = tree.child(capability.node_id, Native.WIRINGS)
        else:
            folder = tree.child(capability.actor_node_id, Prototype.WIRING_INFO)
        by_node[capability.node_id] = folder.node_id if folder is not None else None
        if folder is not None and capability.dialect is Dialect.NATIVE:
            by_node[folder.node_id] = folder.node_id
    folders: dict[str, bool] = {}
    for node_id in affected:
        folder_id = by_node.get(node_id)
        if folder_id is None:
            return None
        browsed = [full for full in (False, True) if (folder_id, full) in layout.browsed]
        if len(browsed) != 1:
            return None
        folders[folder_id] = browsed[0]
    return list(folders.items())


def _below(tree: BrowsedTree, roots: Iterable[str]) -> set[str]:
    """Every node recorded below ``roots`` (not the roots themselves)."""
    found: set[str] = set()
    stack = [kid for root in roots for kid in tree.children.get(root, ())]
    while stack:
        node_id = stack.pop()
        if node_id not in found:
            found.add(node_id)
            stack.extend(tree.children.get(node_id, ()))
    return found


def _without(tree: BrowsedTree, removed: Collection[str], emptied: Iterable[str]) -> BrowsedTree:
    """A copy of ``tree`` without the ``removed`` nodes, the ``emptied`` ones childless."""
    copy = BrowsedTree(
        nodes={k: v for k, v in tree.nodes.items() if k not in removed},
        children={k: list(v) for k, v in tree.children.items() if k not in removed},
    )
    for node_id in emptied:
        copy.children.pop(node_id, None)
    return copy


def _in_browse_order(tree: BrowsedTree) -> BrowsedTree:
    """``tree`` recorded in the order a level-by-level browse reaches its nodes."""
    ordered = BrowsedTree()
    roots = [node for node in tree.nodes.values() if node.parent is None]
    for root in roots:
        ordered.add(root)
    queue = [root.node_id for root in roots]
    for node_id in queue:  # grows while it is read: breadth first
        for kid in tree.children.get(node_id, ()):
            ordered.add(tree.nodes[kid])
            queue.append(kid)
    return ordered
