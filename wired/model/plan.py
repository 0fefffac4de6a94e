"""The planner: (desired, actual) to drift and an ordered plan of wiring calls. Pure.

Rules it keeps:

* break before make: every removal comes first, and a SetWiring that moves a consumer to
  an exclusive provider comes only once that provider has room; a cycle of moves is cut
  by clearing one consumer first. At no step does a provider have more consumers than
  its capacity (the spec's ``maxConsumers``, else its ``MaxWirings``);
* a capability the spec does not govern is never touched; with ``prune`` the wires of
  unnamed capabilities on listed servers are removed, without it they are reported;
* nothing on an unreachable or suspended server is applied or removed: it waits; the
  wires it had when last seen (``actual.remember``) still occupy their providers;
* what cannot be fixed by a call (type mismatch, wrong direction, a missing capability, an
  actor without a Wiring endpoint) is drift that is reported, not retried;
* a name of the spec that a reachable server does not resolve freezes its neighbourhood
  (``wired.model.resolution``): nothing there is set, cleared or pruned;
* a wire to an endpoint the spec does not list is cleared only when every server of the
  spec answered and every name resolved: it may be a server of the spec at a mistyped
  address; without ``prune`` it is left alone as ungoverned;
* a spec that gives a provider more consumers than it serves is reported once, on the
  provider; consumers already using it keep it, the others wait;
* it costs about n log n in the cell, and a part of the cell (``wired.model.keys``) costs
  that part: what is global to the cell (unresolved names, uncertainty) comes in a
  ``PlanContext`` rather than from the part.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from wired.model.actions import (
    REPAIRABLE,
    Action,
    Drift,
    DriftKind,
    Makes,
    Op,
    Plan,
    apply,
    apply_all,
    capacity,
    name_of,
    room_for,
    wires_after,
)
from wired.model.actual import Actual, Draft, Facts, Remote
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.resolution import Unresolved, frozen, unresolved

__all__ = [
    "REPAIRABLE",
    "Action",
    "Drift",
    "DriftKind",
    "Op",
    "Plan",
    "PlanContext",
    "apply",
    "apply_all",
    "capacity",
    "name_of",
    "plan",
    "plan_context",
    "room_for",
]


@dataclass(frozen=True, slots=True)
class PlanContext:
    """What the planner must know of the whole cell when it plans a part of it.

    Planning a component (``wired.model.keys``) sees only that component's capabilities;
    these facts of the cell must come from the whole (``plan_context``), not from the part.
    """

    unresolved: tuple[Unresolved, ...] = ()
    """Names of the spec the cell does not resolve; their suggestions weigh every Id of
    the server, and every name makes the wiring uncertain."""
    uncertain: str = ""
    """Why a wire to an endpoint the spec does not list may be ours after all (some server
    of the spec does not answer, some name does not resolve); empty: it is not."""

    def only(self, refs: frozenset[Ref]) -> PlanContext:
        """The same context with only the unresolved names among ``refs``."""
        return PlanContext(tuple(u for u in self.unresolved if u.ref in refs), self.uncertain)


def plan_context(desired: Desired, actual: Actual) -> PlanContext:
    """The context of the whole cell: its unresolved names and why it is uncertain."""
    names = unresolved(desired, actual)
    return PlanContext(names, _uncertainty(desired, actual, names))


def plan(desired: Desired, actual: Actual, *, context: PlanContext | None = None) -> Plan:
    """The drift between ``desired`` and ``actual`` and the ordered actions that repair it.

    ``context``: what is known of the whole cell when ``desired`` and ``actual`` are a part
    of it (``wired.model.keys.restrict``); without it, ``actual`` is the whole cell.
    """
    planner = _Planner(desired, actual, context or plan_context(desired, actual))
    planner.requiring_side()
    planner.providing_side()
    planner.prune()
    planner.overloads()
    planner.hold_frozen()
    actions = planner.order()  # may report drift of its own: order before collecting it
    return Plan(tuple(sorted(set(planner.drift), key=_drift_key)), actions, planner.unresolved)


class _Planner:
    def __init__(self, desired: Desired, actual: Actual, context: PlanContext) -> None:
        self.desired = desired
        self.actual = actual
        self.drift: list[Drift] = []
        self.governed: set[Ref] = set()
        self.held: set[Ref] = set()
        self.want: dict[Ref, Ref] = {}
        self.sets: list[Action] = []
        self.provider_sets: list[Action] = []
        self.clears: list[Action] = []
        self.unresolved = context.unresolved
        self.by_name = {u.ref: u for u in self.unresolved}
        self.frozen = frozen(desired, actual, self.unresolved)
        self.uncertain = context.uncertain
        """Why a wire to an unlisted endpoint may be ours after all (empty: it is not)."""

    def report(self, ref: Ref, kind: DriftKind, message: str) -> None:
        self.drift.append(Drift(ref, kind, message))

    # -------------------------------------------------------------- requiring side

    def requiring_side(self) -> None:
        by_provider: dict[Ref, list[DesiredWire]] = {}
        for wire in self.desired.wires:
            self.governed.update((wire.consumer, wire.provider))
            by_provider.setdefault(wire.provider, []).append(wire)
        keepers = {
            w.consumer
            for provider, wires in by_provider.items()
            for w in self._within(provider, wires)
        }
        for wire in self.desired.wires:
            consumer, provider = wire.consumer, wire.provider
            blocked = self._blocked(wire.suspended, consumer, provider)
            if blocked is not None:
                self.held.add(consumer)
                self.report(consumer, *blocked)
                continue
            if consumer not in keepers:
                self.held.add(consumer)
                continue  # reported by ``_within``
            self.want[consumer] = provider
        for consumer, provider in sorted(self.want.items(), key=lambda item: _by(item[0])):
            self._require(consumer, provider)

    def _within(self, provider: Ref, wires: list[DesiredWire]) -> list[DesiredWire]:
        """The spec's wires to ``provider`` that fit its capacity; the rest is reported once.

        Consumers that use the provider now keep it (no churn), then the spec's order.
        """
        limit = capacity(self.desired, self.actual, provider)
        if limit is None or len(wires) <= limit:
            return wires
        users = self.actual.consumers(provider)
        ranked = sorted(wires, key=lambda w: w.consumer not in users)
        keep, over = ranked[:limit], ranked[limit:]
        override = self.desired.max_consumers.get(provider)
        source = f"capabilities.{provider}.maxConsumers" if override is not None else "MaxWirings"
        listed = ", ".join(
            f"{w.consumer} ({w.origin})" if w.origin else str(w.consumer) for w in wires
        )
        self.report(
            provider,
            DriftKind.SPEC_EXCEEDS_CAPACITY,
            f"{provider} serves at most {limit} consumer(s) ({source}), but the spec gives it"
            f" {len(wires)}: {listed}. Wire the others elsewhere, or raise its capacity if"
            " the machine can serve more.",
        )
        kept = ", ".join(str(w.consumer) for w in keep)
        for wire in over:
            self.report(
                wire.consumer,
                DriftKind.SPEC_EXCEEDS_CAPACITY,
                f"{wire.consumer} waits: the spec gives {provider} more consumers than it serves"
                f" ({limit}), and {kept} keep(s) it",
            )
        return keep

    def _blocked(
        self, suspended: bool, consumer: Ref, provider: Ref
    ) -> tuple[DriftKind, str] | None:
        """Why a desired wire cannot be worked on now, or None."""
        if suspended or {consumer.server, provider.server} & self.desired.suspended_servers:
            return DriftKind.SUSPENDED, f"{consumer} is suspended in the spec: left as it is"
        for ref in (consumer, provider):
            if ref.server in self.actual.down:
                return (
                    DriftKind.SERVER_UNREACHABLE,
                    f"server {ref.server} does not answer: {consumer} waits",
                )
        for ref in (consumer, provider):
            if ref not in self.actual.capabilities:
                name = self.by_name.get(ref)
                return (
                    DriftKind.CAPABILITY_MISSING,
                    name.message()
                    if name is not None
                    else f"server {ref.server} has no capability {ref.capability}",
                )
        c, p = self.actual.capabilities[consumer], self.actual.capabilities[provider]
        if c.provided or not p.provided:
            return (
                DriftKind.WRONG_DIRECTION,
                f"{consumer} is {_side(c)} and {provider} is {_side(p)}: a wire joins a required"
                " capability to a provided one",
            )
        if not self.desired.types_compatible(c.type, p.type):
            return (
                DriftKind.TYPE_MISMATCH,
                f"{consumer} ({c.type}) cannot use {provider} ({p.type})",
            )
        return None

    def _require(self, consumer: Ref, provider: Ref) -> None:
        listed = self.actual.listed(consumer)
        target = self.actual.capabilities[provider]
        if len(listed) == 1 and self._is(listed[0], target):
            return
        if not listed:
            kind, message = (
                DriftKind.MISSING_WIRE,
                f"{consumer} is not wired; the spec wires it to {provider}",
            )
        elif any(self.actual.resolve(r) is None for r in listed):
            kind = DriftKind.DANGLING_ENDPOINT
            where = name_of(self.actual, listed[0])
            message = (
                f"{consumer} points at {where}, where no listed capability is; spec: {provider}"
            )
        else:
            kind = DriftKind.WRONG_WIRE
            uses = ", ".join(name_of(self.actual, r) for r in listed)
            message = f"{consumer} uses {uses}; the spec says {provider}"
        self.report(consumer, kind, message)
        rewire = self.actual.capabilities[consumer].rewire
        if rewire is None:
            self.held.add(consumer)
            self.report(
                consumer,
                DriftKind.NOT_REWIRABLE,
                f"{consumer} has no Wiring endpoint: wire it by hand",
            )
            return
        symbol = "+" if not listed else "~"
        was = ", ".join(name_of(self.actual, r) for r in listed)
        reason = {
            DriftKind.WRONG_WIRE: f"was {was}",
            DriftKind.DANGLING_ENDPOINT: f"was dangling: {was}",
        }.get(kind, "")
        self.sets.append(
            Action(Op.SET, consumer, target.remote, rewire, symbol, kind, reason, str(provider))
        )

    def _is(self, remote: Remote, facts: Facts) -> bool:
        return (
            self.actual.resolve(remote) == facts.ref
            and remote.capability_id == facts.ref.capability
        )

    # -------------------------------------------------------------- providing side

    def providing_side(self) -> None:
        """Providers with a Wiring endpoint list exactly their desired consumers."""
        wanted_by: dict[Ref, set[Ref]] = {}
        for consumer, provider in self.want.items():
            wanted_by.setdefault(provider, set()).add(consumer)
        providers = sorted(set(wanted_by) | {w.provider for w in self.desired.wires}, key=_by)
        for provider in providers:
            facts = self.actual.capabilities.get(provider)
            if facts is None or facts.rewire is None or provider.server in self.actual.down:
                continue
            if provider.server in self.desired.suspended_servers:
                continue
            wanted = wanted_by.get(provider, set())
            listed = self.actual.listed(provider)
            keep = wanted | {c for c in map(self.actual.resolve, listed) if c in self.held}
            for remote in listed:
                ref = self.actual.resolve(remote)
                if ref in keep or self._waits(remote, ref):
                    continue
                if self._kept(provider, remote, ref):
                    continue
                self.report(
                    provider,
                    DriftKind.EXTRA_WIRE,
                    f"{provider} lists {name_of(self.actual, remote)}, not wired to it in the spec",
                )
                if facts.rewire.can_clear:
                    self.clears.append(
                        Action(
                            Op.CLEAR,
                            provider,
                            remote,
                            facts.rewire,
                            "-",
                            DriftKind.EXTRA_WIRE,
                            "not in the spec",
                            name_of(self.actual, remote),
                        )
                    )
            present = {self.actual.resolve(r) for r in listed}
            for consumer in sorted(wanted - present):
                remote = self.actual.capabilities[consumer].remote
                self.provider_sets.append(
                    Action(
                        Op.SET,
                        provider,
                        remote,
                        facts.rewire,
                        "+",
                        DriftKind.MISSING_WIRE,
                        f"consumer {consumer}",
                        str(consumer),
                        listing=True,
                    )
                )

    def _waits(self, remote: Remote, ref: Ref | None) -> bool:
        """Whether ``remote`` (resolved to ``ref``) is on a listed server that is down or
        suspended.

        Nothing can be done about the wire there: like the consumer's own, it waits (a
        reboot of the consumer must not cost the provider's record of it), whether or not
        the consumer's capabilities are remembered from before it went down.
        """
        server = ref.server if ref is not None else self.desired.server_of(remote.address[0])
        return server is not None and (
            server in self.actual.down or server in self.desired.suspended_servers
        )

    def _foreign(self, remote: Remote) -> bool:
        """Whether ``remote`` is on an endpoint the spec does not list."""
        return self.desired.server_of(remote.address[0]) is None

    def _kept(self, owner: Ref, remote: Remote, ref: Ref | None) -> bool:
        """Whether a wire that is not in the spec must be left alone, reporting why.

        Not ours to remove: a wire of a consumer the spec does not name, without prune;
        a wire to an endpoint the spec does not list while some server of the spec does
        not answer or some name does not resolve (it may be that server at another address).
        """
        if ref is not None and ref not in self.governed and not self.desired.prune:
            self.report(
                owner,
                DriftKind.UNGOVERNED_WIRE,
                f"{owner} lists {ref}, which the spec does not name: left alone (prune is off)",
            )
            return True
        if ref is None and self._foreign(remote):
            if not self.desired.prune:
                self.report(
                    owner,
                    DriftKind.UNGOVERNED_WIRE,
                    f"{owner} is wired to {name_of(self.actual, remote)}, an endpoint the spec"
                    " does not list: left alone (prune is off)",
                )
                return True
            if self.uncertain:
                self.report(
                    owner,
                    DriftKind.EXTRA_WIRE,
                    f"{owner} is wired to {name_of(self.actual, remote)}, an endpoint the spec"
                    f" does not list; not removed while {self.uncertain}: it may be a server"
                    " of the spec at a mistyped address",
                )
                return True
        return False

    # -------------------------------------------------------------- prune

    def prune(self) -> None:
        """Wires of capabilities the spec does not name, on servers it lists."""
        for ref, facts in sorted(self.actual.capabilities.items(), key=lambda item: _by(item[0])):
            if ref in self.governed or ref.server in self.actual.down:
                continue
            if ref.server in self.desired.suspended_servers:
                continue
            listed = self.actual.listed(ref)
            if not listed:
                continue
            names = ", ".join(name_of(self.actual, r) for r in listed)
            name = self.frozen.get(ref)
            if name is not None:
                self.held.add(ref)
                where = f" ({name.origin})" if name.origin else ""
                self.report(
                    ref,
                    DriftKind.SPEC_UNRESOLVED,
                    f"{ref} is wired to {names}, which the spec does not name; left as it is"
                    f" while the spec names {name.ref}{where}, which server {name.ref.server}"
                    " does not have",
                )
                continue
            if not self.desired.prune:
                self.report(
                    ref,
                    DriftKind.UNGOVERNED_WIRE,
                    f"{ref} is wired to {names}, which the spec does not name: left alone"
                    " (prune is off)",
                )
                continue
            if self.uncertain and any(
                self.actual.resolve(r) is None and self._foreign(r) for r in listed
            ):
                self.report(
                    ref,
                    DriftKind.EXTRA_WIRE,
                    f"{ref} is wired to {names}, which the spec does not name; not removed"
                    f" while {self.uncertain}: it may be a server of the spec at a mistyped"
                    " address",
                )
                continue
            self.report(
                ref,
                DriftKind.EXTRA_WIRE,
                f"{ref} is wired to {names}, which the spec does not name",
            )
            if facts.rewire is None or not facts.rewire.can_clear:
                self.report(
                    ref, DriftKind.NOT_REWIRABLE, f"{ref} has no Wiring endpoint: unwire it by hand"
                )
                continue
            removals: Iterable[Remote | None] = listed if facts.provided else (None,)
            for remote in removals:
                self.clears.append(
                    Action(
                        Op.CLEAR,
                        ref,
                        remote,
                        facts.rewire,
                        "-",
                        DriftKind.EXTRA_WIRE,
                        "not in the spec",
                        name_of(self.actual, remote) if remote is not None else "",
                    )
                )

    # -------------------------------------------------------------- overloads

    def overloads(self) -> None:
        """Providers that have more consumers right now than they can serve: the crash case."""
        for ref in sorted(self.actual.capabilities, key=_by):
            facts = self.actual.capabilities[ref]
            if not facts.provided or ref.server in self.actual.down:
                continue  # a down server's provider is not seen now: its consumers wait
            limit = capacity(self.desired, self.actual, ref)
            users = self.actual.consumers(ref)
            if limit is not None and len(users) > limit:
                self.report(
                    ref,
                    DriftKind.PROVIDER_OVERLOADED,
                    f"{ref} serves at most {limit} consumer(s) but {len(users)} use it:"
                    f" {', '.join(sorted(map(str, users)))}",
                )

    # -------------------------------------------------------------- unresolved names

    def hold_frozen(self) -> None:
        """Drop every call that touches a frozen capability, saying which name froze it."""
        if not self.frozen:
            return

        def touches(action: Action) -> Unresolved | None:
            remote = self.actual.resolve(action.remote) if action.remote else None
            return self.frozen.get(action.target) or (
                self.frozen.get(remote) if remote is not None else None
            )

        for actions in (self.sets, self.provider_sets, self.clears):
            kept = []
            for action in actions:
                name = touches(action)
                if name is None:
                    kept.append(action)
                    continue
                self.held.add(action.target)
                where = f" ({name.origin})" if name.origin else ""
                self.report(
                    action.target,
                    DriftKind.SPEC_UNRESOLVED,
                    f"{action.target} is left as it is while the spec names {name.ref}{where},"
                    f" which server {name.ref.server} does not have",
                )
            actions[:] = kept

    # -------------------------------------------------------------- ordering

    def order(self) -> tuple[Action, ...]:
        """Breaks first, then makes in an order that never overfills a provider.

        The next make is always the first pending one (in ``_key`` order) that fits. Which
        ones fit changes only where a call changed a provider's consumers, so only the
        makes waiting for those providers are looked at again: a plan of n calls costs
        about n log n, not n squared (``wired.model.actions.Makes``), on a ``Draft`` of
        the wiring that each call changes in place.
        """
        ordered = sorted(self.clears, key=_key)
        model = Draft(self.actual)
        for action in ordered:
            model.set_wires(action.target, wires_after(model, action))
        makes = Makes(self.desired, model, sorted(self.sets, key=_key))
        dropped: set[Ref] = set()
        while makes.left:
            ready = makes.next_ready()
            if ready is not None:
                ordered.append(makes.make(ready))
                continue
            cut = makes.cycle_cut()
            if cut is not None:
                # A cycle of moves: free a provider by clearing one of its movable consumers.
                ordered.append(makes.cut(cut))
                continue
            first = makes.drop_first()  # its provider is full with consumers the plan does not move
            dropped.add(first.target)
            model = makes.model
            provider = model.resolve(first.remote) if first.remote else None
            users = sorted(model.consumers(provider) if provider else ())
            why = "; ".join(f"{user} {self._why_there(user)}" for user in users)
            self.report(
                first.target,
                DriftKind.PROVIDER_OVERLOADED,
                f"{provider} has no room for {first.target}: it is used by {why}",
            )
        # A provider is told of a consumer only when the consumer's own side is wired.
        provider_sets = [a for a in self.provider_sets if self._consumer_of(a) not in dropped]
        for action in provider_sets:
            message = f"{action.target} does not list its consumer {self._consumer_of(action)}"
            self.report(action.target, DriftKind.MISSING_WIRE, message)
        ordered.extend(sorted(provider_sets, key=_key))
        return tuple(ordered)

    def _why_there(self, user: Ref) -> str:
        """Why a consumer that blocks a move is not moved itself."""
        if user.server in self.actual.remembered:
            return "(as last seen, on a server that does not answer)"
        if user not in self.governed:
            return "(which the spec does not name)"
        if user in self.frozen:
            return f"(left as it is while {self.frozen[user].ref} does not resolve)"
        if user.server in self.actual.down or user.server in self.desired.suspended_servers:
            return "(on a server that waits)"
        if user in self.held:
            return "(whose own wire waits)"
        return "(the spec wires it there too)"

    def _consumer_of(self, action: Action) -> Ref | None:
        return self.actual.resolve(action.remote) if action.remote else None


def _uncertainty(desired: Desired, actual: Actual, names: tuple[Unresolved, ...]) -> str:
    reasons = []
    down = sorted(actual.down - desired.suspended_servers)
    if down:
        reasons.append(f"server(s) {', '.join(down)} of the spec do not answer")
    if names:
        reasons.append("names of the spec do not resolve")
    return " and ".join(reasons)


def _by(ref: Ref) -> tuple[str, str]:
    """A sort key in ``Ref``'s own order, compared without calling Python code per pair."""
    return (ref.server, ref.capability)


def _drift_key(drift: Drift) -> tuple[str, str, str, str]:
    """A sort key in ``Drift``'s own order (see ``_by``)."""
    return (drift.ref.server, drift.ref.capability, drift.kind, drift.message)


def _key(action: Action) -> tuple[str, str, str]:
    remote = action.remote.address if action.remote else ("", "")
    return (str(action.target), *remote)


def _side(facts: Facts) -> str:
    return "provided" if facts.provided else "required"
