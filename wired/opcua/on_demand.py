"""The cell over OPC UA, scanned when a pass asks (``wired apply``): sessions, discovery and
the actuator together. The daemon's ``Informer`` scans in the background instead.

It is the real ``Observer`` and ``Effector`` of the reconciler: discovery runs over the
pool's kept sessions (and never contacts a server the spec does not list), only for the
servers that changed; actions run on the session of their target's server, and a server
whose scan or call failed for a transport reason loses its session, to be reconnected
with backoff.
"""

from __future__ import annotations

from collections.abc import Mapping

from wired.model.addressing import normalise_endpoint
from wired.model.cell import Cell, Server, scanned_cell
from wired.model.desired import Desired
from wired.model.interpret import interpret
from wired.model.location import is_placeholder
from wired.model.plan import Action
from wired.opcua.actuator import Actuator, CallOutcome
from wired.opcua.discovery import Discoverer
from wired.opcua.pool import SessionPool
from wired.opcua.session import Session


class OnDemandInformer:
    """Observer and Effector over one session pool, with a cache of each server's last scan.

    The cache is the informer of the controller: a server is browsed again only when it
    is dirty, i.e. it announced a model change (its event, through the pool), its session
    was (re)made, a call of ours changed it, or the periodic resync (``invalidate``) asks.
    A repair after one server's event costs one server's scan, not the cell's.
    """

    def __init__(self, *, pool: SessionPool, discoverer: Discoverer, actuator: Actuator) -> None:
        self.pool = pool
        self.discoverer = discoverer
        self.actuator = actuator
        self._names: dict[str, str] = {}
        self._servers: dict[str, Server] = {}
        """The last interpretation of each server's scan, by spec name."""
        self._dirty: set[str] = set()
        self._connects: dict[str, int] = {}
        self._last: dict[str, int] = {}
        self.unplaced: Mapping[str, str] = {}
        """Why each server placed nowhere by the discovery servers is (never connected)."""

    def changed(self, name: str) -> None:
        """``name`` announced a change (or lost its session): scan it on the next pass."""
        self._dirty.add(name)

    def invalidate(self) -> None:
        """Scan every server on the next pass (the periodic resync: the safety net)."""
        self._dirty.update(self._names.values())

    async def observe(self, desired: Desired) -> Cell:
        """Connect what can be connected, then scan the dirty servers; the rest is cached."""
        placed = {n: e for n, e in desired.endpoints.items() if not is_placeholder(e)}
        self.pool.set_servers(placed)
        names = {endpoint: name for name, endpoint in desired.endpoints.items()}
        if names != self._names:
            gone = set(self._servers) - set(desired.endpoints)
            for name in gone:
                self._servers.pop(name, None)
            moved = {n for n, e in desired.endpoints.items() if self._names.get(e) != n}
            self._dirty.update(moved)
            self._names = names
        await self.pool.connect_all()
        sessions: dict[str, Session] = {}
        wanted: dict[str, str] = {}
        for name, endpoint in desired.endpoints.items():
            if name not in placed:
                cause = self.unplaced.get(name, "the discovery servers place it nowhere")
                self._servers[name] = Server(endpoint=endpoint, reachable=False, error=cause)
                continue
            client = self.pool.client(name)
            if client is None:
                # Not contacted in this pass: the pool paces reconnects (backoff, jitter).
                reason = self.pool.error(name) or "not connected yet"
                self._servers[name] = Server(endpoint=endpoint, reachable=False, error=reason)
                continue
            fresh = self._connects.get(name) != id(client)
            cached = self._servers.get(name)
            if fresh or name in self._dirty or cached is None or not cached.reachable:
                sessions[endpoint] = client.uaclient
                wanted[endpoint] = name
                self._connects[name] = id(client)
        self._dirty -= set(wanted.values())
        scans = await self.discoverer.scan_all(list(sessions), sessions=sessions)
        self._last = {}
        for scan in scans:
            name = wanted[normalise_endpoint(scan.endpoint)]
            self._last[name] = scan.requests
            server = interpret(scan).server
            self._servers[name] = server
            if not server.reachable and self.pool.client(name) is not None:
                self.pool.lost(name, server.error or "discovery failed")
        servers = tuple(self._servers[name] for name in desired.endpoints)
        return scanned_cell(servers)

    def scanned(self) -> Mapping[str, int]:
        """The servers the last ``observe`` browsed, with the requests each cost."""
        return self._last

    async def execute(self, action: Action) -> CallOutcome:
        """Run ``action`` on its server's session; the server is scanned again afterwards."""
        client = self.pool.client(action.target.server)
        method = self.actuator.method_name(action)
        if client is None:
            reason = self.pool.error(action.target.server) or "no session"
            return CallOutcome(False, method, "ServerUnreachable", reason)
        outcome = await self.actuator.execute(client, action)
        self._dirty.add(action.target.server)
        if outcome.status in {"Timeout", "ConnectionLost"}:
            self.actuator.forget(client)
            self.pool.lost(action.target.server, outcome.message)
        return outcome

    def next_attempt(self) -> float | None:
        """When a server without a session is due for another connection attempt."""
        return self.pool.next_attempt()

    async def close(self) -> None:
        """Close every session."""
        await self.pool.close()
