"""Benchmark: wired's discovery against a naive recursive walk, on cells of SDK-built servers.

    .venv/bin/python bench/discovery.py                 # cells of 8 and 200 servers
    .venv/bin/python bench/discovery.py --servers 8 --naive-full 2

The servers run in worker processes (``--workers``), so the one client in this process
is what is measured. Each server is shaped like a cell machine: vendor modules with
variables to browse through, an actor with four capabilities and a Wiring endpoint, a
child actor, and wires to its neighbour. Three clients read the same cell:

* wired: ``Discoverer.discover`` (level-by-level Browse, one batched Read);
* naive-pruned: recursive ``get_children()`` from the RootFolder, skipping the same
  standard subtrees (Server, Types, Views), a ``read_browse_name()`` per node and a
  ``read_value()`` per capability and wire property;
* naive-full: the same walk through the whole standard address space, as the prototype
  does; it costs seconds per server, so it runs on a sample of ``--naive-full`` servers.

Requests are counted per client by an asyncua Observer (every service request,
including CreateSession, ActivateSession and CloseSession; Hello and OpenSecureChannel do
not pass through it), bytes by wrapping the client's socket protocol. This is a
benchmark, not a test: it asserts nothing.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing
import platform
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from asyncua import Client, Node, ua
from asyncua.client.ua_client import UASocketProtocol
from asyncua.observer import Observer

from wired.actor import ActorHost, Wire, endpoint_url, new_server, stop_server
from wired.contract import Native
from wired.opcua import Discoverer, DiscoveryOptions
from wired.opcua.settings import STANDARD_SKIPPED

MODULES, VARIABLES, DIAGNOSTICS = 12, 6, 3
FEED, SYNC = "urn:bench:feed:1", "urn:bench:sync:1"
CONCURRENCY = 32


# ---------------------------------------------------------------------- the servers


async def _vendor_nodes(server: Any, parent: ua.NodeId, ns: int, prefix: str) -> None:
    """Vendor modules with variables and a diagnostics object, in one AddNodes call."""
    items: list[ua.AddNodesItem] = []

    def add(node_id: str, name: str, under: ua.NodeId, variable: bool) -> ua.NodeId:
        item = ua.AddNodesItem()
        item.RequestedNewNodeId = ua.NodeId(node_id, ns)
        item.BrowseName = ua.QualifiedName(name, ns)
        item.ParentNodeId = under
        if variable:
            item.NodeClass = ua.NodeClass.Variable
            item.ReferenceTypeId = ua.NodeId(ua.ObjectIds.HasComponent)
            item.TypeDefinition = ua.NodeId(ua.ObjectIds.BaseDataVariableType)
            attributes: Any = ua.VariableAttributes()
            attributes.Value = ua.Variant(0.0, ua.VariantType.Double)
            attributes.DataType = ua.NodeId(ua.ObjectIds.Double)
        else:
            item.NodeClass = ua.NodeClass.Object
            item.ReferenceTypeId = ua.NodeId(ua.ObjectIds.Organizes)
            item.TypeDefinition = ua.NodeId(ua.ObjectIds.BaseObjectType)
            attributes = ua.ObjectAttributes()
        attributes.DisplayName = ua.LocalizedText(name)
        item.NodeAttributes = attributes
        items.append(item)
        return item.RequestedNewNodeId

    vendor = add(f"{prefix}/Vendor", "Vendor", parent, False)
    for m in range(MODULES):
        module = add(f"{prefix}/M{m}", f"Module{m}", vendor, False)
        for v in range(VARIABLES):
            add(f"{prefix}/M{m}/V{v}", f"Value{v}", module, True)
        diag = add(f"{prefix}/M{m}/Diag", "Diagnostics", module, False)
        for d in range(DIAGNOSTICS):
            add(f"{prefix}/M{m}/Diag/{d}", f"Counter{d}", diag, True)
    for result in await server.iserver.isession.add_nodes(items):
        result.StatusCode.check()


async def _machine(number: int) -> tuple[Any, ActorHost, dict[str, Any]]:
    server = await new_server(name=f"machine{number}")
    host = await ActorHost.attach(server)
    ns = await server.register_namespace(f"urn:bench:machine{number}")
    machine = await server.nodes.objects.add_object(ns, f"Machine{number}")
    await _vendor_nodes(server, machine.nodeid, ns, f"machine{number}")
    actor = await host.actor(machine)
    caps = {
        "Feed": await actor.require("Feed", FEED),
        "Sync": await actor.require("Sync", SYNC, role="NORTH"),
        "Supply": await actor.provide("Supply", FEED, max_wirings=1),
        "Status": await actor.provide("Status", SYNC),
    }
    await actor.enable_wiring()
    tool = await host.actor(await machine.add_object(ns, "Tool"))
    await tool.provide("ToolChange", "urn:bench:tool:1")
    return server, host, caps


async def _serve(first: int, count: int, pipe: Connection) -> None:
    machines = [await _machine(first + i) for i in range(count)]
    for server, _, _ in machines:
        await server.start()
    urls = [endpoint_url(server) for server, _, _ in machines]
    async with asyncio.TaskGroup() as group:
        for i, (_, host, caps) in enumerate(machines):
            _, next_host, next_caps = machines[(i + 1) % count]
            feed, supply = caps["Feed"], next_caps["Supply"]
            group.create_task(
                host.set_wiring("Feed", Wire("Supply", urls[(i + 1) % count], supply.node_id))
            )
            group.create_task(next_host.set_wiring("Supply", Wire("Feed", urls[i], feed.node_id)))
            group.create_task(
                host.set_wiring(
                    "Sync", Wire("Status", urls[(i + 1) % count], next_caps["Status"].node_id)
                )
            )
    pipe.send(urls)
    await asyncio.get_running_loop().run_in_executor(None, pipe.recv)
    for server, host, _ in machines:
        await host.stop()
        await stop_server(server)


def _worker(first: int, count: int, pipe: Connection) -> None:
    asyncio.run(_serve(first, count, pipe))


# ---------------------------------------------------------------------- counting


class Counting(Observer):  # type: ignore[misc]
    """Counts the service requests of one client by type."""

    def __init__(self) -> None:
        self.requests: Counter[str] = Counter()

    def on_request(self, request_type: str, duration: float, error: BaseException | None) -> None:
        self.requests[request_type] += 1


BYTES = {"sent": 0, "received": 0}
_original_made = UASocketProtocol.connection_made
_original_received = UASocketProtocol.data_received


def _made(self: Any, transport: Any) -> None:
    write = transport.write

    def counted(data: bytes) -> None:
        BYTES["sent"] += len(data)
        write(data)

    transport.write = counted
    _original_made(self, transport)


def _received(self: Any, data: bytes) -> None:
    BYTES["received"] += len(data)
    _original_received(self, data)


UASocketProtocol.connection_made = _made
UASocketProtocol.data_received = _received


async def _client(url: str, counters: list[Counting]) -> Client:
    client = Client(url, timeout=30)
    client.session_timeout = 60_000
    counter = Counting()
    client.uaclient.observer = counter
    counters.append(counter)
    await client.connect()
    return client


# ---------------------------------------------------------------------- the clients


async def run_wired(urls: Sequence[str], counters: list[Counting]) -> int:
    """Connect, discover with wired, disconnect; the number of capabilities found."""
    bound = asyncio.Semaphore(CONCURRENCY)

    async def connect(url: str) -> Client:
        async with bound:
            return await _client(url, counters)

    async with asyncio.TaskGroup() as group:
        tasks = [group.create_task(connect(url)) for url in urls]
    clients = [task.result() for task in tasks]
    discoverer = Discoverer(options=DiscoveryOptions(timeout=60, concurrency=CONCURRENCY))
    sessions = {url: client.uaclient for url, client in zip(urls, clients, strict=True)}
    cell = await discoverer.discover(list(urls), sessions=sessions)
    async with asyncio.TaskGroup() as group:
        for client in clients:
            group.create_task(client.disconnect())
    assert cell.summary.reachable == len(urls), cell.findings[:3]
    return cell.summary.capabilities


async def _naive_walk(client: Client, pruned: bool) -> int:
    """The prototype's way: every node's name, every node's children, every property alone."""
    skipped = {ua.NodeId.from_string(n) for n in STANDARD_SKIPPED} if pruned else set()
    found = 0

    async def walk(node: Node, parent_name: str) -> None:
        nonlocal found
        name = (await node.read_browse_name()).Name
        children = await node.get_children()
        if parent_name in (Native.CAPABILITIES, Native.WIRINGS):
            for child in children:
                if await child.read_node_class() == ua.NodeClass.Variable:
                    await child.read_value()
            found += parent_name == Native.CAPABILITIES
        for child in children:
            if child.nodeid not in skipped:
                await walk(child, name)

    await walk(client.nodes.root, "")
    return found


async def run_naive(urls: Sequence[str], counters: list[Counting], *, pruned: bool) -> int:
    """Connect, walk each server naively (bounded concurrency), disconnect."""
    bound = asyncio.Semaphore(CONCURRENCY)

    async def one(url: str) -> int:
        async with bound:
            client = await _client(url, counters)
            try:
                return await _naive_walk(client, pruned)
            finally:
                await client.disconnect()

    async with asyncio.TaskGroup() as group:
        tasks = [group.create_task(one(url)) for url in urls]
    return sum(task.result() for task in tasks)


@dataclass
class Result:
    """One client's cost on one cell."""

    method: str
    servers: int
    seconds: float
    requests: Counter[str]
    sent: int
    received: int
    capabilities: int

    def row(self) -> str:
        per = self.servers
        total = sum(self.requests.values())
        scan = sum(v for k, v in self.requests.items() if k.startswith(("Browse", "Read")))
        kib = (self.sent + self.received) / per / 1024
        cells = [
            self.method,
            str(self.servers),
            f"{self.seconds:.2f}",
            f"{self.seconds / per * 1000:.1f}",
            f"{total / per:.0f}",
            f"{scan / per:.0f}",
            f"{kib:.0f}",
            str(self.capabilities),
        ]
        return "| " + " | ".join(cells) + " |"


async def measure(method: str, urls: Sequence[str]) -> Result:
    """Run one client over ``urls`` and collect its cost."""
    counters: list[Counting] = []
    BYTES.update(sent=0, received=0)
    started = time.perf_counter()
    if method == "wired":
        found = await run_wired(urls, counters)
    else:
        found = await run_naive(urls, counters, pruned=method == "naive-pruned")
    seconds = time.perf_counter() - started
    total: Counter[str] = Counter()
    for counter in counters:
        total.update(counter.requests)
    return Result(method, len(urls), seconds, total, BYTES["sent"], BYTES["received"], found)


def start_cell(servers: int, workers: int) -> tuple[list[str], list[Any], list[Connection]]:
    """Start ``servers`` machines in ``workers`` processes; their URLs once all are wired."""
    context = multiprocessing.get_context("spawn")
    sizes = [servers // workers + (1 if i < servers % workers else 0) for i in range(workers)]
    processes, pipes, first = [], [], 0
    for size in (s for s in sizes if s):
        mine, theirs = context.Pipe()
        process = context.Process(target=_worker, args=(first, size, theirs), daemon=True)
        process.start()
        processes.append(process)
        pipes.append(mine)
        first += size
    urls = [url for pipe in pipes for url in pipe.recv()]
    return urls, processes, pipes


async def bench_cell(servers: int, workers: int, naive_full: int) -> list[Result]:
    """All three clients on one cell of ``servers`` machines."""
    started = time.perf_counter()
    urls, processes, pipes = await asyncio.to_thread(start_cell, servers, workers)
    print(f"# {servers} servers up and wired in {time.perf_counter() - started:.1f} s", flush=True)
    try:
        results = [await measure("wired", urls), await measure("naive-pruned", urls)]
        if naive_full:
            results.append(await measure("naive-full", urls[:naive_full]))
        results.append(await measure("wired", urls))  # again, warm: the number to quote
        results[-1].method = "wired (2nd run)"
    finally:
        for pipe in pipes:
            pipe.send("stop")
        for process in processes:
            await asyncio.to_thread(process.join, 30)
    return results


def main(argv: Sequence[str] | None = None) -> None:
    """Run the benchmark and print a Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--servers", type=int, nargs="+", default=[8, 200])
    parser.add_argument("--workers", type=int, default=4, help="server processes (at most)")
    parser.add_argument("--naive-full", type=int, default=2, help="servers sampled, 0: none")
    args = parser.parse_args(argv)
    print(
        f"# {platform.processor() or platform.machine()}, {multiprocessing.cpu_count()} cores,"
        f" Python {platform.python_version()}"
    )
    header = (
        "| method | servers | wall s | ms/server | requests/server | browse+read/server"
        " | KiB/server | capabilities found |\n|---|---|---|---|---|---|---|---|"
    )
    for servers in args.servers:
        results = asyncio.run(bench_cell(servers, min(args.workers, servers), args.naive_full))
        print(header)
        for result in results:
            print(result.row())
        print(flush=True)


if __name__ == "__main__":
    main()
