"""The planner's vocabulary: drift, wiring calls, plans, and what a call does to the wiring. Pure.

``wired.model.plan`` makes plans of these; the reconciler, the verdict, the renderers and
the status read them. ``apply`` is the pure model of a call that succeeded; it costs the
change, not the cell (``Actual.with_wires``). ``room_for`` is the one test of capacity,
for the planner's order (``Makes``) and for a call about to be made.
"""

from __future__ import annotations

import enum
import heapq
from collections.abc import Iterable
from dataclasses import dataclass, replace

from wired.model.actual import Actual, Draft, Remote, Rewire, Wiring
from wired.model.desired import Desired, Ref
from wired.model.resolution import Unresolved


class DriftKind(enum.StrEnum):
    """Why the cell differs from the spec (the ``reason`` of a wire's condition)."""

    MISSING_WIRE = "MissingWire"
    WRONG_WIRE = "WrongWire"
    DANGLING_ENDPOINT = "DanglingEndpoint"
    EXTRA_WIRE = "ExtraWire"
    PROVIDER_OVERLOADED = "ProviderOverloaded"
    TYPE_MISMATCH = "TypeMismatch"
    WRONG_DIRECTION = "WrongDirection"
    CAPABILITY_MISSING = "CapabilityMissing"
    NOT_REWIRABLE = "NotRewirable"
    SERVER_UNREACHABLE = "ServerUnreachable"
    SUSPENDED = "Suspended"
    SPEC_EXCEEDS_CAPACITY = "SpecExceedsCapacity"
    """The spec gives a provider more consumers than it serves."""
    SPEC_UNRESOLVED = "SpecUnresolved"
    """Left as it is: a name of the spec near it does not resolve."""
    UNGOVERNED_WIRE = "UngovernedWire"
    """A wire the spec does not name, left alone because prune is off."""


#: Drift that a wiring call can repair; the rest waits for people or for the server.
REPAIRABLE = frozenset(
    {
        DriftKind.MISSING_WIRE,
        DriftKind.WRONG_WIRE,
        DriftKind.DANGLING_ENDPOINT,
        DriftKind.EXTRA_WIRE,
        DriftKind.PROVIDER_OVERLOADED,
    }
)


@dataclass(frozen=True, slots=True, order=True)
class Drift:
    """One difference between spec and cell, about one capability."""

    ref: Ref
    kind: DriftKind
    message: str


class Op(enum.StrEnum):
    """The two wiring calls."""

    SET = "SetWiring"
    CLEAR = "ClearWiring"


@dataclass(frozen=True, slots=True)
class Action:
    """One wiring call on ``target``'s server.

    SET: wire ``target`` to ``remote`` (replacing on a required capability, adding on a
    provided one). CLEAR: remove the wire to ``remote``, or all wires when it is None.
    """

    op: Op
    target: Ref
    remote: Remote | None
    rewire: Rewire
    symbol: str
    kind: DriftKind
    reason: str
    other: str = ""
    """The far end as people name it (``plotter1/SyncServer``); empty for "all wires"."""
    listing: bool = False
    """A provider told of its consumer (the provider's side of a wire), not a new wire."""

    def describe(self) -> str:
        """One line like Terraform's, naming both ends as ``server/Capability``:
        ``~ turntable1/NORTH_CLIENT -> plotter1/SyncServer (was plotter2/SyncServer)``."""
        why = f" ({self.reason})" if self.reason else ""
        far = self.other or (self.remote.capability_id if self.remote else "")
        if self.op is Op.SET and self.remote is not None:
            if self.listing:
                return f"{self.symbol} {self.target} lists {far} (its consumer)"
            return f"{self.symbol} {self.target} -> {far}{why}"
        what = f"wire to {far}" if self.remote else "all wires"
        return f"{self.symbol} {self.target}: remove {what}{why}"


@dataclass(frozen=True, slots=True)
class Plan:
    """What is wrong and what to call, in order."""

    drift: tuple[Drift, ...]
    actions: tuple[Action, ...]
    unresolved: tuple[Unresolved, ...] = ()
    """Names of the spec that reachable servers do not have (errors of the spec)."""

    @property
    def changes(self) -> bool:
        """Whether applying the plan would call anything."""
        return bool(self.actions)


def capacity(desired: Desired, actual: Wiring, provider: Ref) -> int | None:
    """How many consumers ``provider`` may have (None: unlimited)."""
    override = desired.max_consumers.get(provider)
    if override is not None:
        return override
    facts = actual.capabilities.get(provider)
    return facts.max_wirings if facts else None


def room_for(desired: Desired, actual: Wiring, action: Action) -> bool:
    """Whether ``action`` keeps its provider within capacity: a SET of a required capability
    to a provider that has room for it, or uses it already; any other call."""
    if action.op is not Op.SET or action.remote is None:
        return True
    facts = actual.capabilities.get(action.target)
    if facts is None or facts.provided:
        return True  # a provider lists its consumers: that takes no room
    provider = actual.resolve(action.remote)
    if provider is None:
        return True
    limit = capacity(desired, actual, provider)
    users = actual.consumers(provider)
    return limit is None or action.target in users or len(users) < limit


def name_of(actual: Actual, remote: Remote) -> str:
    """A remote end as people name it: ``server/Id`` when discovered, else its address."""
    ref = actual.resolve(remote)
    return str(ref) if ref else f"{remote.capability_id} at {remote.endpoint} {remote.node_id}"


def apply(actual: Actual, action: Action) -> Actual:
    """The wiring after ``action`` succeeds, in the pure model (for tests and dry runs)."""
    return actual.with_wires(action.target, wires_after(actual, action))


def wires_after(actual: Wiring, action: Action) -> tuple[Remote, ...]:
    """What ``action``'s target lists once the call succeeds."""
    listed = actual.listed(action.target)
    facts = actual.capabilities.get(action.target)
    if action.op is Op.SET and action.remote is not None:
        if facts is not None and facts.provided:
            kept = tuple(r for r in listed if r.address != action.remote.address)
            return (*kept, action.remote)
        return (action.remote,)
    if action.remote is None:
        return ()
    address = action.remote.address
    return tuple(r for r in listed if r.address != address)


def apply_all(actual: Actual, actions: Iterable[Action]) -> Actual:
    """The wiring after every one of ``actions`` succeeds, in order (it costs the changes)."""
    draft = Draft(actual)
    for action in actions:
        draft.set_wires(action.target, wires_after(draft, action))
    return draft.to_actual()


class Makes:
    """The planner's pending SETs of required capabilities (in the order it sorted them),
    and the wiring as it takes them into the plan; the planner decides what to take.

    Invariant: every pending SET that fits the current wiring is in the heap ``ready``
    (with stale entries, checked when they come up). A call changes the consumers of the
    providers its target lists before and after it, so only the SETs waiting for those
    providers can start to fit: those are looked at again, nothing else.
    """

    def __init__(self, desired: Desired, model: Draft, pending: list[Action]) -> None:
        self.desired = desired
        self.model = model
        """The wiring as the calls taken so far leave it."""
        self.pending = pending
        self.alive = [True] * len(pending)
        self.left = len(pending)
        self.head = 0
        """No pending SET comes before this position."""
        self.waiting: dict[Ref, list[int]] = {}
        """Provider to the pending SETs to it that may have to wait for room."""
        for i, action in enumerate(pending):
            provider = model.resolve(action.remote) if action.remote else None
            if provider is not None and capacity(desired, model, provider) is not None:
                self.waiting.setdefault(provider, []).append(i)
        self.ready = [i for i, a in enumerate(pending) if room_for(desired, model, a)]
        heapq.heapify(self.ready)

    def next_ready(self) -> int | None:
        """The first pending SET that fits, or None."""
        while self.ready:
            i = self.ready[0]
            if self.alive[i] and room_for(self.desired, self.model, self.pending[i]):
                return i
            heapq.heappop(self.ready)  # made, or no room yet: it comes back when there is
        return None

    def make(self, i: int) -> Action:
        """Take pending SET ``i`` into the plan."""
        action = self._take(i)
        self._apply(action)
        return action

    def cycle_cut(self) -> int | None:
        """A pending move whose target blocks another pending move's provider, if any."""
        model = self.model
        live = [i for i in range(self.head, len(self.pending)) if self.alive[i]]
        movers = {self.pending[i].target: i for i in live if model.listed(self.pending[i].target)}
        for i in live:
            action = self.pending[i]
            provider = model.resolve(action.remote) if action.remote else None
            if provider is None:
                continue
            blockers = sorted((model.consumers(provider) & movers.keys()) - {action.target})
            if blockers:
                return movers[blockers[0]]
        return None

    def cut(self, i: int) -> Action:
        """Clear the consumer of pending move ``i`` first; the move becomes an addition."""
        mover = self.pending[i]
        clear = Action(
            Op.CLEAR, mover.target, None, mover.rewire, "-", mover.kind, "break before make"
        )
        self.pending[i] = replace(mover, symbol="+")
        self._apply(clear)
        if room_for(self.desired, self.model, self.pending[i]):
            heapq.heappush(self.ready, i)
        return clear

    def drop_first(self) -> Action:
        """Give up the first pending SET (its provider has no room that the plan makes)."""
        while not self.alive[self.head]:
            self.head += 1
        return self._take(self.head)

    def _take(self, i: int) -> Action:
        self.alive[i] = False
        self.left -= 1
        return self.pending[i]

    def _apply(self, action: Action) -> None:
        model, target = self.model, action.target
        before = model.listed(target)
        model.set_wires(target, wires_after(model, action))
        ends = (*before, *model.listed(target))
        for provider in {p for p in map(model.resolve, ends) if p is not None}:
            for j in self.waiting.get(provider, ()):
                if self.alive[j] and room_for(self.desired, model, self.pending[j]):
                    heapq.heappush(self.ready, j)
