"""Loading the wiring spec: valid files load; every kind of mistake is named by its place."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wired.spec import SpecRejected, load_spec, load_spec_bytes, parse_duration

ISSUE_EXAMPLE = """\
apiVersion: wired/v1
kind: WiringSpec
metadata: {name: factory-in-a-box}
servers:
  turntable1: {endpoint: "opc.tcp://127.0.0.1:4841"}
  plotter1:   {endpoint: "opc.tcp://127.0.0.1:4843"}
wires:
  - required: turntable1/NORTH_CLIENT     # server name / capability Id
    provided: plotter1/SyncServer
policy:
  prune: true          # remove wires on listed servers that the spec does not name
  resync: 30s
"""


def rejected(text: str) -> list[str]:
    """The error lines of a spec text that must be rejected."""
    with pytest.raises(SpecRejected) as caught:
        load_spec_bytes(textwrap.dedent(text).encode(), source="spec.yaml")
    return [str(error) for error in caught.value.errors]


def with_(extra: str, base: str = ISSUE_EXAMPLE) -> str:
    return base + textwrap.dedent(extra)


def test_the_issue_example_is_valid() -> None:
    """The spec shape given in the issue loads, with its values."""
    loaded = load_spec_bytes(ISSUE_EXAMPLE.encode(), source="spec.yaml")
    assert loaded.spec.metadata.name == "factory-in-a-box"
    assert loaded.spec.wires[0].required == "turntable1/NORTH_CLIENT"
    assert loaded.spec.policy.prune is True
    assert parse_duration(loaded.spec.policy.resync) == 30.0
    assert len(loaded.digest) == 64


def test_shipped_default_spec_is_valid() -> None:
    """config/factory-in-a-box.yaml, the daemon's embedded default, validates."""
    path = Path(__file__).resolve().parents[2] / "config" / "factory-in-a-box.yaml"
    spec = load_spec(path).spec
    assert len(spec.servers) == 8
    assert len(spec.wires) == 8


def test_yaml_syntax_error_names_line_and_column() -> None:
    """A YAML syntax error is reported at its line and column."""
    [error] = rejected("apiVersion: wired/v1\nservers: [a, b\nkind: x\n")
    assert error.startswith("spec.yaml:3:")
    assert "YAML syntax" in error


def test_unknown_key_is_named_with_a_suggestion() -> None:
    """A misspelt key is refused at its own position, with the closest known key."""
    [error] = rejected(ISSUE_EXAMPLE.replace("  prune: true", "  prnue: true"))
    assert error == "spec.yaml:11:3: policy.prnue: unknown field 'prnue' (did you mean 'prune'?)"


def test_wrong_type_is_explained_in_words() -> None:
    """A string where a boolean belongs is refused (strictly), naming the value."""
    [error] = rejected(ISSUE_EXAMPLE.replace("prune: true", 'prune: "yes"'))
    assert error == "spec.yaml:11:10: policy.prune: must be true or false, not 'yes'"


def test_yaml_12_keeps_no_as_text() -> None:
    """YAML 1.2: an unquoted NO is a string, so a boolean field rejects it instead of flipping."""
    [error] = rejected(ISSUE_EXAMPLE.replace("prune: true", "prune: NO"))
    assert "must be true or false, not 'NO'" in error


def test_unknown_server_in_a_wire_is_named_with_a_suggestion() -> None:
    """A wire naming a server the spec does not list points at that wire's field."""
    [error] = rejected(ISSUE_EXAMPLE.replace("required: turntable1/", "required: turntabel1/"))
    assert error == (
        "spec.yaml:8:15: wires[0].required: unknown server 'turntabel1'"
        " (did you mean 'turntable1'?)"
    )


def test_required_capability_listed_twice_is_refused() -> None:
    """A required capability with two wires is an error at the second one."""
    errors = rejected(
        ISSUE_EXAMPLE.replace(
            "policy:",
            "  - required: turntable1/NORTH_CLIENT\n    provided: plotter1/Other\npolicy:",
        )
    )
    assert errors == [
        "spec.yaml:10:15: wires[1].required: turntable1/NORTH_CLIENT is already wired at"
        " wires[0]: a required capability has exactly one wire"
    ]


def test_required_wired_to_required_is_refused() -> None:
    """A capability used as required in one wire cannot be the provider of another."""
    errors = rejected(
        ISSUE_EXAMPLE.replace(
            "policy:",
            "  - required: plotter1/Other\n    provided: turntable1/NORTH_CLIENT\npolicy:",
        )
    )
    assert len(errors) == 1
    assert "wires[1].provided: turntable1/NORTH_CLIENT is required at wires[0]" in errors[0]


def test_exclusive_provider_with_two_consumers_is_refused() -> None:
    """A provider limited to one consumer by the spec cannot be given two."""
    errors = rejected(
        ISSUE_EXAMPLE.replace(
            "policy:",
            "  - required: turntable1/SOUTH_CLIENT\n    provided: plotter1/SyncServer\n"
            "capabilities:\n  plotter1/SyncServer: {maxConsumers: 1}\npolicy:",
        )
    )
    assert errors == [
        "spec.yaml:11:15: wires[1].provided: plotter1/SyncServer serves at most 1 consumer(s)"
        " (capabilities.plotter1/SyncServer.maxConsumers), but wires [0], [1] all use it"
    ]


def test_a_password_in_the_spec_is_refused_with_the_reason() -> None:
    """Secrets never go in the spec: a password key says to use a file or variable instead."""
    [error] = rejected(
        ISSUE_EXAMPLE.replace(
            'plotter1:   {endpoint: "opc.tcp://127.0.0.1:4843"}',
            'plotter1:   {endpoint: "opc.tcp://127.0.0.1:4843",'
            " credentials: {username: wired, password: hunter2}}",
        )
    )
    assert "secrets never go in the spec; use passwordFile or passwordEnv" in error
    assert "hunter2" not in error


def test_missing_fields_and_bad_endpoints_are_each_reported() -> None:
    """Several problems are all reported, in file order."""
    errors = rejected(
        """\
        apiVersion: wired/v2
        kind: WiringSpec
        servers:
          a: {endpoint: "http://x:1"}
        """
    )
    assert errors == [
        "spec.yaml:1:1: metadata: is required but missing",
        "spec.yaml:1:13: apiVersion: must be 'wired/v1', not 'wired/v2'",
        "spec.yaml:4:17: servers.a.endpoint: 'http://x:1' is not an opc.tcp://host:port endpoint",
    ]


def test_non_utf8_bytes_are_located() -> None:
    """Bytes that are not UTF-8 are an error naming the line where they stand."""
    with pytest.raises(SpecRejected) as caught:
        load_spec_bytes(b"apiVersion: wired/v1\nkind: \xff\n", source="spec.yaml")
    [error] = caught.value.errors
    assert str(error) == "spec.yaml:2:7: the file is not UTF-8 text"


def test_missing_file_is_a_rejection_not_a_crash(tmp_path: Path) -> None:
    """A spec path that does not exist is a rejection naming the file."""
    with pytest.raises(SpecRejected) as caught:
        load_spec(tmp_path / "gone.yaml")
    assert "cannot read" in str(caught.value)


def test_deep_nesting_is_refused() -> None:
    """A document nested deeper than the limit is refused, not recursed into."""
    deep = "a: " + "[" * 200 + "]" * 200 + "\n"
    [error] = rejected(deep)
    assert "nested deeper" in error or "YAML syntax" in error


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_any_bytes_load_or_are_rejected_cleanly(raw: bytes) -> None:
    """Whatever the bytes, loading returns a spec or raises SpecRejected: never another error."""
    try:
        load_spec_bytes(raw, source="fuzz.yaml")
    except SpecRejected as rejection:
        assert all(str(e).startswith("fuzz.yaml:") for e in rejection.errors)


yaml_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(max_size=12),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=200, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(["apiVersion", "metadata", "servers", "wires", "x"]), yaml_values
    )
)
def test_structured_garbage_is_rejected_cleanly(document: dict[str, object]) -> None:
    """Well-formed YAML of the wrong shape is rejected with located errors, never a traceback."""
    import json

    try:
        load_spec_bytes(json.dumps(document).encode(), source="fuzz.yaml")
    except SpecRejected as rejection:
        assert rejection.errors
        assert all(str(e).startswith("fuzz.yaml:") for e in rejection.errors)


def test_yaml_merge_keys_load_with_positions() -> None:
    """A spec using an anchor and a merge key (<<: *x) loads, and errors in it are located."""
    text = ISSUE_EXAMPLE.replace(
        '  plotter1:   {endpoint: "opc.tcp://127.0.0.1:4843"}',
        '  plotter1: &common {endpoint: "opc.tcp://127.0.0.1:4843", timeout: 2s}\n'
        '  plotter2:\n    <<: *common\n    endpoint: "opc.tcp://127.0.0.1:4844"',
    )
    loaded = load_spec_bytes(text.encode(), source="spec.yaml")
    assert loaded.spec.servers["plotter2"].endpoint == "opc.tcp://127.0.0.1:4844"
    assert loaded.spec.servers["plotter2"].timeout == "2s"
    broken = text.replace("<<: *common", "<<: *common\n    suspend: maybe")
    [error] = rejected(broken)
    assert error.startswith("spec.yaml:")
    assert "plotter2.suspend: must be true or false" in error


def test_two_servers_pinned_to_one_application_uri_are_refused() -> None:
    """Two servers with the same applicationUri are one machine under two names: refused
    at the second, naming the first."""
    text = ISSUE_EXAMPLE.replace(
        'endpoint: "opc.tcp://127.0.0.1:4841"',
        'endpoint: "opc.tcp://127.0.0.1:4841", applicationUri: "urn:wired:x"',
    ).replace(
        'endpoint: "opc.tcp://127.0.0.1:4843"',
        'endpoint: "opc.tcp://127.0.0.1:4843", applicationUri: "urn:wired:x"',
    )
    errors = rejected(text)
    assert len(errors) == 1, errors
    assert "applicationUri: same applicationUri as server" in errors[0]
