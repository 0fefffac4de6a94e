"""The conformance kit's client: one session to a server under test, as the kit needs it.

It scans the server with discovery's own browser (so the kit sees what wired sees), calls
a wiring method by browse name and returns the whole answer (status, input argument
results, text outputs), reads the browse name and node class of a few nodes (the members
a capability's ImplementedBy names), and keeps a subscription to the Server object's
GeneralModelChangeEvents, remembering which nodes each event named and when it came.
After an operator restarted the server, ``reopen`` waits for it and connects again.
Nothing here judges anything: ``wired.conformance`` does.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Sequence
from dataclasses import dataclass
from typing import Any

from asyncua import Client, ua

from wired.model.scan import ServerScan
from wired.opcua.browser import LimitsCache, ServerBrowser
from wired.opcua.errors import status_name
from wired.opcua.session import SESSION_TIMEOUT_MS, configure
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions

PUBLISHING_INTERVAL_MS = 50
"""Short, so that an event arrives ~26 ms after the change and the run stays fast."""


@dataclass(frozen=True, slots=True)
class CallAnswer:
    """What one method call came back with."""

    status: str
    """``Good``, a Bad status name, or ``NoMethod`` when the object has no such method."""
    input_results: tuple[str, ...] = ()
    outputs: tuple[str | None, ...] = ()
    """The output arguments; a non-String output is None."""

    @property
    def text(self) -> str | None:
        """The first output if it is a String (the prototype's answer), else None."""
        return self.outputs[0] if self.outputs else None


@dataclass(frozen=True, slots=True)
class SeenEvent:
    """One GeneralModelChangeEvent: when it arrived (loop time) and the nodes it named."""

    at: float
    affected: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Child:
    """A node reached by a forward hierarchical reference."""

    browse_name: str
    node_id: str
    node_class: str


@dataclass(frozen=True, slots=True)
class NodeFacts:
    """A node's browse name and node class, or why they could not be read."""

    browse_name: str | None
    node_class: str | None


class ConformanceProbe:
    """A connected client to one server under test; build it with ``probe``."""

    def __init__(
        self,
        endpoint: str,
        *,
        settings: ConnectionSettings,
        options: DiscoveryOptions,
        events: bool = True,
    ) -> None:
        self.endpoint = endpoint
        self.want_events = events
        self.settings = settings
        self.options = options
        self.events: list[SeenEvent] = []
        self.subscribed = False
        self._client: Client | None = None
        self._arrived = asyncio.Event()
        self._limits = LimitsCache()
        self._methods: dict[tuple[str, str], ua.NodeId | None] = {}

    @property
    def client(self) -> Client:
        if self._client is None:
            raise ConnectionError(f"not connected to {self.endpoint}")
        return self._client

    async def connect(self) -> None:
        """Open the session and the event subscription (an unsubscribable server: no events)."""
        client = Client(self.endpoint, timeout=self.options.timeout)
        client.session_timeout = SESSION_TIMEOUT_MS
        await configure(client, self.settings)
        async with asyncio.timeout(self.options.timeout):
            await client.connect()
        self._client = client
        self._methods.clear()
        if not self.want_events:
            return
        try:
            async with asyncio.timeout(self.options.timeout):
                await self._subscribe(client)
            self.subscribed = True
        except Exception:  # a server without events is judged by the event case, not here
            self.subscribed = False

    async def close(self) -> None:
        """Close the session, bounded; a server that vanished must not hang the kit."""
        client, self._client = self._client, None
        if client is None:
            return
        try:
            async with asyncio.timeout(1.0):
                await client.disconnect()
        except Exception:  # the kit is done with it either way
            client.disconnect_socket()

    async def reopen(self, *, within: float) -> bool:
        """Reconnect after a restart, trying for ``within`` seconds; whether it worked."""
        await self.close()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + within
        while loop.time() < deadline:
            try:
                await self.connect()
                return True
            except Exception:  # still restarting
                await asyncio.sleep(0.2)
        return False

    async def _subscribe(self, client: Client) -> None:
        probe = self

        class Handler:
            def event_notification(self, event: Any) -> None:
                probe._seen(event)

            def status_change_notification(self, status: Any) -> None:
                """A broken subscription shows as missing events."""

        subscription = await client.create_subscription(PUBLISHING_INTERVAL_MS, Handler())
        await subscription.subscribe_events(
            client.nodes.server, ua.NodeId(ua.ObjectIds.GeneralModelChangeEventType)
        )

    def _seen(self, event: Any) -> None:
        affected: list[str] = []
        for change in getattr(event, "Changes", None) or []:
            node = getattr(change, "Affected", None)
            if isinstance(node, ua.NodeId):
                affected.append(str(node.to_string()))
        self.events.append(SeenEvent(asyncio.get_running_loop().time(), tuple(affected)))
        self._arrived.set()

    async def wait_event(self, node_id: str, *, since: float, within: float) -> SeenEvent | None:
        """The first event since ``since`` naming ``node_id``, waiting up to ``within`` s."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + within
        while True:
            for event in self.events:
                if event.at >= since and node_id in event.affected:
                    return event
            remaining = deadline - loop.time()
            if remaining <= 0:
                return None
            self._arrived.clear()
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(remaining):
                    await self._arrived.wait()

    def now(self) -> float:
        """The event loop's clock, as ``SeenEvent.at`` uses it."""
        return asyncio.get_running_loop().time()

    async def scan(self) -> ServerScan:
        """The server as discovery sees it, through this session."""
        browser = ServerBrowser(self.client.uaclient, options=self.options, limits=self._limits)
        async with asyncio.timeout(self.options.timeout):
            return await browser.scan(self.endpoint)

    async def children(self, node_ids: Sequence[str]) -> list[list[Child]]:
        """The hierarchical children of each node, in one Browse (BrowseNext as needed)."""
        if not node_ids:
            return []
        browser = ServerBrowser(self.client.uaclient, options=self.options, limits=self._limits)
        nodes = [(ua.NodeId.from_string(n), True) for n in node_ids]
        async with asyncio.timeout(self.options.timeout):
            answers = await browser.browse(nodes, await browser.limits())
        return [
            [
                Child(
                    browse_name=str(r.browse_name or ""),
                    node_id=str(r.target().to_string()),
                    node_class=ua.NodeClass(r.node_class).name,
                )
                for r in references
            ]
            for references in answers
        ]

    async def texts(self, node_ids: Sequence[str]) -> list[str | None]:
        """The value of each variable if it is a String (an empty one for Null), else None."""
        if not node_ids:
            return []
        params = ua.ReadParameters()
        params.TimestampsToReturn = ua.TimestampsToReturn.Neither
        items = []
        for text in node_ids:
            item = ua.ReadValueId()
            item.NodeId = ua.NodeId.from_string(text)
            item.AttributeId = ua.AttributeIds.Value
            items.append(item)
        params.NodesToRead = items
        async with asyncio.timeout(self.options.timeout):
            answers = await self.client.uaclient.read(params)
        found: list[str | None] = []
        for data in answers:
            value = data.Value.Value if data.Value is not None else None
            good = data.StatusCode is None or data.StatusCode.is_good()
            found.append(
                ("" if value is None else value) if good and isinstance(value, str | None) else None
            )
        return found

    async def describe(self, node_ids: Sequence[str]) -> dict[str, NodeFacts]:
        """Browse name and node class of each node, in one Read."""
        params = ua.ReadParameters()
        params.TimestampsToReturn = ua.TimestampsToReturn.Neither
        items = []
        for text in node_ids:
            for attribute in (ua.AttributeIds.BrowseName, ua.AttributeIds.NodeClass):
                item = ua.ReadValueId()
                item.NodeId = ua.NodeId.from_string(text)
                item.AttributeId = attribute
                items.append(item)
        params.NodesToRead = items
        async with asyncio.timeout(self.options.timeout):
            answers = await self.client.uaclient.read(params) if items else []
        facts = {}
        for index, text in enumerate(node_ids):
            name, node_class = answers[2 * index], answers[2 * index + 1]
            facts[text] = NodeFacts(
                browse_name=_good(name, lambda v: str(v.Name)),
                node_class=_good(node_class, lambda v: ua.NodeClass(v).name),
            )
        return facts

    async def call(self, object_node_id: str, method: str, args: Sequence[str]) -> CallAnswer:
        """Call the method named ``method`` under ``object_node_id`` with String arguments."""
        async with asyncio.timeout(self.options.timeout):
            method_id = await self._method_id(object_node_id, method)
            if method_id is None:
                return CallAnswer("NoMethod")
            request = ua.CallMethodRequest()
            request.ObjectId = ua.NodeId.from_string(object_node_id)
            request.MethodId = method_id
            request.InputArguments = [ua.Variant(a, ua.VariantType.String) for a in args]
            try:
                [result] = await self.client.uaclient.call([request])
            except ua.UaStatusCodeError as exc:
                return CallAnswer(status_name(exc))
        status = ua.StatusCode(result.StatusCode.value)
        return CallAnswer(
            status=_name(status),
            input_results=tuple(_name(code) for code in result.InputArgumentResults or []),
            outputs=tuple(
                out.Value if isinstance(out.Value, str) else None
                for out in result.OutputArguments or []
            ),
        )

    async def _method_id(self, object_node_id: str, method: str) -> ua.NodeId | None:
        key = (object_node_id, method)
        if key not in self._methods:
            node = self.client.get_node(object_node_id)
            found = None
            for child in await node.get_children_descriptions(refs=ua.ObjectIds.HasComponent):
                if child.BrowseName.Name == method and child.NodeClass == ua.NodeClass.Method:
                    found = child.NodeId
                    break
            self._methods[key] = found
        return self._methods[key]


@contextlib.asynccontextmanager
async def probe(
    endpoint: str,
    *,
    settings: ConnectionSettings,
    options: DiscoveryOptions,
    events: bool = True,
) -> AsyncIterator[ConformanceProbe]:
    """A connected probe of ``endpoint`` (subscribed to its events), closed on exit."""
    opened = ConformanceProbe(endpoint, settings=settings, options=options, events=events)
    await opened.connect()
    try:
        yield opened
    finally:
        await opened.close()


def _name(status: ua.StatusCode) -> str:
    try:
        return str(status.name)
    except Exception:  # a code asyncua does not know
        return f"0x{int(status.value):08X}"


def _good(data: ua.DataValue, convert: Any) -> str | None:
    if data.StatusCode is not None and not data.StatusCode.is_good():
        return None
    try:
        return str(convert(data.Value.Value))
    except Exception:  # a strange answer reads as unknown
        return None
