"""NodeIds compared as nodes: ``canonical_node_id`` through a server's namespace array."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from wired.model.addressing import STANDARD_NAMESPACE, canonical_node_id

NAMESPACES = (STANDARD_NAMESPACE, "urn:freeopcua:python:server", "urn:wired:opcua:types")


def test_index_and_uri_forms_of_one_node_are_equal() -> None:
    """``ns=2;s=x`` and ``nsu=<entry 2>;s=x`` give the same canonical text, the URI form."""
    by_index = canonical_node_id("ns=2;s=capability/GripServer", NAMESPACES)
    by_uri = canonical_node_id("nsu=urn:wired:opcua:types;s=capability/GripServer", NAMESPACES)
    assert by_index == by_uri == "nsu=urn:wired:opcua:types;s=capability/GripServer"


def test_numeric_identifiers_are_resolved_like_strings() -> None:
    """``ns=1;i=7`` and ``nsu=<entry 1>;i=7`` are one node too."""
    assert canonical_node_id("ns=1;i=7", NAMESPACES) == "nsu=urn:freeopcua:python:server;i=7"
    assert canonical_node_id("nsu=urn:freeopcua:python:server;i=7", NAMESPACES) == (
        "nsu=urn:freeopcua:python:server;i=7"
    )


def test_namespace_zero_is_written_without_a_prefix() -> None:
    """``i=85``, ``ns=0;i=85`` and ``nsu=http://opcfoundation.org/UA/;i=85`` are all ``i=85``."""
    for text in ("i=85", "ns=0;i=85", f"nsu={STANDARD_NAMESPACE};i=85", "  ns=0;i=85 "):
        assert canonical_node_id(text, NAMESPACES) == "i=85"
    assert canonical_node_id("ns=0;i=85", ()) == "i=85"


def test_an_index_outside_the_array_is_kept_as_written() -> None:
    """An index the server does not have stays ``ns=<i>;``: it matches no discovered node."""
    assert canonical_node_id("ns=7;s=x", NAMESPACES) == "ns=7;s=x"
    assert canonical_node_id(" ns=2;s=x ", ()) == "ns=2;s=x"


def test_an_unknown_uri_is_kept_as_written() -> None:
    """A URI the array lacks stays as it is and differs from every index form."""
    text = "nsu=urn:nobody:here;s=x"
    assert canonical_node_id(text, NAMESPACES) == text
    assert all(canonical_node_id(f"ns={i};s=x", NAMESPACES) != text for i in range(4))


def test_a_semicolon_in_a_uri_round_trips_percent_encoded() -> None:
    """A URI with ``;`` is written ``%3B`` and matches the index form of its entry."""
    namespaces = (STANDARD_NAMESPACE, "urn:odd;uri")
    assert canonical_node_id("ns=1;s=x", namespaces) == "nsu=urn:odd%3Buri;s=x"
    assert canonical_node_id("nsu=urn:odd%3buri;s=x", namespaces) == "nsu=urn:odd%3Buri;s=x"


def test_string_identifiers_keep_their_semicolons() -> None:
    """Only the namespace prefix is rewritten: ``s=a;b=c`` stays whole."""
    assert canonical_node_id("ns=2;s=a;b=c", NAMESPACES) == "nsu=urn:wired:opcua:types;s=a;b=c"


@given(
    st.lists(st.text(alphabet="abcdefgh:/.", min_size=1, max_size=12), min_size=1, max_size=6),
    st.data(),
)
def test_canonical_form_is_idempotent_and_equal_for_both_spellings(
    uris: list[str], data: st.DataObject
) -> None:
    """For any array, both spellings of a node agree, and canonicalising twice changes nothing."""
    namespaces = (STANDARD_NAMESPACE, *dict.fromkeys(uris))
    index = data.draw(st.integers(min_value=1, max_value=len(namespaces) - 1))
    identifier = data.draw(
        st.sampled_from(["s=x", "i=5", "s=a;b", "g=00000000-0000-0000-0000-000000000000"])
    )
    by_index = canonical_node_id(f"ns={index};{identifier}", namespaces)
    by_uri = canonical_node_id(f"nsu={namespaces[index]};{identifier}", namespaces)
    assert by_index == by_uri
    assert canonical_node_id(by_index, namespaces) == by_index
