"""Compatible providers in a discovered cell, for ``wired discover``: the advice as data. Pure.

The paper's engineer discovers the cell, sees what is unwired and picks a compatible
provider (section VI). ``compatible_providers`` asks ``wired.model.advice`` that question
of a ``Cell`` that has no spec of its own. Rules it keeps:

* servers are named as ``wired export`` names them (``server_names``), so that a choice
  can be pasted into the exported spec; with ``base`` (``--spec``) the spec's names, its
  ``maxConsumers`` overrides and its declared compatibility count;
* the capabilities asked about are the required ones that list no wire, on servers that
  answered (no spec wires, no plan: nothing is "wired wrongly" here);
* the providers are those ``wired.model.compatible`` allows (type or declared
  compatibility, provided, room left, not the consumer's own actor), best first, at most
  ``wired.model.advice.MAX_CHOICES``.

The result is what the tree and the JSON document print (``Cell.compatible``).
"""

from __future__ import annotations

from wired.model.actual import Actual, actual_from_cell
from wired.model.advice import Advice, advise
from wired.model.cell import Cell, CompatibleProviders, ProviderChoice
from wired.model.compatible import Candidate
from wired.render.spec_export import desired_of_cell, server_names
from wired.spec.schema import WiringSpec


def compatible_providers(
    cell: Cell, *, base: WiringSpec | None = None
) -> tuple[CompatibleProviders, ...]:
    """Each required capability of ``cell`` that lists no wire, with its best providers."""
    known = {s.endpoint: n for n, s in base.servers.items() if s.endpoint} if base else {}
    desired = desired_of_cell(cell, server_names(cell, known=known), base)
    actual = actual_from_cell(cell, desired)
    return tuple(_entry(a, actual) for a in advise(desired, actual) if a.why == "unwired")


def _entry(advice: Advice, actual: Actual) -> CompatibleProviders:
    facts = actual.capabilities[advice.consumer]
    return CompatibleProviders(
        capability=str(advice.consumer),
        endpoint=facts.endpoint,
        node_id=facts.node_id,
        type=facts.type,
        providers=tuple(_choice(c, actual) for c in advice.choices),
    )


def _choice(candidate: Candidate, actual: Actual) -> ProviderChoice:
    facts = actual.capabilities[candidate.provider]
    return ProviderChoice(
        capability=str(candidate.provider),
        endpoint=facts.endpoint,
        node_id=facts.node_id,
        type=candidate.type,
        free=candidate.free,
        exact=candidate.exact,
    )
