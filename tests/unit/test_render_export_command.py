"""``wired export`` as a Python function: arguments, refusals, writing, exit codes; no sockets."""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

from wired.commands import export as export_command
from wired.contract import Dialect
from wired.model.cell import Actor, Capability, Cell, Server, Summary
from wired.opcua.settings import ConnectionSettings
from wired.spec import load_spec

A, B = "opc.tcp://a:4840", "opc.tcp://b:4840"


def cell_of(*, down: bool = False, truncated: bool = False) -> Cell:
    """Server a with one provided capability; server b down if asked."""
    provided = Capability(
        id="S",
        type="urn:t",
        provided=True,
        dialect=Dialect.NATIVE,
        node_id="ns=2;s=S",
        browse_path="/Objects/Press/S",
    )
    actor = Actor(node_id="ns=2;s=P", browse_path="/Objects/Press", display_name="Press")
    servers = [
        Server(
            endpoint=A,
            reachable=True,
            actors=(actor.model_copy(update={"capabilities": (provided,)}),),
            truncated=truncated,
            nodes_browsed=7,
        )
    ]
    if down:
        servers.append(Server(endpoint=B, reachable=False, error="connection refused"))
    summary = Summary(
        servers=len(servers), reachable=1, actors=1, capabilities=1, wires=0, findings=0
    )
    return Cell(servers=tuple(servers), summary=summary)


def run(
    monkeypatch: pytest.MonkeyPatch, argv: list[str], cell: Cell | None = None, **kw: Any
) -> tuple[int, str, str, list[Sequence[str]], list[Mapping[str, ConnectionSettings]]]:
    """export_main with a fake discovery: code, stdout, stderr, endpoints and settings asked."""
    asked: list[Sequence[str]] = []
    settings: list[Mapping[str, ConnectionSettings]] = []

    async def fake(endpoints: Sequence[str], **options: Any) -> Cell:
        asked.append(list(endpoints))
        settings.append(options.get("settings") or {})
        return cell or cell_of()

    monkeypatch.setattr(export_command, "discover", fake)
    out, err = io.StringIO(), io.StringIO()
    code = export_command.export_main(argv, stdout=out, stderr=err, **kw)
    return code, out.getvalue(), err.getvalue(), asked, settings


def test_a_reachable_cell_is_written_to_stdout_as_a_valid_spec(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """Exit 0, the YAML on stdout (loadable), a one-line summary on stderr."""
    code, out, err, asked, _ = run(monkeypatch, [A, "--name", "line-3"])
    assert (code, asked) == (0, [[A]])
    (tmp_path / "x.yaml").write_text(out, encoding="utf-8")
    spec = load_spec(tmp_path / "x.yaml").spec
    assert (spec.metadata.name, list(spec.servers)) == ("line-3", ["press"])
    assert "1 server and 0 wires written to stdout" in err


def test_an_unreachable_server_writes_nothing_and_exits_3(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A server that did not answer: exit 3, its endpoint and cause said, no file made."""
    target = tmp_path / "cell.yaml"
    code, out, err, _, _ = run(monkeypatch, [A, B, "-o", str(target)], cell_of(down=True))
    assert code == export_command.EXIT_UNREACHABLE
    assert f"{B} did not answer: connection refused" in err
    assert (out, target.exists(), list(tmp_path.iterdir())) == ("", False, [])


def test_a_truncated_scan_is_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """Discovery stopped at the node limit: exit 1, told to raise --max-nodes, nothing written."""
    code, out, err, _, _ = run(monkeypatch, [A], cell_of(truncated=True))
    assert (code, out) == (1, "")
    assert "stopped after 7 nodes: raise --max-nodes" in err


def test_output_file_is_replaced_whole_with_the_usual_mode(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """-o replaces the file (no temporary left behind) with a mode the umask allows (0644)."""
    target = tmp_path / "cell.yaml"
    target.write_text("old\n", encoding="utf-8")
    old = os.umask(0o022)
    try:
        code, out, _, _, _ = run(monkeypatch, [A, "-o", str(target)])
    finally:
        os.umask(old)
    assert (code, out) == (0, "")
    assert target.read_text(encoding="utf-8").startswith("# The wiring of cell cell")
    assert [p.name for p in tmp_path.iterdir()] == ["cell.yaml"]
    assert target.stat().st_mode & 0o777 == 0o644


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        ([], "name at least one ENDPOINT"),
        ([A, "--name", "line 3"], "is not a valid name"),
        ([A, "--timeout", "0"], "must be positive"),
        ([A, "--bogus"], "unrecognized arguments"),
    ],
)
def test_bad_arguments_exit_1(monkeypatch: pytest.MonkeyPatch, argv: list[str], said: str) -> None:
    """Usage errors exit 1 (not argparse's 2) and discover nothing."""
    code, _, err, asked, _ = run(monkeypatch, argv)
    assert (code, asked) == (1, [])
    assert said in err


def test_a_rejected_spec_exits_1_with_its_errors(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """--spec that does not load: exit 1, its located errors printed, nothing discovered."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("apiVersion: wired/v1\nkind: WiringSpec\nprnue: true\n", encoding="utf-8")
    code, _, err, asked, _ = run(monkeypatch, ["--spec", str(bad)])
    assert (code, asked) == (1, [])
    assert f"{bad}:3:1" in err


def test_spec_adds_its_endpoints_names_and_settings(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """--spec: its servers are discovered with its session settings and keep their names."""
    spec = tmp_path / "plant.yaml"
    spec.write_text(
        "apiVersion: wired/v1\nkind: WiringSpec\nmetadata: {name: plant}\n"
        f"servers:\n  press7: {{endpoint: '{A}'}}\n",
        encoding="utf-8",
    )
    secured = {A: ConnectionSettings(username="op")}
    code, out, _, asked, settings = run(
        monkeypatch, ["--spec", str(spec)], spec_settings=lambda path: secured
    )
    assert (code, asked, settings) == (0, [[A]], [secured])
    assert "metadata:\n  name: plant\n" in out
    assert "  press7: {endpoint: " in out
