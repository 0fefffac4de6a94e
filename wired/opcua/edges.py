"""The daemon's OPC UA edges in one object: sessions, discovery and the actuator together.

It is the real ``Observer`` and ``Effector`` of the reconciler: discovery runs over the
pool's kept sessions (and never contacts a server the spec does not list), actions run
on the session of their target's server, and a server whose scan or call failed for a
transport reason loses its session, to be reconnected with backoff.
"""

from __future__ import annotations

from wired.model import ServerScan, analyse
from wired.model.addressing import normalise_endpoint
from wired.model.cell import Cell
from wired.model.desired import Desired
from wired.model.plan import Action
from wired.opcua.actuator import Actuator, Outcome
from wired.opcua.discovery import Discoverer
from wired.opcua.pool import SessionPool
from wired.opcua.session import Session


class OpcuaEdges:
    """Observer and Effector over one session pool."""

    def __init__(self, *, pool: SessionPool, discoverer: Discoverer, actuator: Actuator) -> None:
        self.pool = pool
        self.discoverer = discoverer
        self.actuator = actuator
        self._names: dict[str, str] = {}

    async def observe(self, desired: Desired) -> Cell:
        """Connect what can be connected, then discover every listed server."""
        self.pool.set_servers(dict(desired.endpoints))
        self._names = {endpoint: name for name, endpoint in desired.endpoints.items()}
        await self.pool.connect_all()
        sessions: dict[str, Session] = {}
        down: list[ServerScan] = []
        for name, endpoint in desired.endpoints.items():
            client = self.pool.client(name)
            if client is not None:
                sessions[endpoint] = client.uaclient
            else:
                # Not contacted in this pass: the pool paces reconnects (backoff, jitter).
                reason = self.pool.error(name) or "not connected yet"
                down.append(ServerScan(endpoint=endpoint, error=reason))
        scans = await self.discoverer.scan_all(list(sessions), sessions=sessions)
        cell = analyse([*scans, *down])
        for server in cell.servers:
            owner = self._names.get(normalise_endpoint(server.endpoint))
            if owner is not None and not server.reachable and self.pool.client(owner) is not None:
                self.pool.lost(owner, server.error or "discovery failed")
        return cell

    async def execute(self, action: Action) -> Outcome:
        """Run ``action`` on its server's session."""
        client = self.pool.client(action.target.server)
        method = self.actuator.method_name(action)
        if client is None:
            reason = self.pool.error(action.target.server) or "no session"
            return Outcome(False, method, "ServerUnreachable", reason)
        outcome = await self.actuator.execute(client, action)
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
