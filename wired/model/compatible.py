"""Compatible providers: the provided capabilities a required one could be wired to. Pure.

Rules it keeps (the paper's section VI: see what is unwired, pick a compatible provider):

* a candidate is a *provided* capability whose type URI is the consumer's, or declared
  compatible with it in the spec (``Desired.types_compatible``, either direction);
* never one of the consumer's own actor (same server and same actor NodeId); other actors
  of the same server are fine, and so are capabilities of another server whatever their
  NodeIds say. When discovery did not say which actor a capability belongs to
  (``Facts.actor`` empty), nothing is excluded on that ground;
* never on a server that does not answer (``actual.down``, remembered ones included):
  nothing there can be checked or called;
* it has room: its capacity (``plan.capacity``: the spec's maxConsumers, else MaxWirings)
  minus the consumers that use it now. A provider the consumer already uses has room for
  it: ``free`` then does not count the consumer itself;
* best first: exact type before declared-compatible, then most room (unlimited counts as
  most), then by reference, so that the answer is the same on every run.

A cell has thousands of capabilities and the planner asks for every unwired consumer, so
``candidate_index`` sorts the providers of each consumer type once; after that a question
costs the length of the answer when the consumer's own actor and current providers are not
among the candidates (the usual case), and one pass over them otherwise. Never a sort.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from wired.model.actual import Actual, Facts
from wired.model.desired import Desired, Ref
from wired.model.plan import capacity


@dataclass(frozen=True, slots=True)
class Candidate:
    """A provider a consumer could be wired to."""

    provider: Ref
    type: str
    free: int | None
    """Consumers it can still take (None: unlimited). The asking consumer does not count as
    one of its users, so only a provider it already uses, overloaded, shows less than 1."""
    exact: bool
    """Same type URI as the consumer's (else declared compatible)."""


def _rank(candidate: Candidate) -> tuple[bool, bool, int, Ref]:
    return (
        not candidate.exact,
        candidate.free is not None,
        -(candidate.free or 0),
        candidate.provider,
    )


class CandidateIndex:
    """The providers of a cell indexed by type, for many questions about one (desired, actual).

    Build it with ``candidate_index``; it holds no copy of the cell, and it is only valid
    for the ``desired`` and ``actual`` it was built from.
    """

    def __init__(self, desired: Desired, actual: Actual) -> None:
        self._desired = desired
        self._actual = actual
        self._by_type: dict[str, list[Facts]] = {}
        self._by_actor: dict[tuple[str, str], list[Ref]] = {}
        for ref, facts in actual.capabilities.items():
            if not facts.provided or ref.server in actual.down:
                continue
            self._by_type.setdefault(facts.type, []).append(facts)
            if facts.actor:
                self._by_actor.setdefault((ref.server, facts.actor), []).append(ref)
        self._compatible: dict[str, set[str]] = {}
        for uri, others in desired.compatible.items():
            for other in others:
                self._compatible.setdefault(uri, set()).add(other)
                self._compatible.setdefault(other, set()).add(uri)
        self._sorted: dict[str, tuple[tuple[Candidate, ...], frozenset[Ref]]] = {}

    def candidates(self, consumer: Ref) -> tuple[Candidate, ...]:
        """Providers ``consumer`` could be wired to, best first (none if it is not required)."""
        facts = self._actual.capabilities.get(consumer)
        if facts is None or facts.provided:
            return ()
        ranked, refs = self._for_type(facts.type)
        own = self._by_actor.get((consumer.server, facts.actor), ()) if facts.actor else ()
        excluded = {ref for ref in own if ref in refs}
        used = self._used_by(consumer, facts)
        if not excluded and not used:
            return ranked
        kept = [c for c in ranked if c.provider not in excluded and c.provider not in used]
        extra = [c for c in used.values() if c.provider not in own]
        if not extra:
            return tuple(kept)
        return tuple(_merge(kept, sorted(extra, key=_rank)))

    def _for_type(self, consumer_type: str) -> tuple[tuple[Candidate, ...], frozenset[Ref]]:
        """The providers with room of a consumer type, best first, and their references."""
        known = self._sorted.get(consumer_type)
        if known is not None:
            return known
        found: list[Candidate] = []
        for provider_type in {consumer_type, *self._compatible.get(consumer_type, ())}:
            for facts in self._by_type.get(provider_type, ()):
                free = self._free(facts.ref, len(self._actual.consumers(facts.ref)))
                if free is None or free > 0:
                    found.append(
                        Candidate(facts.ref, facts.type, free, provider_type == consumer_type)
                    )
        ranked = tuple(sorted(found, key=_rank))
        known = (ranked, frozenset(c.provider for c in ranked))
        self._sorted[consumer_type] = known
        return known

    def _used_by(self, consumer: Ref, facts: Facts) -> dict[Ref, Candidate]:
        """The compatible providers ``consumer`` uses now, as candidates with room for it."""
        used: dict[Ref, Candidate] = {}
        for remote in self._actual.listed(consumer):
            ref = self._actual.resolve(remote)
            provider = self._actual.capabilities.get(ref) if ref is not None else None
            if provider is None or not provider.provided or ref in used:
                continue
            if provider.ref.server in self._actual.down:
                continue
            if not self._desired.types_compatible(facts.type, provider.type):
                continue
            others = len(self._actual.consumers(provider.ref) - {consumer})
            free = self._free(provider.ref, others)
            used[provider.ref] = Candidate(
                provider.ref, provider.type, free, provider.type == facts.type
            )
        return used

    def _free(self, provider: Ref, users: int) -> int | None:
        limit = capacity(self._desired, self._actual, provider)
        return None if limit is None else limit - users


def candidate_index(desired: Desired, actual: Actual) -> CandidateIndex:
    """An index answering ``candidates`` for many consumers of the same cell and spec."""
    return CandidateIndex(desired, actual)


def candidates(desired: Desired, actual: Actual, consumer: Ref) -> tuple[Candidate, ...]:
    """Providers ``consumer`` could be wired to, best first."""
    return candidate_index(desired, actual).candidates(consumer)


def _merge(ranked: list[Candidate], extra: Iterable[Candidate]) -> list[Candidate]:
    """``ranked`` with the few ``extra`` candidates inserted in their places."""
    merged: list[Candidate] = []
    pending = list(extra)
    for candidate in ranked:
        while pending and _rank(pending[0]) < _rank(candidate):
            merged.append(pending.pop(0))
        merged.append(candidate)
    merged.extend(pending)
    return merged
