"""Which names of the spec the discovered cell does not resolve, and what that freezes. Pure.

A wire of the spec names two capabilities by ``server/Id``. When the server answers and
has no capability of that Id, the spec is wrong (a typo, a machine of another variant):
the wire it meant is unknown, and acting on what is near it would unwire production (the
capability the typo meant is then "not in the spec" and would be pruned). So an
unresolved name **freezes** its neighbourhood: the other end of its wire, every capability
on its server that the spec does not name (one of them may be the one meant), and all
that these are wired to or meant to be wired to, transitively. Nothing frozen is set,
cleared or pruned until the spec resolves; the rest of the cell is reconciled.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from dataclasses import dataclass

from wired.model.actual import Actual
from wired.model.desired import Desired, Ref

MAX_LISTED = 8
"""How many of a server's Ids a message lists when none is close to the unknown one."""


@dataclass(frozen=True, slots=True, order=True)
class Unresolved:
    """A capability the spec names that its (reachable) server does not have."""

    ref: Ref
    side: str
    """``required`` or ``provided``: which end of the wire names it."""
    origin: str
    """``file:line`` of the wire (empty when the spec was not read from a file)."""
    suggestions: tuple[str, ...]
    """The closest Ids on that server, best first."""
    known: tuple[str, ...] = ()
    """Some of the server's Ids, when none is close."""

    def message(self) -> str:
        """The error as a plant engineer reads it, naming the place in the file."""
        where = f"{self.origin}: " if self.origin else ""
        if self.suggestions:
            hint = f"did you mean {' or '.join(self.suggestions)}?"
        elif self.known:
            more = ", ..." if len(self.known) == MAX_LISTED else ""
            hint = f"it has {', '.join(self.known)}{more}"
        else:
            hint = "it has no capabilities"
        return (
            f"{where}{self.side} {self.ref}: server {self.ref.server} answers but has no"
            f" capability {self.ref.capability!r} ({hint})"
        )


def unresolved(desired: Desired, actual: Actual) -> tuple[Unresolved, ...]:
    """Every name of a desired wire that a reachable, unsuspended server does not have."""
    ids: dict[str, list[str]] = {}
    for ref in actual.capabilities:
        ids.setdefault(ref.server, []).append(ref.capability)
    found: dict[Ref, Unresolved] = {}
    for wire in desired.wires:
        if wire.suspended:
            continue
        for side, ref in (("required", wire.consumer), ("provided", wire.provider)):
            server = ref.server
            if server in actual.down or server in desired.suspended_servers:
                continue
            if ref in actual.capabilities or ref in found:
                continue
            there = sorted(ids.get(server, ()))
            close = difflib.get_close_matches(ref.capability, there, n=3, cutoff=0.6)
            # The Id meant is most likely one the spec does not name elsewhere.
            free = [c for c in close if not desired.governs(Ref(server, c))]
            close = free or close
            found[ref] = Unresolved(
                ref=ref,
                side=side,
                origin=wire.origin,
                suggestions=tuple(close),
                known=() if close else tuple(there[:MAX_LISTED]),
            )
    return tuple(sorted(found.values()))


def frozen(desired: Desired, actual: Actual, names: Iterable[Unresolved]) -> dict[Ref, Unresolved]:
    """The capabilities that nothing may touch while ``names`` are unresolved, each with
    the unresolved name that froze it.

    A capability reached from several names is the nearest one's (the first in order at
    equal distance), so the answer does not depend on the order of any map: the same for
    the whole cell as for a component of it (``wired.model.keys``).
    """
    seeds: dict[Ref, Unresolved] = {}
    names = tuple(sorted(names))
    if not names:
        return {}
    by_server: dict[str, list[Ref]] = {}
    for ref in actual.capabilities:
        by_server.setdefault(ref.server, []).append(ref)
    for name in names:
        for wire in desired.wires_naming(name.ref):
            other = wire.provider if name.ref == wire.consumer else wire.consumer
            seeds.setdefault(other, name)
        for ref in sorted(by_server.get(name.ref.server, ())):
            if not desired.governs(ref):
                seeds.setdefault(ref, name)
    neighbours = _neighbours(desired, actual)
    result = dict(seeds)
    frontier = sorted(seeds.items(), key=lambda item: (item[1], item[0]))
    while frontier:  # breadth first: each ref is frozen by its nearest name
        reached: dict[Ref, Unresolved] = {}
        for ref, name in frontier:
            for other in sorted(neighbours.get(ref, ())):
                if other not in result and other not in reached:
                    reached[other] = name
        result.update(reached)
        frontier = sorted(reached.items(), key=lambda item: (item[1], item[0]))
    return {ref: name for ref, name in result.items() if ref in actual.capabilities}


def _neighbours(desired: Desired, actual: Actual) -> dict[Ref, set[Ref]]:
    """Capabilities joined by a desired wire or by a listed, resolvable wire (both ways)."""
    edges: dict[Ref, set[Ref]] = {}

    def join(a: Ref, b: Ref) -> None:
        edges.setdefault(a, set()).add(b)
        edges.setdefault(b, set()).add(a)

    for wire in desired.wires:
        join(wire.consumer, wire.provider)
    for ref, listed in actual.wires.items():
        for remote in listed:
            other = actual.resolve(remote)
            if other is not None:
                join(ref, other)
    return edges
