"""The planner's vocabulary: drift, wiring calls, plans, and what a call does to the wiring. Pure.

``wired.model.plan`` makes plans of these; the reconciler, the verdict, the renderers and
the status read them. ``apply`` is the pure model of a call that succeeded; it costs the
change, not the cell (``Actual.with_wires``).
"""

from __future__ import annotations

import enum
from collections.abc import Iterable
from dataclasses import dataclass

from wired.model.actual import Actual, Remote, Rewire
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

    def describe(self) -> str:
        """One line like Terraform's: ``~ turntable1/NORTH_CLIENT -> plotter1/SyncServer``."""
        if self.op is Op.SET and self.remote is not None:
            return f"{self.symbol} {self.target} -> {self.remote.capability_id} ({self.reason})"
        what = f"wire to {self.remote.capability_id}" if self.remote else "all wires"
        return f"{self.symbol} {self.target}: remove {what} ({self.reason})"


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


def capacity(desired: Desired, actual: Actual, provider: Ref) -> int | None:
    """How many consumers ``provider`` may have (None: unlimited)."""
    override = desired.max_consumers.get(provider)
    if override is not None:
        return override
    facts = actual.capabilities.get(provider)
    return facts.max_wirings if facts else None


def name_of(actual: Actual, remote: Remote) -> str:
    """A remote end as people name it: ``server/Id`` when discovered, else its address."""
    ref = actual.resolve(remote)
    return str(ref) if ref else f"{remote.capability_id} at {remote.endpoint} {remote.node_id}"


def apply(actual: Actual, action: Action) -> Actual:
    """The wiring after ``action`` succeeds, in the pure model (for tests and dry runs)."""
    listed = actual.listed(action.target)
    facts = actual.capabilities.get(action.target)
    if action.op is Op.SET and action.remote is not None:
        if facts is not None and facts.provided:
            kept = tuple(r for r in listed if r.address != action.remote.address)
            return actual.with_wires(action.target, (*kept, action.remote))
        return actual.with_wires(action.target, (action.remote,))
    if action.remote is None:
        return actual.with_wires(action.target, ())
    address = action.remote.address
    return actual.with_wires(action.target, tuple(r for r in listed if r.address != address))


def apply_all(actual: Actual, actions: Iterable[Action]) -> Actual:
    """The wiring after every one of ``actions`` succeeds, in order (each costs its change)."""
    for action in actions:
        actual = apply(actual, action)
    return actual
