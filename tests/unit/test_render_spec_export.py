"""The exported spec: names, wires adopted or explained, hints; it loads and plans clean."""

from __future__ import annotations

from wired.contract import Dialect
from wired.model.actual import actual_from_cell
from wired.model.cell import Actor, Capability, Cell, ListedWire, Server, Summary, WiringEndpoint
from wired.model.plan import plan
from wired.render.spec_export import render_spec_export, server_names
from wired.spec import WiringSpec, load_spec_bytes
from wired.spec.desired import desired_from_spec

SYNC = "urn:test:sync"
OTHER = "urn:test:other"


def url(host: str) -> str:
    return f"opc.tcp://{host}:4840"


def capability(
    cap_id: str, *, provided: bool, type_: str = SYNC, to: tuple[str, str] | None = None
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
        max_wirings=1 if provided else None,
        dialect=Dialect.NATIVE,
        node_id=f"ns=2;s={cap_id}",
        browse_path=f"/x/{cap_id}",
        wires=wires,
    )


def server(host: str, *caps: Capability, path: str = "", rewirable: bool = False) -> Server:
    """A server with one actor at ``path`` (default ``/Objects/<host>``)."""
    wiring = WiringEndpoint(capability_id=None, methods=("SetWiring",)) if rewirable else None
    actor = Actor(
        node_id=f"ns=2;s={host}",
        browse_path=path or f"/Objects/{host}",
        display_name=(path or host).rsplit("/", 1)[-1],
        capabilities=caps,
        wiring=wiring,
    )
    return Server(endpoint=url(host), reachable=True, actors=(actor,))


def cell(*servers: Server) -> Cell:
    summary = Summary(
        servers=len(servers), reachable=len(servers), actors=0, capabilities=0, wires=0, findings=0
    )
    return Cell(servers=servers, summary=summary)


def loaded(text: str) -> WiringSpec:
    return load_spec_bytes(text.encode(), source="export.yaml").spec


def lab() -> Cell:
    """A turntable wired to one of two exclusive plotters, its other side unwired."""
    return cell(
        server(
            "t1",
            capability("NORTH_CLIENT", provided=False, to=("p1", "SyncServer")),
            capability("SOUTH_CLIENT", provided=False),
            path="/Objects/Turntable/Controller",
            rewirable=True,
        ),
        server("p1", capability("SyncServer", provided=True), path="/Objects/Plotter/Handover"),
        server("p2", capability("SyncServer", provided=True), path="/Objects/Plotter/Handover"),
    )


# ------------------------------------------------------------------------- names


def test_names_come_from_the_machine_object_and_repeat_with_a_number() -> None:
    """Two plotters are plotter and plotter-2 (by endpoint order), the turntable is turntable."""
    names = server_names(lab())
    assert names == {url("p1"): "plotter", url("p2"): "plotter-2", url("t1"): "turntable"}


def test_known_names_are_kept_and_made_names_avoid_them() -> None:
    """A name the spec already has stays, and a made name never takes it."""
    names = server_names(lab(), known={url("p2"): "plotter", "OPC.TCP://T1:4840/": "tt1"})
    assert names == {url("p1"): "plotter-2", url("p2"): "plotter", url("t1"): "tt1"}


def test_made_names_are_lower_case_spec_names() -> None:
    """Odd characters become '-', DI's DeviceSet is skipped, a server without actors is server."""
    odd = server("a", path="/Objects/DeviceSet/Robot Arm #1 (Kuka)")
    bare = Server(endpoint=url("b"), reachable=True)
    names = server_names(cell(odd, bare))
    assert names == {url("a"): "robot-arm-1-kuka", url("b"): "server"}


def test_names_are_the_same_whatever_order_the_servers_were_given_in() -> None:
    """Stable names: the order of the endpoints on the command line does not matter."""
    forward = lab()
    backward = cell(*reversed(forward.servers))
    assert server_names(forward) == server_names(backward)
    assert render_spec_export(forward, name="x") == render_spec_export(backward, name="x")


# ------------------------------------------------------------------------- the spec


def test_the_export_is_a_valid_spec_with_every_wire_and_prune_off() -> None:
    """The text loads; it lists each server, the one wire, and prune false."""
    spec = loaded(render_spec_export(lab(), name="lab"))
    assert spec.metadata.name == "lab"
    assert {n: s.endpoint for n, s in spec.servers.items()} == {
        "plotter": url("p1"),
        "plotter-2": url("p2"),
        "turntable": url("t1"),
    }
    assert [(w.required, w.provided) for w in spec.wires] == [
        ("turntable/NORTH_CLIENT", "plotter/SyncServer")
    ]
    assert spec.policy.prune is False


def test_planning_the_export_against_the_same_cell_changes_nothing() -> None:
    """Round trip in the pure model: the exported spec's plan of the cell has no actions."""
    found = lab()
    desired = desired_from_spec(loaded(render_spec_export(found, name="lab")))
    result = plan(desired, actual_from_cell(found, desired))
    assert result.actions == ()


def test_an_unwired_capability_is_hinted_with_its_best_compatible_provider() -> None:
    """SOUTH_CLIENT is offered plotter-2 (free), not plotter (taken by NORTH_CLIENT)."""
    text = render_spec_export(lab(), name="lab")
    hint = "  # - {required: turntable/SOUTH_CLIENT, provided: plotter-2/SyncServer}  # 1 free"
    assert hint in text.splitlines()
    assert "plotter/SyncServer (" not in text


def test_uncommenting_a_hint_gives_a_valid_spec_that_plans_that_one_wire() -> None:
    """The hint line is a wire: uncommented, the spec loads and its plan adds exactly it."""
    found = lab()
    text = render_spec_export(found, name="lab")
    edited = text.replace(
        "  # - {required: turntable/SOUTH_CLIENT", "  - {required: turntable/SOUTH_CLIENT"
    )
    desired = desired_from_spec(loaded(edited))
    [action] = plan(desired, actual_from_cell(found, desired)).actions
    assert (str(action.target), action.symbol, action.remote and action.remote.endpoint) == (
        "turntable/SOUTH_CLIENT",
        "+",
        url("p2"),
    )


def test_a_provider_without_room_is_said_so() -> None:
    """When no compatible provider has room, the comment says so instead of offering one."""
    found = cell(
        server(
            "t1", capability("A", provided=False, to=("p1", "S")), capability("B", provided=False)
        ),
        server("p1", capability("S", provided=True)),
    )
    text = render_spec_export(found, name="x")
    assert "  # t1/B: no compatible provider has room; no Wiring endpoint: wire by hand" in text


def test_wires_a_spec_cannot_hold_are_explained_not_written() -> None:
    """A wire to an unexported server and one between mismatched types are comments, not wires."""
    found = cell(
        server(
            "t1",
            capability("AWAY", provided=False, to=("elsewhere", "S")),
            capability("ODD", provided=False, to=("p1", "S")),
        ),
        server("p1", capability("S", provided=True, type_=OTHER)),
    )
    text = render_spec_export(found, name="x")
    spec = loaded(text)
    assert spec.wires == []
    assert f"t1/AWAY is wired to S at {url('elsewhere')} ns=2;s=S, where no exported" in text
    assert f"t1/ODD ({SYNC}) is wired to p1/S ({OTHER}): declare the types compatible" in text


def test_odd_capability_ids_are_quoted() -> None:
    """Ids with spaces, colons or a YAML keyword's spelling survive the round trip as text."""
    found = cell(
        server("t1", capability("in: 1 #a", provided=False, to=("p1", "true"))),
        server("p1", capability("true", provided=True)),
    )
    spec = loaded(render_spec_export(found, name="x"))
    assert [(w.required, w.provided) for w in spec.wires] == [("t1/in: 1 #a", "p1/true")]


def test_a_base_spec_gives_names_settings_and_compatibility() -> None:
    """With a spec: its names, settings, overrides and compatibility stay; its wires do not."""
    base = loaded(
        "\n".join(
            [
                "apiVersion: wired/v1",
                "kind: WiringSpec",
                "metadata: {name: plant, labels: {site: x}}",
                "servers:",
                f"  tt: {{endpoint: '{url('t1')}', timeout: 9s,"
                " credentials: {username: op, passwordEnv: PW}}",
                f"  gone: {{endpoint: '{url('z9')}'}}",
                "wires:",
                "  - {required: tt/SOUTH_CLIENT, provided: gone/S}",
                "capabilities:",
                "  gone/S: {maxConsumers: 2}",
                "  tt/ANY: {maxConsumers: 3}",
                "compatibility:",
                f"  - {{type: '{SYNC}', compatibleWith: ['{OTHER}']}}",
                "policy: {prune: true, resync: 1m}",
            ]
        )
        + "\n"
    )
    text = render_spec_export(lab(), name="plant", base=base)
    spec = loaded(text)
    assert set(spec.servers) == {"tt", "plotter", "plotter-2"}
    assert spec.servers["tt"] == base.servers["tt"]
    assert spec.metadata.labels == {"site": "x"}
    assert list(spec.capabilities) == ["tt/ANY"]
    assert spec.compatibility == base.compatibility
    assert (spec.policy.prune, spec.policy.resync) == (False, "1m")
    assert [w.required for w in spec.wires] == ["tt/NORTH_CLIENT"]


def test_each_server_is_pinned_to_the_uri_it_states_unless_another_states_it_too() -> None:
    """A server stating its own ApplicationUri is exported with it (``applicationUri``); two
    that state the same one (a stack's default URI) are not pinned, and the comment says so."""
    t1, p1, p2 = lab().servers
    found = cell(
        t1.model_copy(update={"application_uri": "urn:line:turntable1"}),
        p1.model_copy(update={"application_uri": "urn:stack:default"}),
        p2.model_copy(update={"application_uri": "urn:stack:default"}),
    )
    text = render_spec_export(found, name="lab")
    spec = loaded(text)
    assert {n: s.application_uri for n, s in spec.servers.items()} == {
        "turntable": "urn:line:turntable1",
        "plotter": None,
        "plotter-2": None,
    }
    assert text.count("not pinned: 2 servers state urn:stack:default") == 2
