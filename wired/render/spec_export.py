"""A spec of the wiring as it is: a discovered ``Cell`` written as a ``WiringSpec`` YAML text.

Rules it keeps (``wired export``, the way to adopt a running cell):

* every server of the cell gets a name, stable from run to run: a name the given spec
  already has for its endpoint, else one made from its actors (``server_names``);
* every wire a required capability lists is written when a spec can say it and planning it
  changes nothing: one wire, to a discovered provided capability of a compatible type,
  within the spec's ``maxConsumers``. Any other listed wire is named in a comment instead;
* ``policy.prune`` is false: nothing this file forgets is ever removed;
* each unwired required capability is a commented-out wire to its best compatible
  provider (``wired.model.compatible``), with the runners-up named: uncomment to wire it;
* what discovery found wrong is repeated at the top, and so is why ``wired plan`` on the
  file may still show changes (the two ends of a wire disagree).

Pure: text in, text out. The command (``wired.commands.export``) checks the result
with the spec loader before writing it.
"""

from __future__ import annotations

import json
import re
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import replace
from typing import Any
from urllib.parse import urlsplit

from wired.model.actual import Actual, actual_from_cell
from wired.model.addressing import normalise_endpoint
from wired.model.cell import Cell, FindingKind, Server
from wired.model.compatible import Candidate, CandidateIndex, candidate_index
from wired.model.desired import Desired, Ref
from wired.spec.desired import desired_from_spec
from wired.spec.schema import Policy, WiringSpec

SHOWN = 8
"""Compatible providers named per unwired capability: one to uncomment, then runners-up."""
_PER_LINE = 2
_PLAIN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_./-]*")
_NUMBER_LIKE = re.compile(r"[0-9][0-9_.:eE+-]*|0[xo][0-9A-Fa-f]+")
"""Plain text that YAML reads as a number or a date (``30`` and ``1e3`` but not ``30s``)."""
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
"""A server name the spec accepts."""
_NOT_PLAIN = frozenset({"true", "false", "null", "yes", "no", "on", "off", "y", "n"})
_CONTAINERS = frozenset({"DeviceSet"})
"""Folders that hold many machines (OPC UA DI's DeviceSet): the machine is the next name."""


def server_names(cell: Cell, *, known: Mapping[str, str] | None = None) -> dict[str, str]:
    """A spec name for each server, by normalised endpoint: ``known`` ones kept, others made.

    A made name is the machine the server's first actor sits in (the object below Objects,
    e.g. ``Plotter`` for ``/Objects/Plotter/Transport/Handover``), else its display name,
    lower-cased to letters, digits and ``_ . -``; repeats get ``-2``, ``-3``... in endpoint
    order (host, then port), so the same cell gets the same names on every run.
    """
    names = {normalise_endpoint(e): n for e, n in (known or {}).items()}
    taken = set(names.values())
    for server in sorted(cell.servers, key=lambda s: _endpoint_order(s.endpoint)):
        key = normalise_endpoint(server.endpoint)
        if key in names:
            continue
        stem = _stem(server)
        name, count = stem, 1
        while name in taken:
            count += 1
            name = f"{stem}-{count}"
        taken.add(name)
        names[key] = name
    return names


def render_spec_export(
    cell: Cell,
    *,
    name: str,
    base: WiringSpec | None = None,
    hints: bool = True,
    discovery: Sequence[str] = (),
    by_identity: Collection[str] = (),
    names: Mapping[str, str] | None = None,
) -> str:
    """The YAML spec of ``cell``'s wiring, named ``name``.

    ``base``: a spec whose server names, server settings, capability overrides and declared
    compatibility are kept (its wires are not: the cell's are written). ``hints``: comment
    each unwired required capability with its compatible providers. ``discovery``: the
    discovery servers of the spec (its ``discovery.servers``); the servers at the endpoints
    ``by_identity`` are written by their applicationUri alone, found through them.
    ``names``: endpoint to a name the server goes by (what it registered with a discovery
    server), used where it is a valid name and ``base`` names it not.
    """
    given = list((names or {}).values())  # a name two servers registered names neither
    known = {e: n for e, n in (names or {}).items() if _NAME.fullmatch(n) and given.count(n) == 1}
    known |= {s.endpoint: n for n, s in base.servers.items() if s.endpoint} if base else {}
    names = server_names(cell, known=known)
    desired = desired_of_cell(cell, names, base)
    actual = actual_from_cell(cell, desired)
    adopted, notes, unwired = _wires(desired, actual)
    lines = _header(cell, name, len(adopted), len(notes), len(unwired))
    lines += ["apiVersion: wired/v1", "kind: WiringSpec", "metadata:", f"  name: {_scalar(name)}"]
    if base and base.metadata.labels:
        lines.append(f"  labels: {_flow(base.metadata.labels)}")
    identity = {normalise_endpoint(e) for e in by_identity} if discovery else set()
    lines += _servers(cell, names, base, by_identity=identity)
    lines += _wire_lines(adopted, notes, unwired, desired, actual, hints=hints)
    lines += _settings(base, set(desired.endpoints))
    if discovery:
        lines += ["discovery:", f"  servers: {_flow(list(discovery))}"]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------- names


def _endpoint_order(endpoint: str) -> tuple[str, int, str, str]:
    text = normalise_endpoint(endpoint)
    try:
        parts = urlsplit(text)
        port = parts.port or 0
    except ValueError:
        return (text, 0, "", text)
    return (parts.hostname or "", port, parts.path, text)


def _stem(server: Server) -> str:
    for actor in sorted(server.actors, key=lambda a: a.browse_path):
        parts = [p for p in actor.browse_path.split("/") if p]
        if parts[:1] == ["Objects"]:
            parts = parts[1:]
        while len(parts) > 1 and parts[0] in _CONTAINERS:
            parts = parts[1:]
        for text in (parts[0] if parts else "", actor.display_name):
            stem = _clean(text)
            if stem:
                return stem
    return "server"


def _clean(text: str) -> str:
    """``text`` as a spec name: lower-case, ``[a-z0-9_.-]``, starting with a letter or digit."""
    cleaned = re.sub(r"[^a-z0-9_.-]+", "-", text.lower())
    return re.sub(r"^[^a-z0-9]+", "", cleaned).rstrip("-_.")


# ------------------------------------------------------------------------- wires


def desired_of_cell(cell: Cell, names: Mapping[str, str], base: WiringSpec | None) -> Desired:
    """Every server of ``cell`` under its name in ``names`` (``server_names``), no wires,
    prune off; ``base``'s capability overrides and compatibility kept. What ``advise`` and
    the candidate index need to judge a cell that has no spec of its own."""
    endpoints = {
        names[normalise_endpoint(s.endpoint)]: normalise_endpoint(s.endpoint) for s in cell.servers
    }
    if base is None:
        return Desired(endpoints=endpoints, prune=False)
    return replace(desired_from_spec(base), endpoints=endpoints, wires=(), prune=False)


def _wires(desired: Desired, actual: Actual) -> tuple[list[tuple[Ref, Ref]], list[str], list[Ref]]:
    """The wires to write, why the other listed wires are not written, the unwired consumers."""
    adopted: list[tuple[Ref, Ref]] = []
    notes: list[str] = []
    unwired: list[Ref] = []
    users: dict[Ref, int] = {}
    for ref, facts in sorted(actual.capabilities.items()):
        if facts.provided or ref.server in actual.down:
            continue
        listed = actual.listed(ref)
        if not listed:
            unwired.append(ref)
            continue
        if len(listed) > 1:
            notes.append(f"{ref} lists {len(listed)} wires; a required capability has one")
            continue
        remote = listed[0]
        provider = actual.resolve(remote)
        target = actual.capabilities.get(provider) if provider else None
        if provider is None or target is None:
            notes.append(
                f"{ref} is wired to {remote.capability_id} at {remote.endpoint} {remote.node_id},"
                " where no exported server has it (export that server too, or rewire)"
            )
            continue
        if not target.provided:
            notes.append(f"{ref} is wired to {provider}, which is required too")
            continue
        if not desired.types_compatible(facts.type, target.type):
            notes.append(
                f"{ref} ({facts.type}) is wired to {provider} ({target.type}): declare the"
                " types compatible (compatibility:) to adopt it"
            )
            continue
        limit = desired.max_consumers.get(provider)
        if limit is not None and users.get(provider, 0) >= limit:
            notes.append(
                f"{ref} is wired to {provider}, which capabilities.{provider}.maxConsumers"
                f" limits to {limit} consumer(s)"
            )
            continue
        users[provider] = users.get(provider, 0) + 1
        adopted.append((ref, provider))
    return adopted, notes, unwired


def _wire_lines(
    adopted: list[tuple[Ref, Ref]],
    notes: list[str],
    unwired: list[Ref],
    desired: Desired,
    actual: Actual,
    *,
    hints: bool,
) -> list[str]:
    lines = ["wires:" if adopted else "wires: []"]
    width = max((len(_scalar(str(c))) for c, _ in adopted), default=0) + 1
    lines += [
        f"  - {{required: {(_scalar(str(c)) + ',').ljust(width)} provided: {_scalar(str(p))}}}"
        for c, p in adopted
    ]
    if notes:
        lines.append(
            "  # Listed by the cell but not written here (plan reports them; prune is off):"
        )
        lines += [f"  #   {_comment(note)}" for note in notes]
    if unwired and hints:
        where = "" if adopted else " (in place of [] above)"
        lines.append(
            f"  # Not wired: uncomment a line to wire it{where}; best compatible provider first."
        )
        index = candidate_index(desired, actual)
        for ref in unwired:
            lines += _hint(ref, index, actual)
    elif unwired:
        lines.append(f"  # Not wired: {', '.join(_comment(str(r)) for r in unwired)}")
    return lines


def _hint(consumer: Ref, index: CandidateIndex, actual: Actual) -> list[str]:
    found = index.candidates(consumer)
    manual = "" if actual.capabilities[consumer].rewire else "; no Wiring endpoint: wire by hand"
    if not found:
        return [f"  # {_comment(str(consumer))}: no compatible provider has room{manual}"]
    best, others = found[0], found[1:]
    wire = f"{{required: {_scalar(str(consumer))}, provided: {_scalar(str(best.provider))}}}"
    lines = [f"  # - {wire}  # {_comment(_candidate_text(best) + manual)}"]
    named = [f"{c.provider} ({_candidate_text(c)})" for c in others[: SHOWN - 1]]
    if len(others) > len(named):
        named.append(f"and {len(others) - len(named)} more")
    for start in range(0, len(named), _PER_LINE):
        lead = "or:" if start == 0 else "   "
        text = ", ".join(named[start : start + _PER_LINE])
        lines.append(
            f"  #     {lead} {_comment(text)}{',' if start + _PER_LINE < len(named) else ''}"
        )
    return lines


def _candidate_text(candidate: Candidate) -> str:
    room = "unlimited" if candidate.free is None else f"{candidate.free} free"
    return room if candidate.exact else f"{room}, compatible type {candidate.type}"


# ------------------------------------------------------------------------- the rest


def _header(cell: Cell, name: str, wires: int, unadopted: int, unwired: int) -> list[str]:
    counts = [_count(len(cell.servers), "server"), _count(wires, "wire")]
    if unadopted:
        counts.append(f"{_count(unadopted, 'listed wire')} not written (see wires:)")
    lines = [
        f"# The wiring of cell {_comment(name)} as `wired export` found it: {', '.join(counts)};",
        f"# {_count(unwired, 'required capability', 'required capabilities')} not wired."
        " Review it (the names are yours to change), then",
        "# `wired plan` it (expect no changes) and `wired run` it. prune is off: wires this",
        "# file does not name are reported, never removed.",
    ]
    findings = [f for f in cell.findings if f.kind is not FindingKind.UNWIRED_REQUIRED]
    if findings:
        lines.append("#")
        lines.append("# Discovery found (plan may show changes for these):")
        lines += [f"#   - {_comment(f.message)}" for f in findings]
    return lines


def _count(number: int, one: str, many: str = "") -> str:
    return f"{number} {one if number == 1 else (many or one + 's')}"


def _servers(
    cell: Cell, names: Mapping[str, str], base: WiringSpec | None, *, by_identity: set[str]
) -> list[str]:
    entries = {normalise_endpoint(s.endpoint): s for s in base.servers.values()} if base else {}
    stating: dict[str, int] = {}
    for server in cell.servers:
        if server.application_uri:
            stating[server.application_uri] = stating.get(server.application_uri, 0) + 1
    rows: list[tuple[str, str, str]] = []
    for server in _in_order(cell.servers, base):
        key = normalise_endpoint(server.endpoint)
        entry = entries.get(key)
        fields: dict[str, Any] = (
            entry.model_dump(mode="json", by_alias=True, exclude_defaults=True)
            if entry is not None
            else {"endpoint": server.endpoint}
        )
        about = _about(server)
        uri = server.application_uri
        if uri and "applicationUri" not in fields:
            # Pinned from the first day: a server that later answers as another is refused.
            if stating[uri] == 1:
                fields = {"endpoint": fields.pop("endpoint"), "applicationUri": uri, **fields}
            else:
                about += f"; not pinned: {stating[uri]} servers state {uri}"
        if key in by_identity and uri and stating[uri] == 1:
            fields.pop("endpoint", None)  # found through the discovery servers where it is
            fields = {"applicationUri": uri, **fields}
            about += f"; now at {server.endpoint}"
        rows.append((_scalar(names[key]) + ":", _flow(fields), about))
    width = max(len(key) for key, _, _ in rows)
    lines = ["servers:"]
    lines += [f"  {key.ljust(width)} {value}  # {_comment(about)}" for key, value, about in rows]
    return lines


def _in_order(servers: Iterable[Server], base: WiringSpec | None) -> list[Server]:
    """The base spec's servers in its order, then the others in endpoint order."""
    listed = [normalise_endpoint(s.endpoint) for s in base.servers.values()] if base else []
    rank = {endpoint: index for index, endpoint in enumerate(listed)}

    def key(server: Server) -> tuple[int, tuple[str, int, str, str]]:
        endpoint = normalise_endpoint(server.endpoint)
        return (rank.get(endpoint, len(rank)), _endpoint_order(endpoint))

    return sorted(servers, key=key)


def _about(server: Server) -> str:
    if not server.reachable:
        return f"did not answer: {server.error or 'no reason given'}"
    paths = [a.browse_path.removeprefix("/Objects/") for a in server.actors]
    about = ", ".join(paths[:3]) + (f" and {len(paths) - 3} more" if len(paths) > 3 else "")
    if server.truncated:
        about += "; discovery stopped at its node limit: capabilities may be missing"
    return about or "no actors found"


def _settings(base: WiringSpec | None, servers: set[str]) -> list[str]:
    lines: list[str] = []
    overrides = {
        ref: o
        for ref, o in (base.capabilities if base else {}).items()
        if Ref.parse(ref).server in servers
    }
    if overrides:
        lines.append("capabilities:")
        lines += [
            f"  {_scalar(ref)}: {_flow(o.model_dump(mode='json', by_alias=True))}"
            for ref, o in overrides.items()
        ]
    if base and base.compatibility:
        lines.append("compatibility:")
        lines += [
            f"  - {_flow(c.model_dump(mode='json', by_alias=True))}" for c in base.compatibility
        ]
    resync = base.policy.resync if base else Policy().resync
    lines += [
        "policy:",
        "  prune: false   # report wires this file does not name; never remove them",
        f"  resync: {_scalar(resync)}",
    ]
    return lines


def _flow(value: Mapping[str, Any] | Iterable[Any] | str | bool | int | float | None) -> str:
    """A value as YAML flow text: ``{a: 1, b: [x, y]}``."""
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{_scalar(str(k))}: {_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, int | float):
        return str(value)
    if isinstance(value, str):
        return _scalar(value)
    return "[" + ", ".join(_flow(v) for v in value) + "]"


def _scalar(text: str) -> str:
    """``text`` as a YAML string: plain when it cannot be read as anything else, else quoted."""
    plain = _PLAIN.fullmatch(text) and not _NUMBER_LIKE.fullmatch(text)
    if plain and text.lower() not in _NOT_PLAIN:
        return text
    return json.dumps(text)  # a JSON string is a YAML double-quoted scalar


def _comment(text: str) -> str:
    """``text`` on one comment line."""
    return " ".join(text.split())
