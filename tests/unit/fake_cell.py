"""A cell without sockets for the controller's tests: a world of capabilities and wires.

``FakeWorld`` is both the reconciler's Observer (it renders itself as a discovered
``Cell``) and its Effector (it applies SetWiring/ClearWiring to itself, or fails as told).
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from wired.contract import Dialect
from wired.model.cell import Actor, Capability, Cell, ListedWire, Server, Summary, WiringEndpoint
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.plan import Action, Op
from wired.opcua.actuator import CallOutcome

if TYPE_CHECKING:
    from wired.controller.workers import Controller

SYNC = "urn:test:sync"


def endpoint(server: str) -> str:
    return f"opc.tcp://{server}:4840"


@dataclass
class FakeCapability:
    id: str
    provided: bool
    max_wirings: int | None = None
    type: str = SYNC
    wires: list[tuple[str, str, str]] = field(default_factory=list)
    """(remote capability id, remote endpoint, remote node id)"""

    @property
    def node_id(self) -> str:
        return f"ns=2;s=capability/{self.id}"


@dataclass
class FakeServer:
    name: str
    capabilities: dict[str, FakeCapability]
    rewirable: bool = True
    up: bool = True


@dataclass
class FakeWorld:
    servers: dict[str, FakeServer]
    fail: dict[str, str] = field(default_factory=dict)
    """capability ref text -> status name its next calls answer"""
    calls: list[Action] = field(default_factory=list)
    observations: int = 0

    # ----------------------------------------------------------------- Observer

    def scanned(self) -> dict[str, int]:
        return {name: 1 for name, s in self.servers.items() if s.up}

    async def observe(self, desired: Desired) -> Cell:
        self.observations += 1
        servers = []
        for name in desired.endpoints:
            fake = self.servers.get(name)
            if fake is None or not fake.up:
                servers.append(Server(endpoint=endpoint(name), reachable=False, error="down"))
                continue
            capabilities = [
                Capability(
                    id=c.id,
                    type=c.type,
                    provided=c.provided,
                    max_wirings=c.max_wirings,
                    dialect=Dialect.NATIVE,
                    node_id=c.node_id,
                    browse_path=f"/Objects/{name}/Capabilities/{c.id}",
                    wires=tuple(
                        ListedWire(
                            remote_capability_id=rid,
                            remote_endpoint=rep,
                            remote_node_id=rnid,
                            node_id=f"{c.node_id}/Wirings/{i}",
                            browse_path=f"/Objects/{name}/Capabilities/{c.id}/Wirings/{i}",
                        )
                        for i, (rid, rep, rnid) in enumerate(c.wires, start=1)
                    ),
                    lists_wires=fake.rewirable,
                )
                for c in fake.capabilities.values()
            ]
            wiring = None
            if fake.rewirable:
                capabilities.append(
                    Capability(
                        id="Wiring",
                        type="urn:wired:capability:wiring:1",
                        provided=True,
                        dialect=Dialect.NATIVE,
                        node_id="ns=2;s=capability/Wiring",
                        browse_path=f"/Objects/{name}/Capabilities/Wiring",
                    )
                )
                wiring = WiringEndpoint(
                    capability_id="Wiring", methods=("ClearWiring", "SetWiring")
                )
            actor = Actor(
                node_id=f"ns=2;s={name}",
                browse_path=f"/Objects/{name}",
                display_name=name,
                capabilities=tuple(capabilities),
                wiring=wiring,
            )
            servers.append(Server(endpoint=endpoint(name), reachable=True, actors=(actor,)))
        summary = Summary(
            servers=len(servers), reachable=0, actors=0, capabilities=0, wires=0, findings=0
        )
        return Cell(servers=tuple(servers), summary=summary)

    # ----------------------------------------------------------------- Effector

    async def execute(self, action: Action) -> CallOutcome:
        self.calls.append(action)
        method = str(action.op)
        status = self.fail.get(str(action.target))
        if status is not None:
            return CallOutcome(False, method, status, "told to fail")
        server = self.servers[action.target.server]
        if not server.up:
            return CallOutcome(False, method, "ServerUnreachable", "down")
        capability = server.capabilities[action.target.capability]
        remote = action.remote
        if action.op is Op.SET and remote is not None:
            row = (remote.capability_id, remote.endpoint, remote.node_id)
            if capability.provided:
                capability.wires = [w for w in capability.wires if w[1:] != row[1:]] + [row]
            else:
                capability.wires = [row]
        elif remote is None:
            capability.wires = []
        else:
            capability.wires = [
                w for w in capability.wires if w[1:] != (remote.endpoint, remote.node_id)
            ]
        return CallOutcome(True, method, "Good")

    # ----------------------------------------------------------------- helpers

    def wire(self, consumer: str, provider: str) -> None:
        """Wire behind everyone's back, as a person with a client would."""
        c, p = Ref.parse(consumer), Ref.parse(provider)
        target = self.servers[p.server].capabilities[p.capability]
        self.servers[c.server].capabilities[c.capability].wires = [
            (p.capability, endpoint(p.server), target.node_id)
        ]

    def wired_to(self, consumer: str) -> list[str]:
        c = Ref.parse(consumer)
        return [
            f"{rep.split('//')[1].split(':')[0]}/{rid}"
            for rid, rep, _ in self.servers[c.server].capabilities[c.capability].wires
        ]


def lab(*, plotters: int = 2) -> FakeWorld:
    """A turntable with NORTH/SOUTH clients and exclusive plotters."""
    servers = {
        "t1": FakeServer(
            "t1",
            {
                side: FakeCapability(side, provided=False)
                for side in ("NORTH_CLIENT", "SOUTH_CLIENT")
            },
        )
    }
    for i in range(1, plotters + 1):
        servers[f"p{i}"] = FakeServer(
            f"p{i}",
            {"SyncServer": FakeCapability("SyncServer", provided=True, max_wirings=1)},
            rewirable=False,
        )
    return FakeWorld(servers)


def desired_of(world: FakeWorld, *pairs: tuple[str, str], prune: bool = True) -> Desired:
    return Desired(
        endpoints={name: endpoint(name) for name in world.servers},
        wires=tuple(DesiredWire(Ref.parse(c), Ref.parse(p)) for c, p in pairs),
        prune=prune,
    )


def swapped_turntables(count: int) -> tuple[FakeWorld, list[tuple[str, str]]]:
    """``count`` turntables, each wired NORTH to its plotter a and SOUTH to its plotter b
    (exclusive), and the spec's wires that swap every pair."""
    servers: dict[str, FakeServer] = {}
    pairs: list[tuple[str, str]] = []
    for t in range(count):
        servers[f"t{t}"] = FakeServer(
            f"t{t}",
            {s: FakeCapability(s, provided=False) for s in ("NORTH_CLIENT", "SOUTH_CLIENT")},
        )
        for side in ("a", "b"):
            servers[f"p{t}{side}"] = FakeServer(
                f"p{t}{side}",
                {"SyncServer": FakeCapability("SyncServer", provided=True, max_wirings=1)},
                rewirable=False,
            )
    world = FakeWorld(servers)
    for t in range(count):
        world.wire(f"t{t}/NORTH_CLIENT", f"p{t}a/SyncServer")
        world.wire(f"t{t}/SOUTH_CLIENT", f"p{t}b/SyncServer")
        pairs += [
            (f"t{t}/NORTH_CLIENT", f"p{t}b/SyncServer"),
            (f"t{t}/SOUTH_CLIENT", f"p{t}a/SyncServer"),
        ]
    return world, pairs


class FakeInformer:
    """The fake world as the keyed controller's informer and effector: every server is
    reported at start and at each resync; after a call, its server is reported again."""

    def __init__(self, world: FakeWorld) -> None:
        self.world = world
        self.controller: Controller | None = None
        self._wake = asyncio.Event()
        self._stop = asyncio.Event()

    async def report(self, desired: Desired, *names: str) -> None:
        """Tell the controller what the named servers (all when none) hold now."""
        assert self.controller is not None
        cell = await self.world.observe(desired)
        for name, server in zip(desired.endpoints, cell.servers, strict=True):
            if not names or name in names:
                self.controller.server_changed(name, server)

    async def execute(self, action: Action) -> CallOutcome:
        outcome = await self.world.execute(action)
        assert self.controller is not None
        assert self.controller.cache.desired is not None
        await self.report(self.controller.cache.desired, action.target.server)
        return outcome

    def invalidate(self, *, every: bool = False) -> None:
        self._wake.set()

    async def run(self) -> None:
        self._wake.set()
        while not self._stop.is_set():
            await self._wake.wait()
            self._wake.clear()
            if self.controller is not None and self.controller.cache.desired is not None:
                await self.report(self.controller.cache.desired)

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
