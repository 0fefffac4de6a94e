"""Metrics: every known series at 0 from the start, current state computed at scrape."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.parser import text_string_to_metric_families

from wired.observability.metrics import (
    RECONCILE_RESULTS,
    WIRE_STATES,
    WIRING_METHODS,
    WIRING_RESULTS,
    Metrics,
    StateSnapshot,
)

Series = dict[tuple[str, frozenset[tuple[str, str]]], float]


def scrape(registry: CollectorRegistry) -> Series:
    """Every sample of the text exposition, by name and label set."""
    text = generate_latest(registry).decode()
    return {
        (sample.name, frozenset(sample.labels.items())): sample.value
        for family in text_string_to_metric_families(text)
        for sample in family.samples
    }


def value(series: Series, name: str, **labels: str) -> float | None:
    """The value of one series, None when it is not exported."""
    return series.get((name, frozenset(labels.items())))


def labelled(series: Series, name: str, label: str) -> dict[str, float]:
    """label value -> sample value for the series of ``name``."""
    return {dict(k[1])[label]: v for k, v in series.items() if k[0] == name}


@pytest.fixture
def registry() -> CollectorRegistry:
    """A registry of the test's own."""
    return CollectorRegistry()


@pytest.fixture
def metrics(registry: CollectorRegistry) -> Metrics:
    """Metrics for a cell of two servers and two drift kinds."""
    return Metrics(
        registry=registry,
        servers=["press", "drill"],
        drift_kinds=["missing", "wrong"],
        version="1.2.3",
    )


def test_every_known_series_is_zero_after_construction(
    metrics: Metrics, registry: CollectorRegistry
) -> None:
    """Counters, histograms and gauges are exported at 0 before anything happened."""
    series = scrape(registry)
    for result in RECONCILE_RESULTS:
        assert value(series, "wired_reconciles_total", result=result) == 0
    for method in WIRING_METHODS:
        assert value(series, "wired_wiring_call_duration_seconds_count", method=method) == 0
        for result in WIRING_RESULTS:
            assert value(series, "wired_wiring_calls_total", method=method, result=result) == 0
    for name in (
        "wired_reconcile_duration_seconds_count",
        "wired_discovery_duration_seconds_count",
        "wired_workqueue_depth",
        "wired_workqueue_retries_total",
        "wired_resyncs_total",
        "wired_spec_generation",
        "wired_spec_rejections_total",
        "wired_spec_rejected",
        "wired_spec_last_loaded_timestamp_seconds",
        "wired_last_successful_reconcile_timestamp_seconds",
        "wired_ready",
    ):
        assert value(series, name) == 0, name
    assert value(series, "wired_build_info", version="1.2.3") == 1
    assert labelled(series, "wired_server_up", "server") == {"press": 0, "drill": 0}
    assert labelled(series, "wired_server_identity_mismatch", "server") == {"press": 0, "drill": 0}
    assert labelled(series, "wired_drift", "kind") == {"missing": 0, "wrong": 0}
    assert labelled(series, "wired_wires", "state") == dict.fromkeys(WIRE_STATES, 0)


def test_every_name_has_the_prefix_and_counters_end_in_total(
    metrics: Metrics, registry: CollectorRegistry
) -> None:
    """All families start with wired_; counter samples end in _total, durations in _seconds."""
    text = generate_latest(registry).decode()
    for family in text_string_to_metric_families(text):
        assert family.name.startswith("wired_"), family.name
        if family.type == "counter":
            assert all(s.name.endswith(("_total", "_created")) for s in family.samples)
        if family.type == "histogram":
            assert family.name.endswith("_seconds"), family.name


def test_duration_buckets_span_a_millisecond_to_thirty_seconds(
    metrics: Metrics, registry: CollectorRegistry
) -> None:
    """Histogram buckets start at 1 ms and end at 30 s (then +Inf)."""
    series = scrape(registry)
    bounds = sorted(
        float(dict(k[1])["le"]) for k in series if k[0] == "wired_reconcile_duration_seconds_bucket"
    )
    assert bounds[0] == 0.001
    assert bounds[-2:] == [30.0, float("inf")]


def test_recorded_values_show_in_the_exposition(
    metrics: Metrics, registry: CollectorRegistry
) -> None:
    """Counters, histograms and gauges the controller updates are exported."""
    metrics.reconciles.labels("success").inc()
    metrics.wiring_calls.labels("SetWiring", "retryable").inc(2)
    metrics.wiring_call_duration.labels("SetWiring").observe(0.02)
    metrics.queue_depth.set(3)
    metrics.ready.set(1)
    series = scrape(registry)
    assert value(series, "wired_reconciles_total", result="success") == 1
    assert value(series, "wired_wiring_calls_total", method="SetWiring", result="retryable") == 2
    assert value(series, "wired_wiring_call_duration_seconds_count", method="SetWiring") == 1
    assert value(series, "wired_workqueue_depth") == 3
    assert value(series, "wired_ready") == 1


def test_collector_reports_the_latest_snapshot_at_scrape(
    metrics: Metrics, registry: CollectorRegistry
) -> None:
    """Each scrape shows the snapshot observed last, not a mix with earlier ones."""
    metrics.observe_state(
        StateSnapshot(
            servers_up={"press": True, "drill": False},
            drift={"missing": 2},
            wires={"desired": 4, "actual": 2, "missing": 2},
            provider_consumers={"press/Power": 1},
            provider_capacity={"press/Power": 1},
        )
    )
    series = scrape(registry)
    assert labelled(series, "wired_server_up", "server") == {"press": 1, "drill": 0}
    assert labelled(series, "wired_drift", "kind") == {"missing": 2, "wrong": 0}
    assert labelled(series, "wired_wires", "state") == {
        "desired": 4,
        "actual": 2,
        "missing": 2,
        "wrong": 0,
        "extra": 0,
    }
    assert labelled(series, "wired_provider_consumers", "provider") == {"press/Power": 1}
    assert labelled(series, "wired_provider_capacity", "provider") == {"press/Power": 1}

    metrics.observe_state(StateSnapshot(servers_up={"press": True, "drill": True}))
    series = scrape(registry)
    assert labelled(series, "wired_server_up", "server") == {"press": 1, "drill": 1}
    assert labelled(series, "wired_drift", "kind") == {"missing": 0, "wrong": 0}
    assert labelled(series, "wired_provider_consumers", "provider") == {}


def test_unlimited_capacity_exports_no_series(
    metrics: Metrics, registry: CollectorRegistry
) -> None:
    """A provider with capacity None has a consumers series but no capacity series."""
    metrics.observe_state(
        StateSnapshot(
            provider_consumers={"press/Power": 3, "drill/Air": 1},
            provider_capacity={"press/Power": None, "drill/Air": 2},
        )
    )
    series = scrape(registry)
    assert labelled(series, "wired_provider_consumers", "provider") == {
        "press/Power": 3,
        "drill/Air": 1,
    }
    assert labelled(series, "wired_provider_capacity", "provider") == {"drill/Air": 2}


def test_set_servers_replaces_the_known_servers(
    metrics: Metrics, registry: CollectorRegistry
) -> None:
    """After a spec reload, removed servers and their providers vanish, new ones show at 0."""
    metrics.observe_state(
        StateSnapshot(
            servers_up={"press": True, "drill": True},
            provider_consumers={"press/Power": 1, "drill/Air": 1},
            provider_capacity={"press/Power": 1, "drill/Air": 1},
        )
    )
    metrics.set_servers(["press", "robot"])
    series = scrape(registry)
    assert labelled(series, "wired_server_up", "server") == {"press": 1, "robot": 0}
    assert labelled(series, "wired_provider_consumers", "provider") == {"press/Power": 1}
    assert labelled(series, "wired_provider_capacity", "provider") == {"press/Power": 1}


def test_servers_seen_only_in_a_snapshot_are_exported(registry: CollectorRegistry) -> None:
    """Without servers at construction, the snapshot's servers are the label set."""
    metrics = Metrics(registry=registry)
    metrics.observe_state(StateSnapshot(servers_up={"press": True}))
    assert labelled(scrape(registry), "wired_server_up", "server") == {"press": 1}


def test_snapshot_is_a_copy_that_cannot_change() -> None:
    """Changing the dict a snapshot was made from, or the snapshot, does not change it."""
    up = {"press": True}
    snapshot = StateSnapshot(servers_up=up)
    up["press"] = False
    assert snapshot.servers_up == {"press": True}
    with pytest.raises(TypeError):
        snapshot.servers_up["press"] = False  # type: ignore[index]


def test_spec_name_is_one_series_for_the_spec_in_force(
    metrics: Metrics, registry: CollectorRegistry
) -> None:
    """wired_spec_info carries the name of the spec in force; a new name replaces the old."""
    metrics.set_spec_name("cell-a")
    metrics.set_spec_name("cell-b")
    assert labelled(scrape(registry), "wired_spec_info", "name") == {"cell-b": 1}


def test_registries_are_independent() -> None:
    """Two Metrics on two registries coexist; a second one on the same registry is refused."""
    first, second = CollectorRegistry(), CollectorRegistry()
    Metrics(registry=first)
    Metrics(registry=second)
    with pytest.raises(ValueError, match="Duplicated"):
        Metrics(registry=first)


def test_every_exported_metric_is_documented(registry: CollectorRegistry) -> None:
    """The metrics table of docs/operations.md names exactly the families wired exports."""
    Metrics(registry=registry)
    exported = {
        family.name + ("_total" if family.type == "counter" else "")
        for family in registry.collect()
    }
    docs = Path(__file__).resolve().parents[2] / "docs" / "operations.md"
    table = docs.read_text().split("**Metrics**", 1)[1].split("\n\n", 2)[1]
    documented = set(re.findall(r"^\| `(wired_[a-z_]+)`", table, flags=re.MULTILINE))
    assert documented == exported
