"""``wired discover`` on the running lab cell speaks people's names, in lines that fit.

The simulated lab cell on 127.0.0.1 (ports chosen by the OS), wired by ``wired apply`` as
the shipped spec says minus turntable2's NORTH side (so the tree has a finding and the
compatible-providers listing). Discovery runs in a thread (it has its own event loop)
while the servers run in the test's loop.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.integration.test_discover_advice import discover
from tests.integration.test_export import lab_cell
from wired.render.tree import WIDTH

pytestmark = pytest.mark.timeout(120)

SHIPPED_NAMES = [
    "input1",
    "output1",
    "plotter1",
    "plotter2",
    "plotter3",
    "plotter4",
    "turntable1",
    "turntable2",
]
MADE_NAMES = {
    "inputstation",
    "outputstation",
    "plotter",
    "plotter-2",
    "plotter-3",
    "plotter-4",
    "turntable",
    "turntable-2",
}
_HEAD = re.compile(r"^(\S+)  (opc\.tcp://\S+)  \((\d+) actors?, (\d+) capabilit(?:y|ies)\)$")
_FOOT = re.compile(r"^\d+ servers? \(\d+ reachable\), (\d+) actors?, (\d+) capabilit(?:y|ies), ")


def check_tree(tree: str) -> dict[str, str]:
    """Lines fit and the footer counts what the server lines count; each name's endpoint."""
    lines = tree.splitlines()
    for line in lines:
        body = line.lstrip("│├└─ ")
        indent = len(line) - len(body)
        assert len(line) <= WIDTH or any(indent + len(w) > WIDTH for w in body.split()), line
    heads = [m for m in map(_HEAD.match, lines) if m]
    foot = _FOOT.match(lines[-1])
    assert foot is not None, lines[-1]
    assert sum(int(m[3]) for m in heads) == int(foot[1])
    assert sum(int(m[4]) for m in heads) == int(foot[2])
    return {m[1]: m[2] for m in heads}


async def test_with_the_spec_every_format_names_the_spec_servers(tmp_path: Path) -> None:
    """--spec: tree, JSON and DOT call them turntable1, plotter1...; wires name server/Id."""
    async with lab_cell(tmp_path, omit=("turntable2/NORTH_CLIENT",)) as cell:
        shipped = str(tmp_path / "shipped.yaml")
        _, tree = await discover("--spec", shipped)
        named = check_tree(tree)
        assert sorted(named) == SHIPPED_NAMES
        assert all(named[name] == cell.endpoint(name).rstrip("/") for name in SHIPPED_NAMES)
        assert "   │     -> plotter1/SyncServer  listed by consumer only" in tree.splitlines()
        assert "   │     -> turntable2/WEST_SERVER  listed by both ends" in tree.splitlines()
        assert "[ns=" not in tree
        _, text = await discover("--spec", shipped, "--json")
        servers = json.loads(text)["servers"]
        assert sorted(s["name"] for s in servers) == SHIPPED_NAMES
        assert all(s["endpoint"].startswith("opc.tcp://127.0.0.1:") for s in servers)
        _, dot = await discover("--spec", shipped, "--format", "dot")
        assert 'label="turntable1\\nopc.tcp://127.0.0.1:' in dot
        assert "urn:factory-in-a-box:capability:pallet-sync:1" in dot
        assert dot.count("urn:factory-in-a-box:capability:pallet-sync:1") == 1  # the legend


async def test_without_a_spec_servers_get_the_names_export_makes(tmp_path: Path) -> None:
    """Endpoints only: the names wired export makes, also in the compatible providers."""
    async with lab_cell(tmp_path, omit=("turntable2/NORTH_CLIENT",)) as cell:
        endpoints = [cell.endpoint(machine) for machine in cell.machines]
        _, tree = await discover(*endpoints)
        named = check_tree(tree)
        assert set(named) == MADE_NAMES
        advised = [line.split()[1] for line in tree.splitlines() if line.startswith("    ? ")]
        assert advised
        assert all(a.split("/")[0] in MADE_NAMES for a in advised)
        _, text = await discover(*endpoints, "--json")
        assert {s["name"] for s in json.loads(text)["servers"]} == MADE_NAMES
