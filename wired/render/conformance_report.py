"""The conformance report in three forms: a table for people, JSON for tools, JUnit for CI.

The table has one line per case (verdict, id, what failed or why it did not apply) and a
summary; the JSON document (``wired.conformance/v1``) has every field of every result;
the JUnit XML has one testsuite per server and one testcase per case, a failure for a
fail and a skipped element for not applicable and skipped.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any
from xml.etree import ElementTree

from wired.conformance.catalogue import SCHEMA, Report, Result, Verdict

_MARK = {
    Verdict.PASS: "PASS",
    Verdict.FAIL: "FAIL",
    Verdict.NOT_APPLICABLE: "n/a ",
    Verdict.SKIPPED: "skip",
}


def _detail(result: Result) -> str:
    if result.verdict is Verdict.FAIL:
        text = f"expected {result.expected}; got {result.got}"
        text = f"{text} ({result.note})" if result.note else text
        return f"{text} [{result.case.rule}]" if result.case.rules else text
    return result.note


def render_table(reports: Sequence[Report]) -> str:
    """One block per server: a line per case, then a summary line."""
    blocks = []
    for report in reports:
        lines = [f"Conformance of {report.endpoint}"]
        if not report.reachable:
            lines.append(f"  not tested: {report.error}")
            blocks.append("\n".join(lines))
            continue
        labels = [f"{r.case.id} [{r.subject}]" if r.subject else r.case.id for r in report.results]
        width = max((len(label) for label in labels), default=0)
        for result, label in zip(report.results, labels, strict=True):
            line = f"  {_MARK[result.verdict]}  {label:<{width}}  {_detail(result)}"
            lines.append(line.rstrip())
        lines += [f"  note: {note}" for note in report.notes]
        if report.restored is not None:
            state = "restored" if report.restored else "NOT RESTORED"
            lines.append(f"  wires {state}: {report.restore_note}")
        lines.append(
            f"  {report.count(Verdict.PASS)} passed, {report.count(Verdict.FAIL)} failed,"
            f" {report.count(Verdict.NOT_APPLICABLE)} not applicable,"
            f" {report.count(Verdict.SKIPPED)} skipped in {report.seconds:.1f} s"
        )
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + "\n"


def _result(result: Result) -> dict[str, Any]:
    return {
        "id": result.case.id,
        "title": result.case.title,
        "rule": result.case.rule,
        "rule_link": result.case.anchor,
        "side": result.case.side.value,
        "verdict": result.verdict.value,
        "expected": result.expected,
        "got": result.got,
        "note": result.note,
        "subject": result.subject,
    }


def report_document(reports: Sequence[Report]) -> dict[str, Any]:
    """The JSON document of a run over ``reports``."""
    return {
        "schema": SCHEMA,
        "servers": [
            {
                "endpoint": r.endpoint,
                "reachable": r.reachable,
                "error": r.error,
                "write": r.write,
                "remotes": list(r.remotes),
                "restored": r.restored,
                "restore_note": r.restore_note,
                "notes": list(r.notes),
                "seconds": round(r.seconds, 3),
                "summary": {v.value: r.count(v) for v in Verdict},
                "results": [_result(x) for x in r.results],
            }
            for r in reports
        ],
    }


def render_json(reports: Sequence[Report]) -> str:
    """The JSON document as text."""
    return json.dumps(report_document(reports), indent=2) + "\n"


def render_junit(reports: Sequence[Report]) -> str:
    """JUnit XML: a testsuite per server, a testcase per case."""
    suites = ElementTree.Element("testsuites", name="wired conformance")
    for report in reports:
        suite = ElementTree.SubElement(
            suites,
            "testsuite",
            name=report.endpoint,
            tests=str(len(report.results) or 1),
            failures=str(report.count(Verdict.FAIL)),
            errors="0" if report.reachable else "1",
            skipped=str(report.count(Verdict.NOT_APPLICABLE) + report.count(Verdict.SKIPPED)),
            time=f"{report.seconds:.3f}",
        )
        if not report.reachable:
            case = ElementTree.SubElement(suite, "testcase", name="connect", classname="wired")
            ElementTree.SubElement(case, "error", message=report.error or "unreachable")
            continue
        for result in report.results:
            case = ElementTree.SubElement(
                suite,
                "testcase",
                name=result.case.id,
                classname=f"wired.conformance.{result.case.side.value}",
            )
            if result.verdict is Verdict.FAIL:
                failure = ElementTree.SubElement(case, "failure", message=_detail(result))
                failure.text = f"rule: {result.case.anchor}\nsubject: {result.subject}"
            elif result.verdict in (Verdict.NOT_APPLICABLE, Verdict.SKIPPED):
                ElementTree.SubElement(
                    case, "skipped", message=f"{result.verdict.value}: {result.note}"
                )
        if report.restored is False:
            case = ElementTree.SubElement(suite, "testcase", name="restore", classname="wired")
            ElementTree.SubElement(case, "error", message=report.restore_note)
    ElementTree.indent(suites)
    return ElementTree.tostring(suites, encoding="unicode", xml_declaration=True) + "\n"
