"""Keys of reconcile work: the components of a cell, and planning one of them alone. Pure.

The unit of work is the smallest scope in which break before make must hold. Two
capabilities belong together when a wire of the spec joins them, or a listed wire that
resolves (either end listing it): a consumer, the providers it has and is meant to have,
their other consumers, and so on. An unresolved name of the spec (``wired.model.resolution``)
also joins the capabilities of its server that the spec does not name, for one of them is
the one it meant: planned apart, that one would be pruned as "not in the spec".

Rules it keeps:

* the plans of all components together are the plan of the whole cell: the same calls and
  the same drift, and each component's calls in the whole plan's order. What a component
  cannot see of the cell comes in a ``PlanContext`` made once for the whole cell: the
  unresolved names (their suggestions weigh every Id of a server) and whether the wiring
  is uncertain (a server of the spec is down, a name does not resolve);
* components share no capability and no provider, so their plans may run in any
  interleaving: no step of one changes what another's calls find;
* ``component_index`` costs the cell, once; ``restrict`` and ``plan_component`` cost the
  component, not the cell.
"""

from __future__ import annotations

from collections.abc import Iterable

from wired.model.actual import Actual
from wired.model.desired import Desired, Ref
from wired.model.plan import Plan, PlanContext, plan, plan_context

__all__ = [
    "ComponentIndex",
    "PlanContext",
    "component_index",
    "plan_component",
    "plan_context",
    "restrict",
    "spec_changes",
]


class ComponentIndex:
    """The components of one (desired, actual), and the context of the whole cell.

    Build it with ``component_index``; it holds no copy of the cell, and it is only valid
    for the ``desired`` and ``actual`` it was built from.
    """

    def __init__(self, components: Iterable[frozenset[Ref]], context: PlanContext) -> None:
        self._all = sorted(components, key=min)
        self._of = {ref: component for component in self._all for ref in component}
        self.context = context
        """The cell-wide facts ``plan_component`` needs (``plan_context`` of the cell)."""

    def of(self, ref: Ref) -> frozenset[Ref]:
        """The component holding ``ref``; a ref the cell and the spec do not know is alone."""
        return self._of.get(ref) or frozenset({ref})

    def all(self) -> list[frozenset[Ref]]:
        """Every component, ordered by its least ref."""
        return list(self._all)


def component_index(
    desired: Desired, actual: Actual, *, context: PlanContext | None = None
) -> ComponentIndex:
    """The components of the cell (see the module's rules), in one pass over it.

    ``context``: the cell's ``plan_context``, when the caller has it already.
    """
    context = context or plan_context(desired, actual)
    joined = _Joined()
    for ref in actual.capabilities:
        joined.add(ref)
    for wire in desired.wires:
        joined.join(wire.consumer, wire.provider)
    for ref, listed in actual.wires.items():
        joined.add(ref)
        for remote in listed:
            other = actual.resolve(remote)
            if other is not None:
                joined.join(ref, other)
    if context.unresolved:
        by_server: dict[str, list[Ref]] = {}
        for ref in actual.capabilities:
            by_server.setdefault(ref.server, []).append(ref)
        for name in context.unresolved:
            for ref in by_server.get(name.ref.server, ()):
                if not desired.governs(ref):
                    joined.join(name.ref, ref)
    return ComponentIndex(joined.components(), context)


def restrict(desired: Desired, actual: Actual, refs: frozenset[Ref]) -> tuple[Desired, Actual]:
    """The spec and the wiring as one component ``refs`` sees them: the wires naming its
    refs, their capabilities and listings; endpoints, down and suspended servers, prune,
    capacities and compatibility kept. It costs the component."""
    return desired.keeping(refs), actual.within(refs)


def plan_component(
    desired: Desired, actual: Actual, refs: frozenset[Ref], *, context: PlanContext
) -> Plan:
    """The part of the whole cell's plan that concerns component ``refs``.

    ``context``: ``ComponentIndex.context`` (or ``plan_context``) of the whole cell.
    """
    return plan(*restrict(desired, actual, refs), context=context.only(refs))


class _Joined:
    """Disjoint sets of refs (union by size, path halving)."""

    def __init__(self) -> None:
        self._parent: dict[Ref, Ref] = {}
        self._size: dict[Ref, int] = {}

    def add(self, ref: Ref) -> None:
        if ref not in self._parent:
            self._parent[ref] = ref
            self._size[ref] = 1

    def root(self, ref: Ref) -> Ref:
        parent = self._parent
        while parent[ref] != ref:
            parent[ref] = parent[parent[ref]]
            ref = parent[ref]
        return ref

    def join(self, a: Ref, b: Ref) -> None:
        self.add(a)
        self.add(b)
        a, b = self.root(a), self.root(b)
        if a == b:
            return
        if self._size[a] < self._size[b]:
            a, b = b, a
        self._parent[b] = a
        self._size[a] += self._size[b]

    def components(self) -> list[frozenset[Ref]]:
        groups: dict[Ref, list[Ref]] = {}
        for ref in self._parent:
            groups.setdefault(self.root(ref), []).append(ref)
        return [frozenset(group) for group in groups.values()]


def spec_changes(before: Desired | None, after: Desired) -> frozenset[Ref] | None:
    """The capabilities whose desired wires differ between two specs; None: all of them
    (no spec before, or a change that concerns every wire: endpoints, prune, suspended
    servers, capacities, compatibility). It costs the wires of the two specs."""
    if before is None:
        return None
    same = (
        before.endpoints == after.endpoints
        and before.prune == after.prune
        and before.suspended_servers == after.suspended_servers
        and before.max_consumers == after.max_consumers
        and before.compatible == after.compatible
    )
    if not same:
        return None
    old, new = set(before.wires), set(after.wires)
    return frozenset(ref for w in old ^ new for ref in (w.consumer, w.provider))
