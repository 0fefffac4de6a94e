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

from collections.abc import Callable, Iterable

from wired.model.actual import Actual, Facts
from wired.model.addressing import normalise_node_id
from wired.model.desired import Desired, Ref
from wired.model.disjoint import Disjoint
from wired.model.plan import Plan, PlanContext, plan, plan_context

__all__ = [
    "ComponentIndex",
    "PlanContext",
    "component_index",
    "plan_component",
    "plan_context",
    "reindex",
    "restrict",
    "spec_changes",
]


Address = tuple[str, str]


class ComponentIndex:
    """The components of one (desired, actual), and the context of the whole cell.

    Build it with ``component_index``, or from the index of an earlier wiring with
    ``reindex``; it holds no copy of the cell, and it is only valid for the ``desired`` and
    ``actual`` it was built from.
    """

    def __init__(
        self,
        of: dict[Ref, frozenset[Ref]],
        context: PlanContext,
        dangling: dict[Address, frozenset[Ref]],
    ) -> None:
        self._of = of
        self.context = context
        """The cell-wide facts ``plan_component`` needs (``plan_context`` of the cell)."""
        self.dangling = dangling
        """Each address listed by a wire that does not resolve, to the capabilities listing
        it: when a capability appears there, they join its component."""
        self._all: list[frozenset[Ref]] | None = None

    def of(self, ref: Ref) -> frozenset[Ref]:
        """The component holding ``ref``; a ref the cell and the spec do not know is alone."""
        return self._of.get(ref) or frozenset({ref})

    def all(self) -> list[frozenset[Ref]]:
        """Every component, ordered by its least ref."""
        if self._all is None:
            unique = {id(component): component for component in self._of.values()}
            self._all = sorted(unique.values(), key=min)
        return list(self._all)


def component_index(
    desired: Desired, actual: Actual, *, context: PlanContext | None = None
) -> ComponentIndex:
    """The components of the cell (see the module's rules), in one pass over it.

    ``context``: the cell's ``plan_context``, when the caller has it already.
    """
    context = context or plan_context(desired, actual)
    joined: Disjoint[Ref] = Disjoint(actual.capabilities)
    for wire in desired.wires:
        joined.join(wire.consumer, wire.provider)
    dangling: dict[Address, set[Ref]] = {}
    for ref, listed in actual.wires.items():
        joined.add(ref)
        for remote in listed:
            other = actual.resolve(remote)
            if other is not None:
                joined.join(ref, other)
            else:
                dangling.setdefault(remote.address, set()).add(ref)
    if context.unresolved:
        by_server: dict[str, list[Ref]] = {}
        for ref in actual.capabilities:
            by_server.setdefault(ref.server, []).append(ref)
        for name in context.unresolved:
            for ref in by_server.get(name.ref.server, ()):
                if not desired.governs(ref):
                    joined.join(name.ref, ref)
    of = {ref: component for component in joined.sets() for ref in component}
    return ComponentIndex(of, context, {a: frozenset(r) for a, r in dangling.items()})


def reindex(
    index: ComponentIndex,
    desired: Desired,
    before: Actual,
    after: Actual,
    changed: Iterable[Ref],
    server_refs: Callable[[str], Iterable[Ref]],
) -> ComponentIndex:
    """``component_index(desired, after)``, from ``index`` of ``before``: it costs the
    components the change touches, not the cell.

    ``changed``: every capability whose facts or listed wires may differ between ``before``
    and ``after`` (in either; all else is the same in both), and ``desired`` is the spec
    ``index`` was built for. ``server_refs``: the capabilities of a server in ``after``.

    A component no changed capability reaches keeps every edge it had and gains none, so it
    stays as it was; the components the change reaches are joined again from their edges
    in ``after``, pulling in whole any old component an edge leads into.
    """
    context = plan_context(desired, after)
    changed = set(changed)
    touched = set(changed)
    for ref in changed:
        for actual in (before, after):
            for remote in actual.listed(ref):
                other = actual.resolve(remote)
                if other is not None:
                    touched.add(other)
        facts = after.capabilities.get(ref)
        if facts is not None:
            for address in _addresses(facts):
                touched |= index.dangling.get(address, frozenset())  # wires that now resolve
                owner = before.resolve_address(address)
                if owner is not None:
                    touched.add(owner)  # an address that changed hands
    servers = {ref.server for ref in changed}
    old_names = {u.ref for u in index.context.unresolved}
    new_names = {u.ref for u in context.unresolved}
    for name in (old_names ^ new_names) | {n for n in old_names | new_names if n.server in servers}:
        touched.add(name)
        touched.update(server_refs(name.server))

    region: set[Ref] = set()
    frontier: list[Ref] = []

    def take(ref: Ref) -> None:
        for member in index.of(ref):
            if member not in region:
                region.add(member)
                frontier.append(member)

    for ref in touched:
        take(ref)
    joined: Disjoint[Ref] = Disjoint()
    dangling = dict(index.dangling)
    while frontier:
        ref = frontier.pop()
        joined.add(ref)
        for wire in desired.wires_naming(ref):
            other = wire.provider if wire.consumer == ref else wire.consumer
            take(other)
            joined.join(ref, other)
        for remote in after.listed(ref):
            other = after.resolve(remote)
            if other is not None:
                take(other)
                joined.join(ref, other)
        if ref in new_names:
            for member in server_refs(ref.server):
                if not desired.governs(member):
                    take(member)
                    joined.join(ref, member)
    for ref in region:
        for remote in before.listed(ref):
            if before.resolve(remote) is None and remote.address in dangling:
                dangling[remote.address] = dangling[remote.address] - {ref}
        for remote in after.listed(ref):
            if after.resolve(remote) is None:
                dangling[remote.address] = dangling.get(remote.address, frozenset()) | {ref}
    for address in [a for a, refs in dangling.items() if not refs]:
        del dangling[address]
    of = dict(index._of)
    for component in joined.sets():
        for ref in component:
            of[ref] = component
    for ref in region:
        if ref not in after.capabilities and not desired.governs(ref) and not after.listed(ref):
            of.pop(ref, None)  # gone from the cell and the spec: alone again
    return ComponentIndex(of, context, dangling)


def _addresses(facts: Facts) -> tuple[Address, Address]:
    """Where wires find a capability: its canonical address and its address as discovered."""
    address = facts.remote.address
    return address, (address[0], normalise_node_id(facts.node_id))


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
