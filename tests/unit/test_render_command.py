"""``wired discover`` as a Python function: arguments, formats and exit codes, no sockets."""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from typing import Any

import pytest

from wired.commands import discover as command
from wired.contract import Dialect, Native
from wired.model import Cell, ServerScan, Value, analyse
from wired.model.scan import ScannedActor, ScannedCapability


def cell_of(*, unreachable: bool = False, unwired: bool = False) -> Cell:
    """One server with one provided (or required, unwired) capability, maybe one down."""
    capability = ScannedCapability(
        node_id="ns=2;s=C",
        browse_path=("Objects", "A", "Capabilities", "C"),
        actor_node_id="ns=2;s=A",
        dialect=Dialect.NATIVE,
        properties={
            Native.ID: Value(type="String", value="C"),
            Native.TYPE: Value(type="String", value="urn:t:1"),
            Native.PROVIDED: Value(type="Boolean", value=not unwired),
        },
    )
    scans = [
        ServerScan(
            endpoint="opc.tcp://a:1",
            actors=(ScannedActor("ns=2;s=A", ("Objects", "A"), "A"),),
            capabilities=(capability,),
        )
    ]
    if unreachable:
        scans.append(ServerScan(endpoint="opc.tcp://b:1", error="connection refused"))
    return analyse(scans)


def run(
    monkeypatch: pytest.MonkeyPatch, argv: list[str], cell: Cell | None = None, **kw: Any
) -> tuple[int, str, str, list[Sequence[str]]]:
    """Run discover_main with a fake discovery; (exit code, stdout, stderr, endpoints asked)."""
    asked: list[Sequence[str]] = []

    async def fake(endpoints: Sequence[str], **_: Any) -> Cell:
        asked.append(list(endpoints))
        return cell or cell_of()

    monkeypatch.setattr(command, "discover", fake)
    out, err = io.StringIO(), io.StringIO()
    code = command.discover_main(argv, stdout=out, stderr=err, **kw)
    return code, out.getvalue(), err.getvalue(), asked


def test_clean_cell_exits_zero_with_a_plain_tree(monkeypatch: pytest.MonkeyPatch) -> None:
    """Nothing wrong: exit 0 and an uncoloured tree (the output is not a terminal)."""
    code, out, _, asked = run(monkeypatch, ["opc.tcp://a:1"])
    assert code == command.EXIT_OK
    assert out.startswith("a  opc.tcp://a:1  (1 actor, 1 capability)")  # named, then where
    assert "\033[" not in out
    assert asked == [["opc.tcp://a:1"]]


def test_findings_exit_two_and_unreachable_exits_three(monkeypatch: pytest.MonkeyPatch) -> None:
    """Findings give 2; an unreachable server gives 3, even with other findings."""
    assert run(monkeypatch, ["x"], cell_of(unwired=True))[0] == command.EXIT_FINDINGS
    both = cell_of(unwired=True, unreachable=True)
    assert run(monkeypatch, ["x"], both)[0] == command.EXIT_UNREACHABLE


def test_json_flag_prints_the_versioned_document(monkeypatch: pytest.MonkeyPatch) -> None:
    """--json (like --format json) prints the wired.discovery/v1 document."""
    for argv in (["x", "--json"], ["x", "--format", "json"]):
        out = run(monkeypatch, argv)[1]
        assert json.loads(out)["schema"] == "wired.discovery/v1"


@pytest.mark.parametrize(("fmt", "start"), [("dot", "digraph cell {"), ("mermaid", "flowchart LR")])
def test_graph_formats_print_their_source(
    monkeypatch: pytest.MonkeyPatch, fmt: str, start: str
) -> None:
    """--format dot and --format mermaid print graph sources."""
    assert run(monkeypatch, ["x", "--format", fmt])[1].startswith(start)


@pytest.mark.parametrize(
    "argv",
    [[], ["x", "--json", "--format", "dot"], ["x", "--timeout", "0"], ["x", "--format", "png"]],
)
def test_bad_arguments_exit_one_not_two(monkeypatch: pytest.MonkeyPatch, argv: list[str]) -> None:
    """Usage errors exit 1, so that 2 always means findings."""
    code, _, err, asked = run(monkeypatch, argv)
    assert code == command.EXIT_ERROR
    assert "error" in err
    assert asked == []


def test_spec_needs_its_hook_and_adds_its_endpoints(monkeypatch: pytest.MonkeyPatch) -> None:
    """--spec is refused until the spec package supplies the hook, then adds its servers."""
    assert run(monkeypatch, ["--spec", "cell.yaml"])[0] == command.EXIT_ERROR
    code, _, _, asked = run(
        monkeypatch, ["x", "--spec", "cell.yaml"], spec_endpoints=lambda path: [f"{path}:e"]
    )
    assert code == command.EXIT_OK
    assert asked == [["x", "cell.yaml:e"]]


def test_svg_without_graphviz_exits_one_with_advice(monkeypatch: pytest.MonkeyPatch) -> None:
    """--format svg without Graphviz says how to install it and exits 1."""
    monkeypatch.setattr("wired.render.svg.shutil.which", lambda program: None)
    code, out, err, _ = run(monkeypatch, ["x", "--format", "svg"])
    assert code == command.EXIT_ERROR
    assert out == ""
    assert "apt-get install graphviz" in err


def test_options_reach_discovery(monkeypatch: pytest.MonkeyPatch) -> None:
    """--timeout, --concurrency and --max-nodes become the discovery options."""
    seen: dict[str, Any] = {}

    async def fake(endpoints: Sequence[str], **kw: Any) -> Cell:
        seen.update(kw)
        return cell_of()

    monkeypatch.setattr(command, "discover", fake)
    argv = ["x", "--timeout", "2.5", "--concurrency", "3", "--max-nodes", "99"]
    command.discover_main(argv, stdout=io.StringIO())
    options = seen["options"]
    assert (options.timeout, options.concurrency, options.max_nodes) == (2.5, 3, 99)
