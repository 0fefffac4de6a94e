"""The cell as the controller last saw it: one entry per server, and the keys of its work.

The informer hands each server's new state to ``update``; the workers read the wiring
(``actual``) and the components (``index``, the keys of ``wired.model.keys``) from a
*snapshot*, derived from the servers by ``refresh``, once per burst of changes by the
controller's keying step, never by a worker. A refresh costs what changed: each server's
share of the wiring (``wired.model.actual.ServerWiring``) is kept and made again only for a
server scanned since (or one whose wires point into a server whose namespace array
changed), and the components are joined again only where a changed capability reaches
(``wired.model.keys.reindex``); what is left of the cell is copies of maps, no lookup of
any wire. Between refreshes the workers plan on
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
from dataclasses import replace

from wired.model.actions import wires_after
from wired.model.actual import (
    NO_SHARE,
    Actual,
    Facts,
    Remote,
    ServerWiring,
    actual_from_shares,
    recall,
    server_wiring,
)
from wired.model.addressing import normalise_endpoint, normalise_node_id
from wired.model.cell import Cell, Server, scanned_cell
from wired.model.desired import Desired, Ref
from wired.model.keys import ComponentIndex, component_index, reindex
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
        self._whole = True
        """The next refresh derives everything afresh (a new spec, a recalled memory)."""
        self._dirty: set[str] = set()
        """Servers whose share of the snapshot may have changed since it was derived."""
        self._scanned: dict[str, tuple[Server, ServerWiring]] = {}
        """Each up server's share as read off its scan (the scan it was read from)."""
        self._shares: dict[str, ServerWiring] = {}
        """Each server's share in the snapshot: scanned, remembered, calls assumed."""
        self._remembered: set[str] = set()
        """Down servers whose share is the last seen."""
        self._readers: dict[str, set[str]] = {}
        """Each endpoint to the servers whose share read its namespace array."""
        self._arrays: dict[str, tuple[str, ...]] = {}
        """The namespace array of each endpoint, as the snapshot read it."""
        self._indexed: Actual | None = None
        """The wiring the components were joined for (the snapshot before calls assumed)."""
        self._last_seen: Actual | None = None
        self._assumed: dict[str, dict[Ref, tuple[Remote, ...]]] = {}
        """What calls of ours changed on each server since its last scan (its wires then)."""
        self._maybe: dict[str, dict[Ref, tuple[Remote, ...]]] = {}
        """SetWirings that got no answer, counted as made while their server is down."""
        self.version = 0
        """Goes up with every change of the cache (a publisher compares it)."""
        self.refreshes = {"whole": 0, "changed": 0}
        """Refreshes made, by kind (all afresh, or only what changed)."""

    # ------------------------------------------------------------------ changes

    def set_desired(self, desired: Desired) -> None:
        """A new spec is in force: servers it no longer lists are forgotten."""
        self.desired = desired
        for gone in set(self.servers) - set(desired.endpoints):
            del self.servers[gone]
        self._whole = True
        self._changed()

    def update(self, name: str, server: Server) -> frozenset[Ref]:
        """``name`` is now ``server``; return the capabilities it had or has (the change)."""
        had = _refs(name, self.servers.get(name))
        self.servers[name] = server
        self._assumed.pop(name, None)  # the scan says what our calls did (it began after them)
        if server.reachable:
            self._maybe.pop(name, None)
        self._dirty.add(name)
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
            self._dirty.add(action.target.server)
            self._changed()

    def _overlay(self, ref: Ref, wires: tuple[Remote, ...]) -> None:
        self._assumed.setdefault(ref.server, {})[ref] = wires
        self._actual = self._last_seen = self.actual.with_wires(ref, wires)
        share = self._shares.get(ref.server)
        if share is not None and ref in share.capabilities:
            self._shares[ref.server] = replace(share, wires={**share.wires, ref: wires})
        # The components stay until the next refresh (a call joins or parts only within its
        # key); that refresh joins this server's capabilities again.
        self._dirty.add(ref.server)
        self.version += 1

    def assumed(self, ref: Ref) -> bool:
        """Whether a call of ours on ``ref`` is assumed, its server not scanned since."""
        return ref in self._assumed.get(ref.server, {})

    def recall(self, saved: Actual | None) -> None:
        """Take a saved memory of down servers (a restart, or a new leader's first view)."""
        self._last_seen = recall(self._last_seen, saved)
        self._whole = True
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
        whole = self._whole or self._actual is None or self._index is None
        if whole:
            self._regroup(desired)
            dirty = set(desired.endpoints)
        else:
            dirty = self._dirty & set(desired.endpoints)
        arrays = {
            normalise_endpoint(server.endpoint): server.namespaces
            for server in self.servers.values()
        }
        for name in list(dirty):
            endpoint = desired.endpoints[name]
            if arrays.get(endpoint, ()) != self._arrays.get(endpoint, ()):
                dirty |= self._readers.get(endpoint, set()) & set(desired.endpoints)
        before, shares_before = self._indexed, dict(self._shares)
        for name in dirty:
            self._shares[name] = self._share(desired, name, arrays)
        self._arrays = arrays
        down = frozenset(
            name
            for name in desired.endpoints
            if not _answers(self.servers.get(name), desired.endpoints[name])
        )
        actual = actual_from_shares(
            (self._shares.get(name, NO_SHARE) for name in desired.endpoints),
            down,
            frozenset(self._remembered & down),
        )
        if whole or before is None or self._index is None:
            self._index = component_index(desired, actual)
            self.refreshes["whole"] += 1
        else:
            changed = {
                ref
                for name in dirty
                for share in (shares_before.get(name, NO_SHARE), self._shares[name])
                for ref in share.capabilities
            }
            shares = self._shares
            self._index = reindex(
                self._index,
                desired,
                before,
                actual,
                changed,
                lambda server: shares.get(server, NO_SHARE).capabilities,
            )
            self.refreshes["changed"] += 1
        self._actual = self._last_seen = self._indexed = actual
        self._stale = self._whole = False
        self._dirty.clear()
        return True

    def _share(
        self, desired: Desired, name: str, arrays: dict[str, tuple[str, ...]]
    ) -> ServerWiring:
        """``name``'s share of the snapshot: its scan's, or what was last seen of it while it
        is down; with the calls of ours assumed since its scan (and, down, those that may
        have been made)."""
        endpoint = desired.endpoints[name]
        server = self.servers.get(name)
        self._remembered.discard(name)
        if server is not None and _answers(server, endpoint):
            scanned = self._scanned.get(name)
            if (
                scanned is None
                or scanned[0] is not server
                or any(arrays.get(e, ()) != a for e, a in scanned[1].depends.items())
            ):
                if scanned is not None:
                    for read in scanned[1].depends:
                        self._readers.get(read, set()).discard(name)
                share = server_wiring(name, server.endpoint, server.all_actors(), arrays)
                self._scanned[name] = (server, share)
                for read in share.depends:
                    self._readers.setdefault(read, set()).add(name)
            share = self._scanned[name][1]
            overlays = self._assumed.get(name, {})
        else:
            self._scanned.pop(name, None)
            last = self._shares.get(name, NO_SHARE)
            kept = {
                ref: facts
                for ref, facts in last.capabilities.items()
                if normalise_endpoint(facts.endpoint) == endpoint
            }
            if len(kept) != len(last.capabilities):
                last = _only(last, kept)
            if last.capabilities:
                self._remembered.add(name)
            share = last
            overlays = {**self._assumed.get(name, {}), **self._maybe.get(name, {})}
        wires = {ref: w for ref, w in overlays.items() if ref in share.capabilities}
        if wires:
            share = replace(share, wires={**share.wires, **wires})
        return share

    def _regroup(self, desired: Desired) -> None:
        """Each server's share of what was last seen (a recalled memory, or the snapshot),
        so that a server that is down is remembered as the whole derivation would."""
        last = self._last_seen
        self._shares = {}
        self._remembered = set()
        if last is None:
            return
        grouped: dict[str, dict[Ref, Facts]] = {}
        for ref, facts in last.capabilities.items():
            grouped.setdefault(ref.server, {})[ref] = facts
        for name, capabilities in grouped.items():
            if name in desired.endpoints:
                wires = {ref: last.listed(ref) for ref in capabilities}
                self._shares[name] = _only(
                    ServerWiring(capabilities, wires, {}, {}, {}), capabilities
                )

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


def _answers(server: Server | None, endpoint: str) -> bool:
    """Whether ``server`` was scanned, up, at the spec's ``endpoint`` for it."""
    return (
        server is not None and server.reachable and normalise_endpoint(server.endpoint) == endpoint
    )


def _only(share: ServerWiring, capabilities: dict[Ref, Facts]) -> ServerWiring:
    """``share`` with only ``capabilities`` (and their wires and addresses)."""
    wires = {ref: share.wires.get(ref, ()) for ref in capabilities}
    addresses: dict[tuple[str, str], Ref] = {}
    texts: dict[tuple[str, str], Ref] = {}
    for ref, facts in capabilities.items():
        address = facts.remote.address
        addresses.setdefault(address, ref)
        texts.setdefault((address[0], normalise_node_id(facts.node_id)), ref)
    return ServerWiring(capabilities, wires, share.depends, addresses, texts)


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
