"""deploy/grafana: the dashboard's shape, its queries (checked by promtool), and that every
metric it or an alert names is one a live daemon exports."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path
from typing import Any

import pytest
from ruamel.yaml import YAML

from tests.deploy.artifacts import RULES, rules
from tests.deploy.live import DEPLOY, Scrape, tool
from wired.observability.metrics import DISCOVERY_ONLY

GRAFANA = DEPLOY / "grafana"
DASHBOARD = GRAFANA / "dashboards" / "wired.json"
METRIC = re.compile(r"\bwired_[a-z0-9_]+")
HISTOGRAM_SUFFIXES = ("_bucket", "_sum", "_count")
# Grafana's own variables, replaced by something PromQL accepts for a syntax check.
GRAFANA_VARIABLES = {
    "$__rate_interval": "1m",
    "$__interval": "1m",
    "$__range": "1h",
    "$instance": ".*",
    "$cell": ".*",
}


def dashboard() -> dict[str, Any]:
    """The dashboard JSON."""
    data: dict[str, Any] = json.loads(DASHBOARD.read_text())
    return data


def panels() -> list[dict[str, Any]]:
    """Every panel that shows data (rows left out)."""
    return [p for p in dashboard()["panels"] if p["type"] != "row"]


def expressions() -> list[str]:
    """Every PromQL query of the dashboard."""
    return [target["expr"] for panel in panels() for target in panel["targets"]]


def test_dashboard_has_a_stable_uid_and_a_recent_schema() -> None:
    """uid wired-cell (links and provisioning rely on it), schemaVersion 36 or newer."""
    board = dashboard()
    assert board["uid"] == "wired-cell"
    assert board["schemaVersion"] >= 36
    assert board["title"]
    ids = [p["id"] for p in board["panels"]]
    assert len(ids) == len(set(ids))


def test_dashboard_has_instance_and_cell_variables_from_label_values() -> None:
    """$cell and $instance come from label_values of a wired metric; a data source variable."""
    variables = {v["name"]: v for v in dashboard()["templating"]["list"]}
    assert variables["datasource"]["type"] == "datasource"
    assert variables["datasource"]["query"] == "prometheus"
    for name in ("cell", "instance"):
        variable = variables[name]
        assert variable["type"] == "query"
        assert variable["definition"].startswith("label_values(wired_")
        assert variable["definition"].endswith(f", {name})")
        assert variable["query"]["query"] == variable["definition"]
        assert variable["datasource"]["uid"] == "${datasource}"


def test_every_panel_has_a_datasource_and_filters_by_the_variables() -> None:
    """Each panel and query uses $datasource, and every query selects $instance and $cell."""
    for panel in panels():
        assert panel["datasource"] == {"type": "prometheus", "uid": "${datasource}"}, panel["title"]
        assert panel["targets"], panel["title"]
        assert panel["description"], panel["title"]
        for target in panel["targets"]:
            assert target["datasource"] == panel["datasource"], panel["title"]
            for selector in re.findall(r"wired_[a-z0-9_]+\{([^}]*)\}", target["expr"]):
                assert 'instance=~"$instance"' in selector, target["expr"]
                assert 'cell=~"$cell"' in selector, target["expr"]


def test_dashboard_shows_what_the_issue_asks_for() -> None:
    """Wires, drift, reconciles, latency quantiles, servers, providers, spec, last success."""
    queries = "\n".join(expressions())
    for needed in (
        'wired_wires{instance=~"$instance", cell=~"$cell", state=~"desired|actual"}',
        "sum by (kind) (wired_drift",
        "rate(wired_reconciles_total",
        "histogram_quantile(0.99, sum by (le) (rate(wired_reconcile_duration_seconds_bucket",
        "histogram_quantile(0.9, sum by (le, method) (rate(wired_wiring_call_duration_seconds",
        "wired_server_up",
        "wired_provider_consumers",
        "wired_provider_capacity",
        "wired_spec_generation",
        "wired_spec_rejections_total",
        "time() - wired_last_successful_reconcile_timestamp_seconds",
    ):
        assert needed in queries, needed


def test_every_dashboard_query_is_valid_promql(tmp_path: Path) -> None:
    """promtool parses each query (Grafana's variables filled in) as a recording rule."""
    promtool = tool("promtool")
    if promtool is None:
        pytest.skip("promtool not installed (Debian package prometheus)")
    recorded = []
    for index, expr in enumerate(expressions()):
        for variable, value in GRAFANA_VARIABLES.items():
            expr = expr.replace(variable, value)
        assert "$" not in expr, expr
        recorded.append({"record": f"dashboard:query{index}", "expr": expr})
    path = tmp_path / "dashboard.rules.yml"
    path.write_text(json.dumps({"groups": [{"name": "dashboard", "rules": recorded}]}))
    result = subprocess.run(
        [promtool, "check", "rules", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def _names(texts: list[str], scrape: Scrape) -> dict[str, str]:
    """wired_* names used in ``texts`` -> the exported sample or family that answers it."""
    samples = scrape.sample_names()
    families = scrape.families()
    resolved = {}
    for name in {m for text in texts for m in METRIC.findall(text)}:
        if name in samples:
            resolved[name] = name
            continue
        base = next((name.removesuffix(s) for s in HISTOGRAM_SUFFIXES if name.endswith(s)), None)
        if base is not None and families.get(base) == "histogram":
            resolved[name] = base
    return resolved


def test_every_metric_the_dashboard_and_alerts_name_is_exported(live: Scrape) -> None:
    """A live daemon's /metrics has every wired_* name used by a panel, variable or alert."""
    board = dashboard()
    texts = expressions() + [v.get("definition", "") for v in board["templating"]["list"]]
    texts += [rule["expr"] for rule in rules()]
    used = {m for text in texts for m in METRIC.findall(text)}
    assert len(used) >= 15, used  # the extraction works at all
    missing = used - set(_names(texts, live))
    # The HA metrics exist only with --ha-etcd (the live daemon here runs without): they
    # must be the ones HaMetrics registers.
    missing -= {m for m in missing if m in ha_exported()}
    # The discovery servers' families have series only with a spec that uses them (the live
    # daemon's does not): registered, with no series yet.
    families = live.families()
    missing -= {m for m in missing if m in DISCOVERY_ONLY and families.get(m) == "gauge"}
    assert not missing, f"named in {DASHBOARD.name} or {RULES.name}, not exported: {missing}"


def ha_exported() -> set[str]:
    """The names HaMetrics puts on a registry (samples, as a scrape would show them)."""
    from prometheus_client import CollectorRegistry, generate_latest

    from wired.ha.coordinator import HaMetrics

    registry = CollectorRegistry()
    HaMetrics(registry=registry)
    text = generate_latest(registry).decode()
    return {line.split("{")[0].split(" ")[0] for line in text.splitlines() if line[:1] != "#"} | {
        line.split()[2] for line in text.splitlines() if line.startswith("# TYPE")
    }


def test_a_renamed_metric_would_be_caught(live: Scrape) -> None:
    """The check above rejects a name the daemon does not export (it can fail)."""
    assert "wired_reconciles_totl" not in _names(["rate(wired_reconciles_totl[5m])"], live)
    assert "wired_ready_bucket" not in _names(["wired_ready_bucket"], live)


def test_provisioning_files_point_at_the_dashboard_and_prometheus() -> None:
    """The provider loads a file folder; the data source is Prometheus, as the panels expect."""
    provider = YAML(typ="safe").load((GRAFANA / "provisioning/dashboards/wired.yaml").read_text())
    assert provider["apiVersion"] == 1
    [entry] = provider["providers"]
    assert entry["type"] == "file"
    assert entry["options"]["path"]
    sources = YAML(typ="safe").load(
        (GRAFANA / "provisioning/datasources/prometheus.yaml").read_text()
    )
    assert sources["apiVersion"] == 1
    [source] = sources["datasources"]
    assert source["type"] == "prometheus"
    assert source["isDefault"] is True
