"""The daemon's cache of the cell: a server is browsed again only when it is dirty."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from wired.model.desired import Desired
from wired.model.scan import ServerScan
from wired.opcua.on_demand import OnDemandInformer


class Client:
    def __init__(self) -> None:
        self.uaclient = object()


class Pool:
    """Sessions without sockets: every server connected unless told otherwise."""

    def __init__(self) -> None:
        self.clients: dict[str, Client] = {}
        self.down: set[str] = set()

    def set_servers(self, endpoints: Mapping[str, str]) -> list[str]:
        for name in endpoints:
            self.clients.setdefault(name, Client())
        return []

    async def connect_all(self) -> None:
        pass

    def client(self, name: str) -> Client | None:
        return None if name in self.down else self.clients.get(name)

    def error(self, name: str) -> str | None:
        return "down" if name in self.down else None

    def lost(self, name: str, reason: str) -> None:
        self.down.add(name)


class Discoverer:
    """Records which endpoints each pass browsed."""

    def __init__(self) -> None:
        self.browsed: list[list[str]] = []

    async def scan_all(
        self, endpoints: Sequence[str], *, sessions: Mapping[str, Any] | None = None
    ) -> list[ServerScan]:
        self.browsed.append(sorted(endpoints))
        return [ServerScan(endpoint=e, requests=3) for e in endpoints]


DESIRED = Desired(endpoints={n: f"opc.tcp://{n}:4840" for n in ("a", "b", "c")})


def informer() -> tuple[OnDemandInformer, Pool, Discoverer]:
    pool, discoverer = Pool(), Discoverer()
    return OnDemandInformer(pool=pool, discoverer=discoverer, actuator=None), pool, discoverer  # type: ignore[arg-type]


async def test_only_dirty_servers_are_browsed_again() -> None:
    """First pass browses all; then nothing until an event marks one server, then only it;
    the resync (invalidate) browses all again."""
    cache, _, found = informer()
    await cache.observe(DESIRED)
    assert found.browsed[-1] == sorted(DESIRED.endpoints.values())
    await cache.observe(DESIRED)
    assert found.browsed[-1] == []
    cache.changed("b")
    cell = await cache.observe(DESIRED)
    assert found.browsed[-1] == ["opc.tcp://b:4840"]
    assert cache.scanned() == {"b": 3}
    assert [s.reachable for s in cell.servers] == [True, True, True]
    cache.invalidate()
    await cache.observe(DESIRED)
    assert len(found.browsed[-1]) == 3


async def test_a_reconnected_server_is_browsed_and_a_down_one_is_not() -> None:
    """A server without a session is reported down without a browse; when its session is
    back (a new client) it is browsed at once."""
    cache, pool, found = informer()
    await cache.observe(DESIRED)
    pool.down.add("c")
    cell = await cache.observe(DESIRED)
    assert found.browsed[-1] == []
    assert [s.reachable for s in cell.servers] == [True, True, False]
    pool.down.discard("c")
    pool.clients["c"] = Client()
    await cache.observe(DESIRED)
    assert found.browsed[-1] == ["opc.tcp://c:4840"]


async def test_a_server_moved_in_the_spec_is_browsed_at_its_new_endpoint() -> None:
    """A spec edit that gives a server a new endpoint browses that server only."""
    cache, _, found = informer()
    await cache.observe(DESIRED)
    moved = Desired(endpoints={**DESIRED.endpoints, "a": "opc.tcp://a2:4840"})
    await cache.observe(moved)
    assert found.browsed[-1] == ["opc.tcp://a2:4840"]
