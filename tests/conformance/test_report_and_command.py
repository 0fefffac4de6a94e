"""The catalogue, its documentation, the three output forms and the command's arguments."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path
from xml.etree import ElementTree

import pytest

from tests.unit import test_layering
from wired.commands.conformance import conformance_main, exit_code
from wired.conformance.catalogue import Cases, Report, Verdict, failed, not_applicable, passed
from wired.render.conformance_report import render_json, render_junit, render_table

ROOT = Path(__file__).resolve().parents[2]
PURE = ("catalogue.py", "read_side.py", "subjects.py", "answers.py")


def _report() -> Report:
    return Report(
        endpoint="opc.tcp://127.0.0.1:4840",
        results=(
            passed(Cases.UNIQUE_IDS, "3 checked"),
            failed(Cases.REQUIRED_REPLACES, "only B listed", "A@x, B@y", subject="Client"),
            not_applicable(Cases.MAX_WIRINGS, "no MaxWirings"),
        ),
        write=True,
        restored=True,
        restore_note="1 capabilities as found",
    )


def test_case_ids_are_unique() -> None:
    """No two cases of the catalogue share an id (tests/conformance/test_rules.py: their rules)."""
    assert len({c.id for c in Cases.all()}) == len(Cases.all())


def test_pure_modules_import_no_io(monkeypatch: pytest.MonkeyPatch) -> None:
    """The catalogue and verdict modules import neither asyncua, asyncio, sockets nor time."""
    banned = {"asyncua", "asyncio", "socket", "time"}
    for name in PURE:
        imports = test_layering.imports_of(ROOT / "wired/conformance" / name)
        assert not {i.split(".")[0] for i in imports} & banned, name
        assert not any(i.startswith("wired.opcua") for i in imports), name


def test_table_has_a_line_per_case_and_a_summary() -> None:
    """The table shows each verdict with what failed and the rules it breaks, the restore
    and the counts."""
    text = render_table([_report()])
    failing = next(line for line in text.splitlines() if "FAIL" in line)
    assert "FAIL  write.required-replaces [Client]  expected only B listed; got A@x, B@y" in failing
    assert re.search(r"\[IM-\d+(, IM-\d+)*\]$", failing), failing
    assert "n/a   read.max-wirings" in text
    assert "wires restored" in text
    assert "1 passed, 1 failed, 1 not applicable, 0 skipped" in text


def test_json_document_carries_rule_and_verdict() -> None:
    """The JSON document has the schema, a summary, and each result's rule link."""
    document = json.loads(render_json([_report()]))
    assert document["schema"] == "wired.conformance/v1"
    [server] = document["servers"]
    assert server["summary"]["fail"] == 1
    replaces = next(r for r in server["results"] if r["id"] == "write.required-replaces")
    assert replaces["rule_link"] == "docs/information-model.md#im-25"
    assert replaces["verdict"] == "fail"


def test_junit_marks_failures_and_skips() -> None:
    """JUnit XML has a testcase per case: a failure element for a fail, skipped for n/a."""
    root = ElementTree.fromstring(render_junit([_report()]).encode())
    [suite] = root
    assert suite.get("failures") == "1"
    cases = {c.get("name"): c for c in suite}
    assert cases["write.required-replaces"].find("failure") is not None
    assert cases["read.max-wirings"].find("skipped") is not None
    assert list(cases["read.unique-ids"]) == []


def test_exit_codes_rank_unreachable_then_not_restored_then_failures() -> None:
    """3 for an unreachable server, 4 when not restored, 2 for a failed case, else 0."""
    ok = Report("e", (passed(Cases.UNIQUE_IDS),), write=False)
    bad = _report()
    lost = Report("e", (), write=True, restored=False)
    down = Report("e", (), write=False, reachable=False, error="no")
    assert exit_code([ok]) == 0
    assert exit_code([ok, bad]) == 2
    assert exit_code([bad, lost]) == 4
    assert exit_code([lost, down]) == 3
    assert bad.verdict_of(Cases.MAX_WIRINGS.id) is Verdict.NOT_APPLICABLE


def test_restart_cmd_without_write_is_a_usage_error() -> None:
    """--restart-cmd alone is refused with exit 1 and a message, nothing is contacted."""
    err = io.StringIO()
    assert conformance_main(["opc.tcp://h:1", "--restart-cmd", "true"], stderr=err) == 1
    assert "--restart-cmd needs --write" in err.getvalue()


def test_cli_routes_conformance_to_the_kit(monkeypatch: pytest.MonkeyPatch) -> None:
    """``wired conformance ...`` calls conformance_main with the remaining arguments."""
    from wired import cli
    from wired.commands import conformance as conformance_command

    seen: list[list[str]] = []

    def fake(argv: list[str]) -> int:
        seen.append(argv)
        return 0

    monkeypatch.setattr(conformance_command, "conformance_main", fake)
    assert cli.main(["conformance", "opc.tcp://h:1", "--write"]) == 0
    assert seen == [["opc.tcp://h:1", "--write"]]
