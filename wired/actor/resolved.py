"""Loose integration: a required capability's resolved wire, written where PLC logic reads it.

The paper's footnote 4: the internal wiring client writes the NodeIds it resolved into
well-known variables, and the control logic (IEC 61131, IEC 61499, anything that is not
the vendor's Python) reads them and calls the remote itself. With
``Actor.require(..., publish_resolved=True)`` the capability gets an object ``Resolved``
holding ``RemoteEndpoint`` and one String variable per member of its type, each the NodeId
text the member resolved to on the remote (docs/information-model.md, IM-51; docs/sdk.md).

The variables are rewritten whenever the capability's wire is shown (set, clear, restore,
a background re-check that resolved), and only where a value changed. ``RemoteEndpoint``
is emptied first and written last, so that logic reading it before and after the members
and seeing the same non-empty value both times has read one wire's members.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Final

from asyncua import Node, Server, ua

from wired.actor import markup
from wired.actor.remote import ActiveWire
from wired.contract import Native

RESOLVED: Final = "Resolved"
"""The object under the capability that holds the variables."""
REMOTE_ENDPOINT: Final = Native.REMOTE_ENDPOINT
"""The variable holding the endpoint the members are called on ("" when unresolved)."""


@dataclass(slots=True)
class ResolvedNodes:
    """The variables of one capability's ``Resolved`` object, and what they hold now."""

    node: Node
    """The ``Resolved`` object."""
    endpoint: Node
    members: dict[str, Node]
    shown: dict[str, str] = field(default_factory=dict)
    """The text each variable holds (by browse name), as last written."""


async def add_resolved(
    ns: int, capability: Node, capability_id: str, member_names: Sequence[str]
) -> ResolvedNodes:
    """The ``Resolved`` object under ``capability`` with its empty String variables.

    Their NodeIds are ``ns=<wired types>;s=capability/<Id>/Resolved/<name>``: fixed, so
    that logic may name them without browsing.
    """
    if REMOTE_ENDPOINT in member_names:
        raise ValueError(
            f"{capability_id}: a member named {REMOTE_ENDPOINT} cannot be published resolved"
        )
    base = ("capability", capability_id, RESOLVED)
    holder = await capability.add_object(markup.node_id(ns, *base), ua.QualifiedName(RESOLVED, ns))
    variables: dict[str, Node] = {}
    for name in (REMOTE_ENDPOINT, *member_names):
        variables[name] = await holder.add_variable(
            markup.node_id(ns, *base, name),
            ua.QualifiedName(name, ns),
            ua.Variant("", ua.VariantType.String),
        )
    endpoint = variables.pop(REMOTE_ENDPOINT)
    shown = dict.fromkeys((REMOTE_ENDPOINT, *member_names), "")
    return ResolvedNodes(holder, endpoint, variables, shown)


def resolved_values(member_names: Iterable[str], wires: Iterable[ActiveWire]) -> dict[str, str]:
    """What each variable holds for ``wires`` (a required capability has at most one).

    A wire whose remote has not been checked yet (restored while it was unreachable)
    resolves nothing: its members stay empty, and so does the endpoint, until it does.
    """
    checked = next((a for a in wires if a.remote is not None), None)
    values = {REMOTE_ENDPOINT: checked.wire.remote_endpoint if checked else ""}
    for name in member_names:
        values[name] = checked.members.get(name, "") if checked else ""
    return values


async def write_resolved(server: Server, nodes: ResolvedNodes, wires: Iterable[ActiveWire]) -> None:
    """Write the variables for ``wires``: the endpoint emptied first and written last."""
    wanted = resolved_values(nodes.members, wires)
    if wanted == nodes.shown:
        return
    if nodes.shown.get(REMOTE_ENDPOINT):
        await _write(server, nodes.endpoint, "")
        nodes.shown[REMOTE_ENDPOINT] = ""
    for name, variable in nodes.members.items():
        if nodes.shown.get(name) != wanted[name]:
            await _write(server, variable, wanted[name])
            nodes.shown[name] = wanted[name]
    if wanted[REMOTE_ENDPOINT]:
        await _write(server, nodes.endpoint, wanted[REMOTE_ENDPOINT])
        nodes.shown[REMOTE_ENDPOINT] = wanted[REMOTE_ENDPOINT]


async def _write(server: Server, variable: Node, text: str) -> None:
    await server.write_attribute_value(
        variable.nodeid, ua.DataValue(ua.Variant(text, ua.VariantType.String))
    )
