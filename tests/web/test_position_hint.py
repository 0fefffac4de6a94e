"""The spec's optional ``position`` per server (the page's plan of the line): a row and a
column, strict; the page's document carries it."""

from __future__ import annotations

from pathlib import Path

import aiohttp
import pytest

from tests.web.fleet import FleetPage
from wired.spec import SpecRejected, load_spec_bytes

SPEC = """\
apiVersion: wired/v1
kind: WiringSpec
metadata: {{name: line}}
servers:
  turntable1: {{endpoint: "opc.tcp://127.0.0.1:4841", position: {position}}}
  plotter1:   {{endpoint: "opc.tcp://127.0.0.1:4843"}}
"""


def test_a_position_loads_and_a_server_without_one_has_none() -> None:
    """``position: {row: 2, column: 5}`` is kept on its server; a server without one has None."""
    loaded = load_spec_bytes(SPEC.format(position="{row: 2, column: 5}").encode(), source="s")
    position = loaded.spec.servers["turntable1"].position
    assert position is not None
    assert (position.row, position.column) == (2, 5)
    assert loaded.spec.servers["plotter1"].position is None


@pytest.mark.parametrize(
    ("position", "said"),
    [
        ('{row: "2", column: 5}', "position.row: must be a whole number"),
        ("{row: true, column: 5}", "position.row: must be a whole number"),
        ("{row: 2.0, column: 5}", "position.row: must be a whole number"),
        ("{row: -1, column: 5}", "position.row: must be at least 0"),
        ("{row: 2, column: 1000}", "position.column: Input should be less than or equal to 999"),
        ("{row: 2}", "position.column: is required"),
        ("{row: 2, column: 5, x: 1}", "position.x: unknown field"),
        ("[2, 5]", "position: must be a mapping"),
    ],
)
def test_a_position_that_is_not_a_row_and_a_column_is_refused_at_its_line(
    position: str, said: str
) -> None:
    """A position with text, a boolean, a fraction, a negative or too large number, a part
    missing or one too many, or a list is one error naming the field at line 5."""
    with pytest.raises(SpecRejected) as caught:
        load_spec_bytes(SPEC.format(position=position).encode(), source="spec.yaml")
    errors = [str(error) for error in caught.value.errors]
    assert len(errors) == 1, errors
    assert f"servers.turntable1.{said}" in errors[0], errors
    assert "spec.yaml:5" in errors[0], errors


async def test_the_cell_document_carries_each_servers_position(tmp_path: Path) -> None:
    """/api/cell gives a hinted server its ``{row, column}`` and the others null."""
    async with (
        FleetPage(tmp_path, copies=2, positions={1: (0, 3)}) as page,
        aiohttp.ClientSession() as session,
        session.get(page.url + "/api/cell") as reply,
    ):
        document = await reply.json()
    positions = {s["name"]: s["position"] for s in document["servers"]}
    assert positions["c001-turntable1"] == {"row": 0, "column": 3}
    assert {name for name, p in positions.items() if p is not None} == {"c001-turntable1"}
