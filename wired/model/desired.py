"""The desired wiring in the planner's terms: capability references and the wires wanted.

The spec package turns the file people edit into a ``Desired``; the planner compares it
with the ``Actual`` wiring. Servers are named as in the spec; endpoints are normalised.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True, order=True)
class Ref:
    """A capability by server name and capability Id, written ``server/CapabilityId``."""

    server: str
    capability: str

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

    def __post_init__(self) -> None:
        names: dict[str, str] = {}
        for name, endpoint in self.endpoints.items():
            names.setdefault(endpoint, name)
        object.__setattr__(self, "_names", names)

    def server_of(self, endpoint: str) -> str | None:
        """The spec's name of the server at a normalised endpoint, if the spec lists it."""
        return self._names.get(endpoint)

    def origin_of(self, consumer: Ref) -> str:
        """``file:line`` of the wire whose required end is ``consumer`` (empty if unknown)."""
        return next((w.origin for w in self.wires if w.consumer == consumer), "")
