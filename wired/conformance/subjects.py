"""What the write cases act on: the server's capabilities under test and their counterparts.

From the discovered server the kit picks its targets: a required capability (the primary
one: the refusal cases use it), a provided one that can take two consumers, one that
declares MaxWirings, each on an actor that can be rewired, unwired ones first (fewer wires
to restore), native before prototype. For their types it plans the reference capabilities
its own server (``wired.conformance.reference``) exposes: two good counterparts with the
members the type is known to have, one without them, one whose member has another signature
than the type's published one, one of another type, one of the same direction. Pure.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from wired.contract import WIRING_TYPE_URI, Dialect, Native, Prototype
from wired.model.cell import Actor, Capability, Server

OTHER_TYPE = "urn:wired:conformance:unrelated:1"
"""A type no server under test uses: the wrong-type counterpart has it."""
MAX_FILL = 8
"""The largest MaxWirings the kit fills up to test it (more: not applicable)."""
NO_SUCH_ID = "ConformanceNoSuchCapability"


@dataclass(frozen=True, slots=True)
class Member:
    """A member a capability type has: its browse name and node class (and signature)."""

    browse_name: str
    node_class: str
    data_type: str = ""
    """A variable's built-in data type, where a published definition says ("": Int32)."""
    inputs: tuple[tuple[str, str], ...] = ()
    """A method's input arguments as (name, built-in data type)."""
    outputs: tuple[tuple[str, str], ...] = ()
    signed: bool = False
    """Whether a published definition states this signature (IM-50): a member the kit
    learnt from a provider's ImplementedBy has none to compare."""


def mis_signed(members: Sequence[Member]) -> tuple[Member, ...] | None:
    """``members`` with the first stated signature made another (IM-50), or None when none
    states one: a variable of another data type, or a method whose first input argument
    (or, without inputs, one it does not have) is of another data type."""
    for index, member in enumerate(members):
        if not member.signed:
            continue
        if member.node_class == "Variable":
            other = Member(member.browse_name, member.node_class, _other(member.data_type))
        elif member.node_class == "Method":
            inputs = member.inputs or (("Unexpected", "Boolean"),)
            name, data_type = inputs[0]
            wrong = ((name, _other(data_type)), *inputs[1:]) if member.inputs else inputs
            other = Member(member.browse_name, member.node_class, "", wrong, member.outputs)
        else:
            continue
        return (*members[:index], other, *members[index + 1 :])
    return None


def _other(data_type: str) -> str:
    """A built-in data type that is not ``data_type`` (nor one it derives from)."""
    return "Int32" if data_type in {"Boolean", ""} else "Boolean"


@dataclass(frozen=True, slots=True)
class Remote:
    """The remote arguments of a SetWiring: a counterpart's Id, endpoint, node and role."""

    capability_id: str
    endpoint: str
    node_id: str
    role: str = ""

    @property
    def values(self) -> tuple[str, str, str, str]:
        """The four wire values in the contract's order."""
        return (self.capability_id, self.endpoint, self.node_id, self.role)


@dataclass(frozen=True, slots=True)
class Target:
    """A capability under test, with the node whose wiring method acts on it."""

    capability: Capability
    actor: Actor
    method_object: str
    """The Wiring capability's node (native) or the functional unit's (prototype)."""

    @property
    def native(self) -> bool:
        """Whether it is rewired with SetWiring/ClearWiring (else SET_WIRING)."""
        return self.capability.dialect is Dialect.NATIVE

    @property
    def set_method(self) -> str:
        """The browse name of the method that sets a wire."""
        return Native.SET_WIRING if self.native else Prototype.SET_WIRING

    @property
    def name(self) -> str:
        """How a result names it."""
        return self.capability.id


@dataclass(frozen=True, slots=True)
class Targets:
    """The capabilities the write cases use (None: the server has none such)."""

    required: Target | None
    provided: Target | None
    """A provided capability that takes two consumers (MaxWirings absent or at least 2)."""
    limited: Target | None
    """A provided capability with MaxWirings (at most ``MAX_FILL``)."""
    limited_too_big: Capability | None = None
    other_actor: Capability | None = None
    """A capability of another actor than the primary target's, for the scope refusal."""

    @property
    def primary(self) -> Target | None:
        """The target of the refusal cases: the required one, else the provided one."""
        return self.required or self.provided or self.limited

    def all(self) -> list[Target]:
        """Every distinct target."""
        seen: dict[str, Target] = {}
        for target in (self.required, self.provided, self.limited):
            if target is not None:
                seen.setdefault(target.capability.node_id, target)
        return list(seen.values())


def _method_object(actor: Actor) -> str | None:
    wiring = actor.wiring
    if wiring is None:
        return None
    if wiring.capability_id is not None and {Native.SET_WIRING, Native.CLEAR_WIRING} <= set(
        wiring.methods
    ):
        for capability in actor.capabilities:
            if capability.id == wiring.capability_id:
                return capability.node_id
    return None


def _candidates(server: Server) -> list[Target]:
    found = []
    for actor in server.all_actors():
        native = _method_object(actor)
        prototype = (
            actor.node_id
            if actor.wiring is not None and Prototype.SET_WIRING in actor.wiring.methods
            else None
        )
        for capability in actor.capabilities:
            if capability.type == WIRING_TYPE_URI:
                continue
            place = native if capability.dialect is Dialect.NATIVE else prototype
            if place is not None:
                found.append(Target(capability, actor, place))
    # Native first, then the least wired: fewer wires to put back afterwards.
    return sorted(found, key=lambda t: (not t.native, len(t.capability.wires)))


def choose_targets(server: Server) -> Targets:
    """The targets of the write cases on ``server``."""
    candidates = _candidates(server)
    required = next((t for t in candidates if not t.capability.provided), None)
    provided = next(
        (
            t
            for t in candidates
            if t.capability.provided
            and t.native
            and (t.capability.max_wirings is None or t.capability.max_wirings >= 2)
        ),
        None,
    )
    # MaxWirings means nothing on a required capability (IM-37): read.max-wirings says so.
    limits = [
        t
        for t in candidates
        if t.native and t.capability.provided and t.capability.max_wirings is not None
    ]
    limited = next((t for t in limits if (t.capability.max_wirings or 0) <= MAX_FILL), None)
    too_big = limits[0].capability if limits and limited is None else None
    primary = required or provided or limited
    other = None
    if primary is not None:
        others = [
            (actor, c)
            for actor in server.all_actors()
            if actor.node_id != primary.actor.node_id
            for c in actor.capabilities
            if c.type != WIRING_TYPE_URI
        ]
        same = [
            c
            for _, c in others
            if c.type == primary.capability.type and c.provided == primary.capability.provided
        ]
        pool = same or [c for _, c in others]
        other = pool[0] if pool else None
    return Targets(required, provided, limited, too_big, other)


@dataclass(frozen=True, slots=True)
class ReferenceCapability:
    """A capability the kit's reference server exposes."""

    id: str
    type: str
    provided: bool
    members: tuple[Member, ...] = ()


@dataclass(frozen=True, slots=True)
class Counterparts:
    """The reference capabilities a target needs, by the job each one does."""

    good: tuple[str, ...]
    """Ids of counterparts the target should accept, best first (at least two)."""
    bare: str | None
    """Same type and direction as ``good`` but none of the members (None: none known)."""
    mis_signed: str | None
    """Same type, direction and members as ``good``, one member of another signature (None:
    no member's signature is known)."""
    other_type: str
    same_direction: str


@dataclass(frozen=True, slots=True)
class ReferencePlan:
    """Everything the reference server exposes, and each target's counterparts."""

    capabilities: tuple[ReferenceCapability, ...]
    counterparts: Mapping[str, Counterparts]
    """By the target capability's NodeId."""


def plan_reference(
    targets: Iterable[Target], members: Mapping[str, Sequence[Member]]
) -> ReferencePlan:
    """The reference capabilities for ``targets``; ``members`` by type URI, where known."""
    made: dict[str, ReferenceCapability] = {}
    counterparts: dict[str, Counterparts] = {}
    types: dict[str, int] = {}

    def add(capability: ReferenceCapability) -> str:
        made.setdefault(capability.id, capability)
        return capability.id

    for target in targets:
        kind = target.capability.type
        number = types.setdefault(kind, len(types) + 1)
        provided = not target.capability.provided
        known = tuple(members.get(kind, ()))
        side = "Provider" if provided else "Consumer"
        count = 2
        if target.capability.provided and target.capability.max_wirings is not None:
            count = max(count, target.capability.max_wirings + 1)
        good = tuple(
            add(ReferenceCapability(f"Conf{number}{side}{i}", kind, provided, known))
            for i in range(1, count + 1)
        )
        bare = wrong = None
        if known and provided:  # members are resolved by the required end only
            bare = add(ReferenceCapability(f"Conf{number}{side}Bare", kind, provided))
            altered = mis_signed(known)
            if altered is not None:
                wrong = add(
                    ReferenceCapability(f"Conf{number}{side}MisSigned", kind, provided, altered)
                )
        other_side = "Provider" if not provided else "Consumer"
        other = add(ReferenceCapability(f"ConfOther{side}", OTHER_TYPE, provided))
        same = add(ReferenceCapability(f"Conf{number}{other_side}1", kind, not provided, known))
        counterparts[target.capability.node_id] = Counterparts(good, bare, wrong, other, same)
    return ReferencePlan(tuple(made.values()), counterparts)
