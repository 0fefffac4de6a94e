"""The controller's cache: a refresh that rebuilds only what changed derives the same wiring
and the same components as deriving the whole cell afresh, whatever the history."""

from __future__ import annotations

from dataclasses import replace

from hypothesis import given, settings
from hypothesis import strategies as st

from wired.contract import Dialect
from wired.controller.cache import CellCache
from wired.model.actual import Actual, actual_from_cell, remember
from wired.model.cell import Actor, Capability, ListedWire, Server, WiringEndpoint
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.keys import component_index
from wired.model.plan import Action, DriftKind, Op

SYNC = "urn:test:sync"
SERVERS = ("t1", "t2", "p1", "p2", "p3")
CLIENTS = ("NORTH", "SOUTH")
ARRAYS = (
    ("http://opcfoundation.org/UA/", "urn:test"),
    ("http://opcfoundation.org/UA/", "urn:other", "urn:test"),
)


def endpoint(name: str) -> str:
    return f"opc.tcp://{name}:4840"


def node(name: str, cap: str, *, uri: bool = False) -> str:
    return f"nsu=urn:test;s={name}.{cap}" if uri else f"ns=1;s={name}.{cap}"


def provider_node(name: str, array: int) -> str:
    """The NodeId a wire names for ``name``'s SyncServer, in the namespace index of
    ``ARRAYS[array]`` (index 1 or 2: the wire means the node only under that array)."""
    index = ARRAYS[array].index("urn:test")
    return f"ns={index};s={name}.Sync"


def server(
    name: str, array: int, wires: dict[str, tuple[str, int] | None], *, bare: bool = False
) -> Server:
    """A turntable (two clients, a Wiring endpoint) or a plotter (one exclusive provider);
    ``wires``: each client's provider and the array its NodeId is written for (None: none);
    a provider named ``ghost`` is at an endpoint the spec does not list. ``bare``: a
    plotter without its capability (not published yet, or removed by an update)."""
    ns = ARRAYS[array].index("urn:test")
    if name.startswith("p"):
        caps = (
            Capability(
                id="Sync",
                type=SYNC,
                provided=True,
                max_wirings=1,
                dialect=Dialect.NATIVE,
                node_id=f"ns={ns};s={name}.Sync",
                browse_path=f"/Objects/{name}/Sync",
            ),
        )
        if bare:
            caps = ()
        wiring = None
    else:
        caps = (
            *(
                Capability(
                    id=side,
                    type=SYNC,
                    provided=False,
                    dialect=Dialect.NATIVE,
                    node_id=f"ns={ns};s={name}.{side}",
                    browse_path=f"/Objects/{name}/{side}",
                    lists_wires=True,
                    wires=()
                    if wires.get(side) is None
                    else (
                        ListedWire(
                            remote_endpoint=endpoint(wires[side][0]),  # type: ignore[index]
                            remote_node_id=provider_node(*wires[side]),  # type: ignore[misc]
                            remote_capability_id="Sync",
                            node_id=f"ns={ns};s={name}.{side}.w",
                            browse_path=f"/Objects/{name}/{side}/Wirings/w",
                        ),
                    ),
                )
                for side in CLIENTS
            ),
            Capability(
                id="Wiring",
                type="urn:wired:wiring",
                provided=True,
                dialect=Dialect.NATIVE,
                node_id=f"ns={ns};s={name}.Wiring",
                browse_path=f"/Objects/{name}/Wiring",
            ),
        )
        wiring = WiringEndpoint(capability_id="Wiring", methods=("ClearWiring", "SetWiring"))
    actor = Actor(
        node_id=f"ns={ns};s={name}",
        browse_path=f"/Objects/{name}",
        display_name=name,
        capabilities=caps,
        wiring=wiring,
    )
    return Server(
        endpoint=endpoint(name), reachable=True, actors=(actor,), namespaces=ARRAYS[array]
    )


DESIRED = Desired(
    endpoints={n: endpoint(n) for n in SERVERS},
    wires=(
        DesiredWire(Ref("t1", "NORTH"), Ref("p1", "Sync")),
        DesiredWire(Ref("t1", "SOUTH"), Ref("p2", "Sync")),
        DesiredWire(Ref("t2", "NORTH"), Ref("p3", "Sync")),
        DesiredWire(Ref("t2", "SOUTH"), Ref("nowhere", "Sync")),  # never resolves
    ),
    prune=True,
)

providers = st.sampled_from(("p1", "p2", "p3", "ghost"))
a_wire = st.one_of(st.none(), st.tuples(providers, st.integers(0, 1)))
scans = st.builds(
    lambda name, array, north, south, bare: (
        "scan",
        name,
        array,
        {"NORTH": north, "SOUTH": south},
        bare,
    ),
    st.sampled_from(SERVERS),
    st.integers(0, 1),
    a_wire,
    a_wire,
    st.booleans(),
)
downs = st.builds(lambda name: ("down", name), st.sampled_from(SERVERS))
assumes = st.builds(
    lambda name, side, target: ("assume", name, side, target),
    st.sampled_from(("t1", "t2")),
    st.sampled_from(CLIENTS),
    st.one_of(st.none(), providers),
)
refreshes = st.just(("refresh",))
steps = st.lists(st.one_of(scans, downs, assumes, refreshes), min_size=1, max_size=30)


def reference(desired: Desired, cache: CellCache, previous: Actual | None) -> Actual:
    """The wiring derived whole from the servers, as before shares were kept."""
    return remember(actual_from_cell(cache.cell(), desired), previous, desired)


def same_wiring(got: Actual, want: Actual) -> None:
    assert dict(got.capabilities) == dict(want.capabilities)
    assert {r: got.listed(r) for r in got.capabilities} == {
        r: want.listed(r) for r in want.capabilities
    }
    assert got.down == want.down
    assert got.remembered == want.remembered
    fresh = Actual(dict(got.capabilities), dict(got.wires), got.down, got.remembered)
    for facts in got.capabilities.values():
        assert got.resolve(facts.remote) == fresh.resolve(facts.remote)
    for ref in got.capabilities:
        for remote in got.listed(ref):
            assert got.resolve(remote) == fresh.resolve(remote), (ref, remote)


def same_components(cache: CellCache, desired: Desired) -> None:
    whole = component_index(desired, cache.actual)
    refs = set(cache.actual.capabilities) | set(desired.governed)
    for ref in refs:
        assert cache.index.of(ref) == whole.of(ref), ref
    assert sorted(map(sorted, cache.index.all())) == sorted(map(sorted, whole.all()))
    assert cache.index.dangling == whole.dangling
    assert cache.index.context == whole.context


@settings(max_examples=150, deadline=None)
@given(steps)
def test_refresh_of_what_changed_equals_the_whole_derivation(
    history: list[tuple[object, ...]],
) -> None:
    """After any history of scans, servers going down, calls assumed and refreshes, the
    snapshot's wiring and components are those of deriving the whole cell afresh."""
    cache = CellCache()
    cache.set_desired(DESIRED)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    cache.refresh()
    expected_previous = cache.actual
    refreshed = 0
    for step in history:
        kind = step[0]
        if kind == "scan":
            _, name, array, wires, bare = step
            cache.update(name, server(name, array, wires, bare=bare))  # type: ignore[arg-type]
        elif kind == "down":
            cache.update(step[1], Server(endpoint=endpoint(step[1]), reachable=False, error="x"))  # type: ignore[arg-type]
        elif kind == "assume":
            _, name, side, target = step
            ref = Ref(name, side)  # type: ignore[arg-type]
            if ref not in cache.actual.capabilities or name in cache.actual.down:
                continue
            remote = None
            if target is not None and Ref(target, "Sync") in cache.actual.capabilities:  # type: ignore[arg-type]
                remote = cache.actual.capabilities[Ref(target, "Sync")].remote  # type: ignore[arg-type]
            facts = cache.actual.capabilities[ref]
            assert facts.rewire is not None
            op = Op.CLEAR if remote is None else Op.SET
            action = Action(op, ref, remote, facts.rewire, "~", DriftKind.MISSING_WIRE, "test")
            cache.assume(action)
            expected_previous = cache.actual  # the last seen includes the call assumed
            continue
        if cache.refresh():
            refreshed += 1
            want = reference(DESIRED, cache, expected_previous)
            # Assumed calls hold until their server's next scan, in both derivations.
            for ref in list(want.capabilities):
                if cache.assumed(ref):
                    want = want.with_wires(ref, cache.actual.listed(ref))
            same_wiring(cache.actual, want)
            same_components(cache, DESIRED)
        expected_previous = cache.actual
    assert cache.refreshes == {"whole": 1, "changed": refreshed}  # only the first was whole


def test_a_scan_rebuilds_only_its_own_share() -> None:
    """A scan of one server makes that server's share again, not the others' (they are the
    same objects as before), and the refresh is of what changed, not whole."""
    cache = CellCache()
    cache.set_desired(DESIRED)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    cache.refresh()
    shares = dict(cache._shares)
    cache.update("t1", server("t1", 0, {"NORTH": ("p1", 0)}))
    cache.refresh()
    assert cache.refreshes == {"whole": 1, "changed": 1}
    assert cache._shares["t1"] is not shares["t1"]
    assert all(cache._shares[n] is shares[n] for n in SERVERS if n != "t1")
    assert cache.actual.resolve(cache.actual.listed(Ref("t1", "NORTH"))[0]) == Ref("p1", "Sync")


def test_a_changed_namespace_array_reads_the_wires_into_it_again() -> None:
    """When a server's namespace array changes, the wires of other servers that point into
    it are read again through the new array: a wire written for the old index no longer
    resolves, one written for the new index does."""
    cache = CellCache()
    cache.set_desired(DESIRED)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    cache.update("t1", server("t1", 0, {"NORTH": ("p1", 0), "SOUTH": ("p1", 1)}))
    cache.refresh()
    north, south = Ref("t1", "NORTH"), Ref("t1", "SOUTH")
    assert cache.actual.consumers(Ref("p1", "Sync")) == {north}
    assert Ref("t1", "SOUTH") not in cache.index.of(Ref("p1", "Sync"))
    cache.update("p1", server("p1", 1, {}))  # p1 restarted: urn:test is now index 2
    cache.refresh()
    assert cache.actual.consumers(Ref("p1", "Sync")) == {south}
    # SOUTH's wire now resolves to p1: it joins p1's component (it was alone with p2's).
    assert Ref("t1", "SOUTH") in cache.index.of(Ref("p1", "Sync"))
    same_components(cache, DESIRED)


def test_a_down_server_is_remembered_until_its_endpoint_moves() -> None:
    """A server that stops answering keeps its last-seen wires in the snapshot (they still
    occupy their providers), and is forgotten when the spec moves it elsewhere."""
    cache = CellCache()
    cache.set_desired(DESIRED)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    cache.update("t1", server("t1", 0, {"NORTH": ("p1", 0)}))
    cache.refresh()
    cache.update("t1", Server(endpoint=endpoint("t1"), reachable=False, error="gone"))
    cache.refresh()
    assert "t1" in cache.actual.remembered
    assert cache.actual.consumers(Ref("p1", "Sync")) == {Ref("t1", "NORTH")}
    moved = replace(DESIRED, endpoints={**DESIRED.endpoints, "t1": "opc.tcp://elsewhere:4840"})
    cache.set_desired(moved)
    cache.refresh()
    assert "t1" not in cache.actual.remembered
    assert cache.actual.consumers(Ref("p1", "Sync")) == frozenset()


def test_a_capability_that_appears_joins_the_wires_that_pointed_at_it() -> None:
    """A wire to a capability its server does not publish yet dangles; when the server's
    next scan shows the capability (the lister not scanned again), the lister joins its
    component: both are one key from then on."""
    cache = CellCache()
    cache.set_desired(DESIRED)
    for name in SERVERS:
        cache.update(name, server(name, 0, {}))
    cache.update("p1", server("p1", 0, {}, bare=True))
    cache.update("t2", server("t2", 0, {"NORTH": ("p1", 0)}))  # not its wire in the spec
    cache.refresh()
    north = Ref("t2", "NORTH")
    assert north not in cache.index.of(Ref("p1", "Sync"))
    cache.update("p1", server("p1", 0, {}))
    cache.refresh()
    assert cache.refreshes["changed"] == 1
    assert north in cache.index.of(Ref("p1", "Sync"))
    same_components(cache, DESIRED)
