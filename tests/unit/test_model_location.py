"""Locating machines by identity: what discovery servers say, placed strictly or not at all."""

from __future__ import annotations

import textwrap

import pytest

from wired.model.location import (
    AMBIGUOUS,
    DISCOVERY_DOWN,
    NOT_REGISTERED,
    Answer,
    Location,
    Registration,
    is_placeholder,
    locate,
)
from wired.spec import SpecRejected, load_spec_bytes
from wired.spec.placement import place

LDS1, LDS2 = "opc.tcp://lds1:4840", "opc.tcp://lds2:4840"
P1 = "urn:wired:plotter1"


def listed(uri: str, *urls: str, lds: bool = False) -> Registration:
    return Registration(uri, tuple(urls), discovery_server=lds)


def test_one_listing_places_the_machine_at_its_normalised_endpoint() -> None:
    """A machine one discovery server lists is at its first opc.tcp URL, normalised."""
    answers = [Answer(LDS1, (listed(P1, "http://x:80", "opc.tcp://Host-A:4843/"),))]
    assert locate([P1], answers) == {P1: Location("opc.tcp://host-a:4843", sources=(LDS1,))}


def test_two_endpoints_for_one_uri_place_it_nowhere() -> None:
    """Two discovery servers that list one ApplicationUri at two endpoints leave it unplaced,
    naming both; the same endpoint from both is agreement."""
    split = [
        Answer(LDS1, (listed(P1, "opc.tcp://a:1"),)),
        Answer(LDS2, (listed(P1, "opc.tcp://b:1"),)),
    ]
    [found] = locate([P1], split).values()
    assert found.endpoint is None
    assert found.cause is not None
    assert found.cause.startswith(AMBIGUOUS)
    assert "opc.tcp://a:1" in found.cause
    assert "opc.tcp://b:1" in found.cause
    agree = [
        Answer(LDS1, (listed(P1, "opc.tcp://a:1"),)),
        Answer(LDS2, (listed(P1, "opc.tcp://A:1/"),)),
    ]
    assert locate([P1], agree)[P1] == Location("opc.tcp://a:1", sources=(LDS1, LDS2))


def test_one_answer_listing_a_uri_twice_is_ambiguous() -> None:
    """One discovery server listing one ApplicationUri at two endpoints places it nowhere."""
    answers = [Answer(LDS1, (listed(P1, "opc.tcp://a:1"), listed(P1, "opc.tcp://b:1")))]
    assert (locate([P1], answers)[P1].cause or "").startswith(AMBIGUOUS)


def test_a_discovery_server_listing_itself_is_never_a_machine() -> None:
    """The LDS's own entry (DiscoveryServer) is not taken for a machine of that URI."""
    answers = [Answer(LDS1, (listed(P1, "opc.tcp://lds1:4840", lds=True),))]
    assert (locate([P1], answers)[P1].cause or "").startswith(NOT_REGISTERED)


def test_an_unknown_machine_is_not_registered_naming_who_was_asked() -> None:
    """No listing: NotRegistered, naming every discovery server asked."""
    cause = locate([P1], [Answer(LDS1), Answer(LDS2)])[P1].cause or ""
    assert cause.startswith(NOT_REGISTERED)
    assert LDS1 in cause
    assert LDS2 in cause


def test_a_listing_without_an_opc_tcp_url_is_said() -> None:
    """A machine listed only at http URLs cannot be reached: said, not guessed."""
    cause = locate([P1], [Answer(LDS1, (listed(P1, "https://a:443"),))])[P1].cause or ""
    assert cause.startswith(NOT_REGISTERED)
    assert "without an opc.tcp" in cause


def test_a_silent_discovery_server_keeps_the_last_good_place() -> None:
    """While a discovery server does not answer, a machine found before stays where it was
    (stale); one never found is DiscoveryUnavailable with the reason."""
    before = {P1: Location("opc.tcp://a:1", sources=(LDS1,))}
    silent = [Answer(LDS1, error="no answer within 2 s")]
    kept = locate([P1, "urn:new"], silent, previous=before)
    assert kept[P1] == Location("opc.tcp://a:1", sources=(LDS1,), stale=True)
    assert (kept["urn:new"].cause or "").startswith(DISCOVERY_DOWN)
    assert "no answer within 2 s" in (kept["urn:new"].cause or "")


def test_an_answer_that_drops_a_machine_unplaces_it() -> None:
    """Every discovery server answered and none lists it: it is not kept at its old place."""
    before = {P1: Location("opc.tcp://a:1", sources=(LDS1,))}
    assert locate([P1], [Answer(LDS1)], previous=before)[P1].endpoint is None


SPEC = """\
apiVersion: wired/v1
kind: WiringSpec
metadata: {name: cell}
servers:
  t1: {endpoint: "opc.tcp://127.0.0.1:4841"}
  p1: {applicationUri: "urn:wired:plotter1"}
  p2: {applicationUri: "urn:wired:plotter2"}
wires:
  - {required: t1/NORTH_CLIENT, provided: p1/SyncServer}
discovery: {servers: ["opc.tcp://lds1:4840"]}
"""


def test_placement_fills_endpoints_and_keeps_the_unplaced_apart() -> None:
    """Placed servers get their endpoint; unplaced ones a placeholder and their cause;
    servers not looked up yet are pending; none of the latter two is reachable."""
    spec = load_spec_bytes(SPEC.encode(), source="spec.yaml").spec
    assert place(spec, None).pending == {"p1", "p2"}
    placement = place(
        spec,
        {
            "urn:wired:plotter1": Location("opc.tcp://a:1"),
            "urn:wired:plotter2": Location(cause="x"),
        },
    )
    assert placement.spec.servers["p1"].located == "opc.tcp://a:1"
    assert is_placeholder(placement.spec.servers["p2"].located)
    assert placement.unplaced == {"p2": "x"}
    assert set(placement.reachable) == {"t1", "p1"}


def test_a_machine_placed_at_another_servers_endpoint_is_not_placed() -> None:
    """A server located at the endpoint another server of the spec has is unplaced."""
    spec = load_spec_bytes(SPEC.encode(), source="spec.yaml").spec
    placement = place(
        spec,
        {
            "urn:wired:plotter1": Location("opc.tcp://127.0.0.1:4841"),
            "urn:wired:plotter2": Location("opc.tcp://b:1"),
        },
    )
    assert set(placement.unplaced) == {"p1"}
    assert "'t1'" in placement.unplaced["p1"]
    assert set(placement.located) == {"p2"}


@pytest.mark.parametrize(
    ("server", "message"),
    [
        ("{}", "give an endpoint, or an applicationUri"),
        ("{suspend: true}", "give an endpoint, or an applicationUri"),
    ],
)
def test_a_server_with_neither_endpoint_nor_identity_is_refused(server: str, message: str) -> None:
    """A server entry that gives no way to find it is refused at its place."""
    text = SPEC.replace('p2: {applicationUri: "urn:wired:plotter2"}', f"p2: {server}")
    with pytest.raises(SpecRejected) as caught:
        load_spec_bytes(text.encode(), source="spec.yaml")
    [error] = caught.value.errors
    assert "servers.p2" in str(error)
    assert message in str(error)


def test_identity_without_discovery_servers_is_refused_naming_the_server() -> None:
    """A server by identity only, in a spec without discovery servers, is refused there."""
    text = SPEC.replace('discovery: {servers: ["opc.tcp://lds1:4840"]}\n', "")
    with pytest.raises(SpecRejected) as caught:
        load_spec_bytes(text.encode(), source="spec.yaml")
    messages = [str(e) for e in caught.value.errors]
    assert len(messages) == 2, messages
    assert "servers.p1" in messages[0]
    assert "discovery.servers" in messages[0]
    assert "spec.yaml:6" in messages[0], messages


def test_a_discovery_server_that_is_not_an_endpoint_is_refused() -> None:
    """discovery.servers entries are opc.tcp endpoints; a typo is named by its place."""
    text = SPEC.replace('"opc.tcp://lds1:4840"', '"lds1:4840"')
    with pytest.raises(SpecRejected) as caught:
        load_spec_bytes(textwrap.dedent(text).encode(), source="spec.yaml")
    assert "discovery.servers[0]" in str(caught.value), caught.value
