"""The spec's optional ``group`` per server (the page's layout hint): valid names load, others
are refused at their line."""

from __future__ import annotations

import pytest

from wired.spec import SpecRejected, load_spec_bytes

SPEC = """\
apiVersion: wired/v1
kind: WiringSpec
metadata: {{name: line}}
servers:
  turntable1: {{endpoint: "opc.tcp://127.0.0.1:4841", group: {group}}}
  plotter1:   {{endpoint: "opc.tcp://127.0.0.1:4843"}}
"""


def test_a_server_group_loads_and_an_unnamed_server_has_none() -> None:
    """``group: cell-3`` is kept on its server; a server without one has None."""
    loaded = load_spec_bytes(SPEC.format(group="cell-3").encode(), source="spec.yaml")
    assert loaded.spec.servers["turntable1"].group == "cell-3"
    assert loaded.spec.servers["plotter1"].group is None


@pytest.mark.parametrize("group", ['"two words"', "-dash", "[a, b]", "7"])
def test_a_group_that_is_not_a_name_is_refused_at_its_line(group: str) -> None:
    """A group that is not a name (spaces, a leading dash, a list, a number) is an error that
    names servers.turntable1.group and line 5."""
    with pytest.raises(SpecRejected) as caught:
        load_spec_bytes(SPEC.format(group=group).encode(), source="spec.yaml")
    errors = [str(error) for error in caught.value.errors]
    assert len(errors) == 1, errors
    assert "servers.turntable1.group" in errors[0], errors
    assert "spec.yaml:5" in errors[0], errors
