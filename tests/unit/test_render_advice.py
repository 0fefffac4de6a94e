"""Compatible providers in ``wired discover``: computed from a hand-built cell, in tree and JSON."""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from typing import Any

import pytest

from wired.commands import discover as command
from wired.contract import Dialect
from wired.model.cell import (
    Actor,
    Capability,
    Cell,
    CompatibleProviders,
    ListedWire,
    ProviderChoice,
    Server,
    Summary,
    WiringEndpoint,
)
from wired.render import json_schema, parse_json, render_json, render_tree
from wired.render.cell_advice import compatible_providers
from wired.spec import WiringSpec, load_spec_bytes

SYNC = "urn:test:sync"
OTHER = "urn:test:other"
HEADING = "Unwired required capabilities and providers they could use (best first):"


def url(host: str) -> str:
    return f"opc.tcp://{host}:4840"


def capability(
    cap_id: str,
    *,
    provided: bool,
    type_: str = SYNC,
    max_wirings: int | None = 1,
    to: tuple[str, str] | None = None,
) -> Capability:
    """A native capability; ``to``: (host, capability Id) it lists a wire to."""
    wires: tuple[ListedWire, ...] = ()
    if to is not None:
        wires = (
            ListedWire(
                remote_capability_id=to[1],
                remote_endpoint=url(to[0]),
                remote_node_id=f"ns=2;s={to[1]}",
                node_id=f"ns=2;s={cap_id}/Wirings/1",
                browse_path=f"/x/{cap_id}/Wirings/1",
            ),
        )
    return Capability(
        id=cap_id,
        type=type_,
        provided=provided,
        max_wirings=max_wirings if provided else None,
        dialect=Dialect.NATIVE,
        node_id=f"ns=2;s={cap_id}",
        browse_path=f"/x/{cap_id}",
        wires=wires,
    )


def server(host: str, path: str, *caps: Capability) -> Server:
    """A server with one rewirable actor at ``path``."""
    actor = Actor(
        node_id=f"ns=2;s={host}",
        browse_path=path,
        display_name=path.rsplit("/", 1)[-1],
        capabilities=caps,
        wiring=WiringEndpoint(capability_id=None, methods=("SetWiring",)),
    )
    return Server(endpoint=url(host), reachable=True, actors=(actor,))


def cell(*servers: Server) -> Cell:
    summary = Summary(
        servers=len(servers), reachable=len(servers), actors=0, capabilities=0, wires=0, findings=0
    )
    return Cell(servers=servers, summary=summary)


def lab(*extra: Server) -> Cell:
    """A turntable whose SOUTH side uses exclusive plotter p1; its NORTH side is unwired.

    Plotter p2 is free; the turntable's own EAST_SERVER is of the same type.
    """
    return cell(
        server(
            "t1",
            "/Objects/Turntable",
            capability("NORTH_CLIENT", provided=False),
            capability("SOUTH_CLIENT", provided=False, to=("p1", "SyncServer")),
            capability("EAST_SERVER", provided=True),
        ),
        server("p1", "/Objects/Plotter", capability("SyncServer", provided=True)),
        server("p2", "/Objects/Plotter", capability("SyncServer", provided=True)),
        *extra,
    )


def spec(text: str) -> WiringSpec:
    return load_spec_bytes(text.encode(), source="cell.yaml").spec


SPEC = f"""
apiVersion: wired/v1
kind: WiringSpec
metadata: {{name: lab}}
servers:
  tt: {{endpoint: "{url("t1")}"}}
  left: {{endpoint: "{url("p1")}"}}
  right: {{endpoint: "{url("p2")}"}}
  out: {{endpoint: "{url("o1")}"}}
wires: []
compatibility:
  - {{type: "{SYNC}", compatibleWith: ["{OTHER}"]}}
"""


def output_station() -> Server:
    """A provider of another type, unlimited: only a spec's compatibility makes it a choice."""
    return server(
        "o1",
        "/Objects/Output",
        capability("SyncServer", provided=True, type_=OTHER, max_wirings=None),
    )


# ------------------------------------------------------------------------- the advice


def test_an_unwired_side_gets_the_free_provider_not_the_taken_one_nor_its_own() -> None:
    """NORTH_CLIENT could use plotter-2 (1 free): not the taken p1, not its own EAST_SERVER."""
    advice = compatible_providers(lab())
    assert [a.capability for a in advice] == ["turntable/NORTH_CLIENT"]
    (north,) = advice
    assert north.endpoint == url("t1")
    assert north.node_id == "ns=2;s=NORTH_CLIENT"
    assert north.providers == (
        ProviderChoice(
            capability="plotter-2/SyncServer",
            endpoint=url("p2"),
            node_id="ns=2;s=SyncServer",
            type=SYNC,
            free=1,
            exact=True,
        ),
    )


def test_a_wired_side_is_not_asked_about() -> None:
    """SOUTH_CLIENT lists a wire, so it gets no advice even though p2 would fit it."""
    assert "turntable/SOUTH_CLIENT" not in {a.capability for a in compatible_providers(lab())}


def test_with_a_spec_its_names_and_declared_compatibility_count() -> None:
    """--spec: the spec's server names, and a declared-compatible provider ranked after exact."""
    advice = compatible_providers(lab(output_station()), base=spec(SPEC))
    (north,) = advice
    assert north.capability == "tt/NORTH_CLIENT"
    assert [(p.capability, p.free, p.exact) for p in north.providers] == [
        ("right/SyncServer", 1, True),
        ("out/SyncServer", None, False),
    ]


def test_without_declared_compatibility_another_type_is_no_choice() -> None:
    """Without a spec the output station's other type is never offered."""
    (north,) = compatible_providers(lab(output_station()))
    assert [p.capability for p in north.providers] == ["plotter-2/SyncServer"]


def test_no_provider_with_room_is_an_entry_with_no_providers() -> None:
    """When the only compatible provider is taken, the capability is listed with no choices."""
    taken = cell(
        server(
            "t1",
            "/Objects/Turntable",
            capability("NORTH_CLIENT", provided=False),
            capability("SOUTH_CLIENT", provided=False, to=("p1", "SyncServer")),
        ),
        server("p1", "/Objects/Plotter", capability("SyncServer", provided=True)),
    )
    (north,) = compatible_providers(taken)
    assert north.capability == "turntable/NORTH_CLIENT"
    assert north.providers == ()


def test_a_server_that_did_not_answer_is_neither_asked_nor_offered() -> None:
    """Nothing of an unreachable server is advised on or suggested."""
    down = Server(endpoint=url("p9"), reachable=False, error="connection refused")
    advice = compatible_providers(lab(down))
    assert all("p9" not in p.endpoint for a in advice for p in a.providers)
    assert [a.capability for a in advice] == ["turntable/NORTH_CLIENT"]


# ------------------------------------------------------------------------- tree and JSON


def test_tree_lists_each_unwired_capability_with_its_providers_before_the_summary() -> None:
    """A heading, the consumer with its endpoint, one provider per line with its room."""
    the_cell = lab(output_station())
    lines = render_tree(the_cell, compatible=compatible_providers(the_cell, base=spec(SPEC)))
    lines_list = lines.splitlines()
    start = lines_list.index(HEADING)
    assert lines_list[start + 1 : start + 4] == [
        f"  tt/NORTH_CLIENT @ {url('t1')}",
        f"    ? right/SyncServer @ {url('p2')}  1 free",
        f"    ? out/SyncServer @ {url('o1')}  unlimited, declared compatible: {OTHER}",
    ]
    assert lines_list[start + 4].startswith("4 servers")  # the summary line comes last
    assert all(len(line) < 100 for line in lines_list[start:])


def test_tree_says_when_no_provider_has_room_and_omits_the_section_when_none_is_unwired() -> None:
    """An entry without providers says so; with nothing to advise there is no heading."""
    entry = CompatibleProviders(
        capability="tt/NORTH_CLIENT", endpoint=url("t1"), node_id="ns=2;s=N", type=SYNC
    )
    lines = render_tree(lab(), compatible=[entry]).splitlines()
    assert lines[lines.index(HEADING) + 2] == "    no compatible provider has room"
    assert HEADING not in render_tree(lab(), compatible=[])
    assert HEADING not in render_tree(lab())  # a cell nobody advised on has no advice


def test_json_carries_the_same_advice_and_round_trips() -> None:
    """The document's compatible field names the same providers, in order, and parses back."""
    the_cell = lab(output_station())
    advice = compatible_providers(the_cell, base=spec(SPEC))
    text = render_json(the_cell, compatible=advice)
    document = json.loads(text)
    assert document["schema"] == "wired.discovery/v1"
    assert document["compatible"] == [
        {
            "capability": "tt/NORTH_CLIENT",
            "endpoint": url("t1"),
            "node_id": "ns=2;s=NORTH_CLIENT",
            "type": SYNC,
            "providers": [
                {
                    "capability": "right/SyncServer",
                    "endpoint": url("p2"),
                    "node_id": "ns=2;s=SyncServer",
                    "type": SYNC,
                    "free": 1,
                    "exact": True,
                },
                {
                    "capability": "out/SyncServer",
                    "endpoint": url("o1"),
                    "node_id": "ns=2;s=SyncServer",
                    "type": OTHER,
                    "free": None,
                    "exact": False,
                },
            ],
        }
    ]
    parsed = parse_json(text)
    assert parsed.compatible == advice
    assert render_tree(parsed) == render_tree(the_cell, compatible=advice)


def test_json_schema_documents_the_new_field() -> None:
    """The schema has compatible, and the existing fields are all still there."""
    properties = json_schema()["properties"]
    assert {"schema", "servers", "wires", "findings", "summary", "compatible"} <= set(properties)
    assert json.loads(render_json(lab()))["compatible"] == []


# ------------------------------------------------------------------------- the command


def run(
    monkeypatch: pytest.MonkeyPatch, argv: list[str], the_cell: Cell, **kw: Any
) -> tuple[int, str, dict[str, Any]]:
    """discover_main over a fake discovery: exit code, stdout, the keywords discovery got."""
    seen: dict[str, Any] = {}

    async def fake(endpoints: Sequence[str], **options: Any) -> Cell:
        seen.update(options)
        return the_cell

    monkeypatch.setattr(command, "discover", fake)
    out = io.StringIO()
    code = command.discover_main(argv, stdout=out, stderr=io.StringIO(), **kw)
    return code, out.getvalue(), seen


def test_discover_prints_the_advice_in_tree_and_json(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without a spec, the tree and --json both name plotter-2 for the unwired side."""
    _, tree, _ = run(monkeypatch, ["x"], lab())
    assert f"    ? plotter-2/SyncServer @ {url('p2')}  1 free" in tree.splitlines()
    _, text, _ = run(monkeypatch, ["x", "--json"], lab())
    (entry,) = json.loads(text)["compatible"]
    assert [p["capability"] for p in entry["providers"]] == ["plotter-2/SyncServer"]


def test_discover_with_a_spec_uses_its_names_and_compatibility(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """--spec: the spec's names in the advice, and its compatible types reach discovery."""
    _, text, seen = run(
        monkeypatch,
        ["--spec", "cell.yaml", "--json"],
        lab(output_station()),
        spec_endpoints=lambda path: [url("t1")],
        spec_document=lambda path: spec(SPEC),
    )
    assert list(seen["compatible_types"]) == [(SYNC, OTHER)]
    (entry,) = json.loads(text)["compatible"]
    assert entry["capability"] == "tt/NORTH_CLIENT"
    assert [p["capability"] for p in entry["providers"]] == ["right/SyncServer", "out/SyncServer"]
