"""The numbered rules of docs/information-model.md and the kit's cases hold each other."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from wired.conformance.catalogue import Cases

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "docs/information-model.md"
CONFORMANCE = ROOT / "docs/conformance.md"
CASE_ID = re.compile(r"`((?:read|write)\.[a-z-]+)`")


@dataclass(frozen=True)
class Rule:
    """One numbered rule as the page states it."""

    id: str
    level: str
    checked_by: tuple[str, ...]
    not_checked: str


def rules() -> dict[str, Rule]:
    """Every rule of the page, by id, in the page's order."""
    text = MODEL.read_text(encoding="utf-8")
    parts = re.split(r'<a id="(im-\d+)"></a>', text)
    found: dict[str, Rule] = {}
    for anchor, body in zip(parts[1::2], parts[2::2], strict=True):
        head = re.match(r"\*\*(IM-\d+)\*\* \((MUST|SHOULD|MAY)\)", body)
        assert head, f"{anchor}: a rule starts **IM-n** (MUST|SHOULD|MAY)"
        assert head.group(1).lower() == anchor, anchor
        paragraph = re.split(r"\n#", body, maxsplit=1)[0]
        checked = re.search(r"\*Checked by\*(.*)", paragraph, re.S)
        unchecked = re.search(r"\*Not checked:\*(.*)", paragraph, re.S)
        assert bool(checked) != bool(unchecked), f"{anchor}: Checked by or Not checked, once"
        found[head.group(1)] = Rule(
            head.group(1),
            head.group(2),
            tuple(CASE_ID.findall(checked.group(1))) if checked else (),
            unchecked.group(1).strip() if unchecked else "",
        )
    return found


def test_rules_are_numbered_in_order_each_once() -> None:
    """The page numbers its rules IM-1, IM-2, ... in order, each defined once."""
    ids = list(rules())
    assert ids == [f"IM-{n}" for n in range(1, len(ids) + 1)]
    assert len(ids) >= 40


def test_every_case_cites_existing_rules_that_cite_it_back() -> None:
    """Each case names rules of the page, and each of those rules names the case."""
    known = rules()
    for case in Cases.all():
        assert case.rules, case.id
        for rule_id in case.rules:
            assert rule_id in known, f"{case.id} cites {rule_id}, which the page lacks"
            assert case.id in known[rule_id].checked_by, f"{rule_id} does not name {case.id}"


def test_every_rule_names_existing_cases_that_cite_it_back() -> None:
    """Each Checked by names cases of the catalogue, and each of them cites the rule."""
    cases = {c.id: c for c in Cases.all()}
    for rule in rules().values():
        for case_id in rule.checked_by:
            assert case_id in cases, f"{rule.id} names {case_id}, which the kit lacks"
            assert rule.id in cases[case_id].rules, f"{case_id} does not cite {rule.id}"


def test_every_must_rule_is_checked_or_says_why_not() -> None:
    """A MUST rule has a case, or a Not checked with its reason; the list of those is right."""
    known = rules()
    for rule in known.values():
        if rule.level == "MUST" and not rule.checked_by:
            assert len(rule.not_checked) > 20, f"{rule.id}: why is it not checked?"
    unchecked = [r.id for r in known.values() if not r.checked_by]
    text = MODEL.read_text(encoding="utf-8")
    section = text.split("## Rules no case checks", 1)[1]
    listed = re.findall(r"IM-\d+", section.split("\n\n")[1].split(":")[0])
    assert listed == unchecked
    musts = [r.id for r in known.values() if not r.checked_by and r.level == "MUST"]
    assert re.findall(r"IM-\d+", section.split("(", 1)[1].split(")")[0]) == musts


def test_docs_conformance_lists_each_case_with_its_rules() -> None:
    """docs/conformance.md has a row per case whose Rule column gives the case's rules."""
    text = CONFORMANCE.read_text(encoding="utf-8")
    for case in Cases.all():
        row = next(
            (line for line in text.splitlines() if line.startswith(f"| `{case.id}` |")), None
        )
        assert row is not None, case.id
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert re.findall(r"IM-\d+", cells[2]) == list(case.rules), case.id


def test_every_rule_link_has_its_anchor() -> None:
    """Each case's rule link points at an anchor the page defines."""
    text = MODEL.read_text(encoding="utf-8")
    for case in Cases.all():
        page, _, anchor = case.anchor.partition("#")
        assert (ROOT / page) == MODEL
        assert f'<a id="{anchor}"></a>' in text
