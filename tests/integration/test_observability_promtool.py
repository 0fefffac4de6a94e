"""Prometheus' own linter accepts the exposition (skipped where promtool is not installed)."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from prometheus_client import CollectorRegistry, generate_latest

from wired.observability.metrics import Metrics, StateSnapshot

PROMTOOL = shutil.which("promtool")


@pytest.mark.skipif(PROMTOOL is None, reason="promtool not installed (Debian package prometheus)")
def test_promtool_check_metrics_accepts_the_exposition() -> None:
    """`promtool check metrics` finds no problem in a populated exposition."""
    assert PROMTOOL is not None
    registry = CollectorRegistry()
    metrics = Metrics(registry=registry, servers=["press"], drift_kinds=["missing"], version="1")
    metrics.reconciles.labels("success").inc()
    metrics.reconcile_duration.observe(0.3)
    metrics.wiring_call_duration.labels("SetWiring").observe(0.004)
    metrics.observe_state(
        StateSnapshot(
            servers_up={"press": True},
            drift={"missing": 1},
            wires={"desired": 2, "actual": 1, "missing": 1},
            provider_consumers={"press/Power": 1, "press/Air": 4},
            provider_capacity={"press/Power": 1, "press/Air": None},
        )
    )
    result = subprocess.run(
        [PROMTOOL, "check", "metrics"],
        input=generate_latest(registry),
        capture_output=True,
        timeout=30,
        check=False,
    )
    assert result.returncode == 0, (result.stdout + result.stderr).decode()
    assert (result.stdout + result.stderr).strip() == b""
