"""The cell as the controller last saw it: one entry per server, and the keys of its work.

The informer hands each server's new state to ``update``; the workers read the wiring
(``actual``) and the components (``index``, the keys of ``wired.model.keys``) from a
*snapshot*, derived from the servers by ``refresh``. A refresh costs the cell (the wiring
and the components are derived whole), so it is made once per burst of changes by the
controller's keying step, never by a worker: at plant scale a thousand scans landing one
after another cost a few refreshes, not a thousand. Between refreshes the workers plan on
the snapshot, as any controller plans on its informer's cache; a change that landed since
queues its keys again at the next refresh. Calls of ours that succeeded are assumed at
once (``assume``, in the snapshot and kept across refreshes) until the server's next scan
says what it holds: a worker that takes the key again before that scan sees the effect
of its own calls.

What a server that went down had is kept (``wired.model.actual.remember``): its wires
still occupy their providers while it does not answer.
"""

from __future__ import annotations

from collections.abc import Iterable

from wired.model.actions import wires_after
from wired.model.actual import Actual, Remote, actual_from_cell, recall, remember
from wired.model.cell import Cell, Server, scanned_cell
from wired.model.desired import Desired, Ref
from wired.model.keys import ComponentIndex, component_index
from wired.model.plan import Action, Op


class CellCache:
    """The servers of the spec as last scanned, and what is derived from them."""

    def __init__(self) -> None:
        self.desired: Desired | None = None
        self.servers: dict[str, Server] = {}
        """The last state of each server of the spec, by spec name."""
        self._actual: Actual | None = None
        """The wiring of the snapshot (None: not derived yet)."""
        self._index: ComponentIndex | None = None
        """The components of the snapshot (None: not derived yet)."""
        self._stale = True
        """The servers or the spec changed since the snapshot was derived."""
        self._last_seen: Actual | None = None
        self._assumed: dict[str, dict[Ref, tuple[Remote, ...]]] = {}
        """What calls of ours changed on each server since its last scan (its wires then)."""
        self._maybe: dict[str, dict[Ref, tuple[Remote, ...]]] = {}
        """SetWirings that got no answer, counted as made while their server is down."""
        self.version = 0
        """Goes up with every change of the cache (a publisher compares it)."""

    # ------------------------------------------------------------------ changes

    def set_desired(self, desired: Desired) -> None:
        """A new spec is in force: servers it no longer lists are forgotten."""
        self.desired = desired
        for gone in set(self.servers) - set(desired.endpoints):
            del self.servers[gone]
        self._changed()

    def update(self, name: str, server: Server) -> frozenset[Ref]:
        """``name`` is now ``server``; return the capabilities it had or has (the change)."""
        had = _refs(name, self.servers.get(name))
        self.servers[name] = server
        self._assumed.pop(name, None)  # the scan says what our calls did (it began after them)
        if server.reachable:
            self._maybe.pop(name, None)
        self._changed()
        return had | _refs(name, server)

    def assume(self, action: Action) -> None:
        """A call of ours succeeded: its effect holds until the server is scanned again
        (also across rebuilds for other servers' scans)."""
        actual = self.actual
        self._overlay(action.target, wires_after(actual, action))

    def assume_maybe(self, action: Action) -> None:
        """A SetWiring got no answer: the wire may have been made. While the server is
        down, it is counted as made (both wires occupy providers)."""
        actual = self.actual
        facts = actual.capabilities.get(action.target)
        if action.op is not Op.SET or action.remote is None or facts is None or facts.provided:
            return
        listed = actual.listed(action.target)
        if action.remote.address not in {r.address for r in listed}:
            # Only for while the server is down: up, its next scan says what it holds, and
            # planning on a wire that may not be there would reset the call's backoff.
            self._maybe.setdefault(action.target.server, {})[action.target] = (
                *listed,
                action.remote,
            )
            self._changed()

    def _overlay(self, ref: Ref, wires: tuple[Remote, ...]) -> None:
        self._assumed.setdefault(ref.server, {})[ref] = wires
        self._actual = self._last_seen = self.actual.with_wires(ref, wires)
        self.version += 1  # the components stay: a call joins or parts only within its key

    def assumed(self, ref: Ref) -> bool:
        """Whether a call of ours on ``ref`` is assumed, its server not scanned since."""
        return ref in self._assumed.get(ref.server, {})

    def recall(self, saved: Actual | None) -> None:
        """Take a saved memory of down servers (a restart, or a new leader's first view)."""
        self._last_seen = recall(self._last_seen, saved)
        self._changed()

    def _changed(self) -> None:
        self._stale = True
        self.version += 1

    # ------------------------------------------------------------------ derived

    def refresh(self) -> bool:
        """Derive the snapshot from the servers if they changed since; True if it was."""
        if not self._stale and self._actual is not None and self._index is not None:
            return False
        desired = self.desired or Desired(endpoints={})
        actual = remember(actual_from_cell(self.cell(), desired), self._last_seen, desired)
        for assumed in self._assumed.values():
            for ref, wires in assumed.items():
                if ref in actual.capabilities:
                    actual = actual.with_wires(ref, wires)
        for server, maybe in self._maybe.items():
            if server in actual.down:
                for ref, wires in maybe.items():
                    if ref in actual.capabilities:
                        actual = actual.with_wires(ref, wires)
        self._actual = self._last_seen = actual
        self._index = component_index(desired, actual)
        self._stale = False
        return True

    @property
    def stale(self) -> bool:
        """Whether something changed since the snapshot was derived."""
        return self._stale

    @property
    def actual(self) -> Actual:
        """The wiring of the snapshot, for the planner (down servers as last seen)."""
        if self._actual is None:
            self.refresh()
        assert self._actual is not None
        return self._actual

    @property
    def last_seen(self) -> Actual | None:
        """The wiring as last derived (what the memory of down servers is saved from)."""
        return self._last_seen

    @property
    def index(self) -> ComponentIndex:
        """The components of the snapshot: the keys of the work."""
        if self._index is None:
            self.refresh()
        assert self._index is not None
        return self._index

    def key_of(self, ref: Ref) -> Ref:
        """The key of ``ref``'s component: its least capability."""
        return min(self.index.of(ref))

    def keys_of(self, refs: Iterable[Ref]) -> set[Ref]:
        """The keys of the components holding ``refs``."""
        return {self.key_of(ref) for ref in refs}

    def keys_for(self, refs: Iterable[Ref]) -> set[Ref]:
        """Refresh, and return the keys a change of ``refs`` concerns: of their components
        before the refresh (a change may have split one) and after it (or merged them)."""
        before = self._index
        self.refresh()
        touched = set(refs)
        if before is not None:
            for ref in list(touched):
                touched |= before.of(ref)
        return self.keys_of(touched)

    def all_keys(self) -> set[Ref]:
        """Refresh, and return every key of the cell."""
        self.refresh()
        return {min(component) for component in self.index.all()}

    def known(self) -> bool:
        """Every server of the spec has been seen at least once (up or down)."""
        desired = self.desired
        return desired is not None and all(name in self.servers for name in desired.endpoints)

    def cell(self) -> Cell:
        """The servers of the spec as a cell (a server not seen yet counts as down)."""
        desired = self.desired
        names = list(desired.endpoints) if desired is not None else list(self.servers)
        servers = tuple(
            self.servers.get(name)
            or Server(
                endpoint=desired.endpoints[name] if desired else "",
                reachable=False,
                error="not connected yet",
            )
            for name in names
        )
        return scanned_cell(servers)


def _refs(name: str, server: Server | None) -> frozenset[Ref]:
    """The capabilities a server's scan shows (none when it is down or unknown)."""
    if server is None or not server.reachable:
        return frozenset()
    return frozenset(
        Ref(name, c.id)
        for a in server.all_actors()
        for c in a.capabilities
        if a.wiring is None or c.id != a.wiring.capability_id  # the Wiring one is never wired
    )
