"""deploy/prometheus: promtool on the config, the rules and their unit tests, and the live
/metrics; each alert's texts and runbook link."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest
from ruamel.yaml import YAML

from tests.deploy.artifacts import RULES, rules
from tests.deploy.live import DEPLOY, REPO, Scrape, tool

PROMETHEUS = DEPLOY / "prometheus"
RULE_TESTS = PROMETHEUS / "rules" / "wired.rules.test.yml"
OPERATIONS = REPO / "docs" / "operations.md"
PROMTOOL = tool("promtool")
needs_promtool = pytest.mark.skipif(
    PROMTOOL is None, reason="promtool not installed (Debian package prometheus)"
)
ALERTS = {
    "WiredDriftPersists",
    "WiredServerDown",
    "WiredPermanentWiringFailure",
    "WiredReconcileErrors",
    "WiredSpecRejected",
    "WiredExclusiveProviderOverloaded",
    "WiredAbsent",
    "WiredNotReady",
    "WiredLastReconcileTooOld",
    "WiredEventLoopBlocked",
    "WiredNoLeader",
    "WiredSpecOutOfSync",
    "WiredServerIdentityMismatch",
    "WiredDiscoveryServerDown",
    "WiredServerNotLocated",
}


def promtool(*args: str, cwd: Path = PROMETHEUS, stdin: str | None = None) -> str:
    """Run promtool; its output, or AssertionError with it when it fails."""
    assert PROMTOOL is not None
    result = subprocess.run(
        [PROMTOOL, *args],
        cwd=cwd,
        input=stdin,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout + result.stderr


def anchors(markdown: str) -> set[str]:
    """The anchors GitHub gives the headings of a Markdown text."""
    found = set()
    for line in markdown.splitlines():
        heading = re.match(r"#{1,6} (.+)", line)
        if heading:
            text = re.sub(r"[^\w\- ]", "", heading[1].strip().lower())
            found.add(text.replace(" ", "-"))
    return found


@needs_promtool
def test_promtool_check_config_accepts_the_scrape_config() -> None:
    """`promtool check config` accepts prometheus.yml and the rule file it names."""
    output = promtool("check", "config", "prometheus.yml")
    assert "SUCCESS: prometheus.yml is valid" in output


@needs_promtool
def test_promtool_check_rules_accepts_the_alerts() -> None:
    """`promtool check rules` accepts the rule file, with every alert in it."""
    output = promtool("check", "rules", str(RULES))
    assert f"SUCCESS: {len(ALERTS)} rules found" in output


@needs_promtool
def test_promtool_unit_tests_of_the_alerts_pass() -> None:
    """`promtool test rules` passes every firing and quiet case of wired.rules.test.yml."""
    output = promtool("test", "rules", RULE_TESTS.name, cwd=RULE_TESTS.parent)
    assert "SUCCESS" in output


@needs_promtool
def test_promtool_check_metrics_accepts_a_live_daemon(live: Scrape) -> None:
    """`promtool check metrics` finds nothing to criticise in a running daemon's /metrics."""
    assert live.routes["/metrics"] == 200
    assert promtool("check", "metrics", stdin=live.metrics).strip() == ""


def test_the_alerts_are_the_ones_asked_for() -> None:
    """The rule file has exactly the alerts of the issue, each named once."""
    names = [rule["alert"] for rule in rules()]
    assert sorted(names) == sorted(ALERTS)


def test_every_alert_has_texts_severity_and_a_runbook_section() -> None:
    """summary, description, a severity, and a runbook_url whose anchor is in operations.md."""
    sections = anchors(OPERATIONS.read_text())
    for rule in rules():
        annotations = rule["annotations"]
        assert annotations["summary"].strip(), rule["alert"]
        assert annotations["description"].strip(), rule["alert"]
        assert rule["labels"]["severity"] in {"page", "critical", "warning"}, rule["alert"]
        url = annotations["runbook_url"]
        page, _, anchor = url.partition("#")
        assert page.endswith("/operations.md"), url
        assert anchor == rule["alert"].lower(), url
        assert anchor in sections, f"docs/operations.md has no section {rule['alert']}"


def test_overloaded_exclusive_provider_pages_immediately() -> None:
    """The crash case (consumers above capacity) pages with no pending time."""
    [rule] = [r for r in rules() if r["alert"] == "WiredExclusiveProviderOverloaded"]
    assert rule["labels"]["severity"] == "page"
    assert rule["for"] == "0m"
    assert "wired_provider_consumers > wired_provider_capacity" in rule["expr"]


def test_every_alert_has_a_firing_and_a_quiet_unit_test() -> None:
    """wired.rules.test.yml expects each alert at some time and no alert at another."""
    document = YAML(typ="safe").load(RULE_TESTS.read_text())
    assert document["rule_files"] == [RULES.name]
    firing: set[str] = set()
    quiet: set[str] = set()
    for case in document["tests"]:
        for check in case["alert_rule_test"]:
            (firing if check["exp_alerts"] else quiet).add(check["alertname"])
    assert firing == ALERTS
    assert quiet == ALERTS


def test_file_sd_targets_carry_a_cell_label() -> None:
    """Each targets file (edge box, compose) lists host:port targets with a cell label."""
    files = [*(PROMETHEUS / "targets").glob("*.yml")]
    files += [*(DEPLOY / "container" / "prometheus-targets").glob("*.yml")]
    assert len(files) == 2
    for path in files:
        for group in YAML(typ="safe").load(path.read_text()):
            assert group["labels"]["cell"], path
            for target in group["targets"]:
                assert re.fullmatch(r"[\w.\-]+:9464", target), (path, target)
    config = YAML(typ="safe").load((PROMETHEUS / "prometheus.yml").read_text())
    [job] = config["scrape_configs"]
    assert job["job_name"] == "wired"
    assert job["file_sd_configs"] == [{"files": ["targets/*.yml"]}]
    assert any(r.get("target_label") == "cell" for r in job["relabel_configs"])
