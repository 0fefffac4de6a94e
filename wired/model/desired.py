"""The desired wiring in the planner's terms: capability references and the wires wanted.

The spec package turns the file people edit into a ``Desired``; the planner compares it
with the ``Actual`` wiring. Servers are named as in the spec; endpoints are normalised.
``Desired`` indexes its endpoints and the wires naming each capability once, when it is
made: the planner asks these questions for every capability of the cell.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields


@dataclass(frozen=True, slots=True, order=True)
class Ref:
    """A capability by server name and capability Id, written ``server/CapabilityId``."""

    server: str
    capability: str
    _hash: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # Refs key every index of the planner: hash once, not on each lookup.
        object.__setattr__(self, "_hash", hash((self.server, self.capability)))

    def __hash__(self) -> int:
        return self._hash

    def __reduce__(self) -> tuple[type[Ref], tuple[str, str]]:
        # Hashes of text differ between processes: a pickled Ref is hashed anew.
        return (Ref, (self.server, self.capability))

    def __str__(self) -> str:
        return f"{self.server}/{self.capability}"

    @classmethod
    def parse(cls, text: str) -> Ref:
        """``turntable1/NORTH_CLIENT`` as a Ref (the spec has checked the form)."""
        server, _, capability = text.partition("/")
        return cls(server, capability)


@dataclass(frozen=True, slots=True, order=True)
class DesiredWire:
    """A wire the spec asks for: this required capability uses that provided one."""

    consumer: Ref
    provider: Ref
    suspended: bool = False
    origin: str = field(default="", compare=False)
    """Where the spec says so, ``file:line`` (empty when the wire was not read from a file)."""


@dataclass(frozen=True, slots=True)
class Desired:
    """Everything the planner needs from the spec."""

    endpoints: Mapping[str, str]
    """Server name to its normalised endpoint: the only servers wired may contact."""
    wires: tuple[DesiredWire, ...] = ()
    prune: bool = True
    suspended_servers: frozenset[str] = frozenset()
    max_consumers: Mapping[Ref, int] = field(default_factory=dict)
    """Overrides of a provider's MaxWirings."""
    compatible: Mapping[str, frozenset[str]] = field(default_factory=dict)
    """Type URI to the other type URIs it may be wired to (either direction counts)."""

    def types_compatible(self, consumer_type: str, provider_type: str) -> bool:
        """Equal types, or declared compatible in either direction."""
        return (
            consumer_type == provider_type
            or provider_type in self.compatible.get(consumer_type, frozenset())
            or consumer_type in self.compatible.get(provider_type, frozenset())
        )

    _names: Mapping[str, str] = field(default_factory=dict, init=False, repr=False, compare=False)
    _naming: Mapping[Ref, tuple[int, ...]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    """Each capability a wire names, to the positions in ``wires`` of the wires naming it."""

    def __post_init__(self) -> None:
        names: dict[str, str] = {}
        for name, endpoint in self.endpoints.items():
            names.setdefault(endpoint, name)
        object.__setattr__(self, "_names", names)
        object.__setattr__(self, "_naming", _naming(self.wires))

    def server_of(self, endpoint: str) -> str | None:
        """The spec's name of the server at a normalised endpoint, if the spec lists it."""
        return self._names.get(endpoint)

    def origin_of(self, consumer: Ref) -> str:
        """``file:line`` of the wire whose required end is ``consumer`` (empty if unknown)."""
        return next((w.origin for w in self.wires_naming(consumer) if w.consumer == consumer), "")

    def governs(self, ref: Ref) -> bool:
        """Whether a wire of the spec names ``ref`` (at either end)."""
        return ref in self._naming

    @property
    def governed(self) -> frozenset[Ref]:
        """Every capability a wire of the spec names."""
        return frozenset(self._naming)

    def wires_naming(self, ref: Ref) -> tuple[DesiredWire, ...]:
        """The spec's wires with ``ref`` at either end, in the spec's order."""
        return tuple(self.wires[i] for i in self._naming.get(ref, ()))

    def keeping(self, refs: Iterable[Ref]) -> Desired:
        """The same spec with only the wires that name one of ``refs``, in the spec's order.

        Everything else (endpoints, prune, suspended servers, capacities, compatibility) is
        kept, and the index of endpoints is shared rather than rebuilt: this costs the wires
        of ``refs``, not the servers of the cell.
        """
        positions = sorted({i for ref in refs for i in self._naming.get(ref, ())})
        wires = tuple(self.wires[i] for i in positions)
        kept = object.__new__(Desired)
        for f in fields(self):
            object.__setattr__(kept, f.name, getattr(self, f.name))
        object.__setattr__(kept, "wires", wires)
        object.__setattr__(kept, "_naming", _naming(wires))
        return kept


def _naming(wires: tuple[DesiredWire, ...]) -> dict[Ref, tuple[int, ...]]:
    naming: dict[Ref, list[int]] = {}
    for i, wire in enumerate(wires):
        naming.setdefault(wire.consumer, []).append(i)
        if wire.provider != wire.consumer:
            naming.setdefault(wire.provider, []).append(i)
    return {ref: tuple(at) for ref, at in naming.items()}
