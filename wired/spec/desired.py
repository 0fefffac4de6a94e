"""From the file people edit to the planner's ``Desired``."""

from __future__ import annotations

import functools
from collections import defaultdict
from collections.abc import Sequence

from wired.actor.definitions import published_definitions
from wired.model.addressing import normalise_endpoint
from wired.model.desired import Desired, DesiredWire, Ref
from wired.spec.load import LoadedSpec
from wired.spec.schema import WiringSpec


@functools.cache
def published_compatibility() -> dict[str, frozenset[str]]:
    """What the published capability types (``wired/actor/types``) declare compatible: a
    vendor's new variant that says so needs no ``compatibility:`` in the spec."""
    return {
        definition.type_uri: definition.compatible_with
        for definition in published_definitions()
        if definition.compatible_with
    }


def desired_from_loaded(loaded: LoadedSpec) -> Desired:
    """The planner's view of a loaded spec, each wire knowing its ``file:line``."""
    return desired_from_spec(
        loaded.spec, origins=[loaded.wire_origin(i) for i in range(len(loaded.spec.wires))]
    )


def desired_from_spec(spec: WiringSpec, *, origins: Sequence[str] = ()) -> Desired:
    """The planner's view of a valid spec (``origins``: ``file:line`` of each wire)."""
    compatible: dict[str, set[str]] = defaultdict(set)
    for uri, others in published_compatibility().items():
        compatible[uri].update(others)
    for entry in spec.compatibility:
        compatible[entry.type].update(entry.compatible_with)
    return Desired(
        endpoints={name: normalise_endpoint(s.endpoint) for name, s in spec.servers.items()},
        wires=tuple(
            DesiredWire(
                Ref.parse(w.required),
                Ref.parse(w.provided),
                suspended=w.suspend,
                origin=origins[i] if i < len(origins) else "",
            )
            for i, w in enumerate(spec.wires)
        ),
        prune=spec.policy.prune,
        suspended_servers=frozenset(name for name, s in spec.servers.items() if s.suspend),
        max_consumers={Ref.parse(ref): o.max_consumers for ref, o in spec.capabilities.items()},
        compatible={uri: frozenset(others) for uri, others in compatible.items()},
    )
