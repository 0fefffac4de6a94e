"""One live daemon for the deploy checks that need a real /metrics, shared by the session."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.deploy.live import Scrape, running_daemon, sdk_cell, spec_text

ROUTES = ("/healthz", "/readyz", "/status", "/metrics")


@pytest.fixture(scope="session")
def cell_spec(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A spec file for the SDK cell, which runs (in a child process) for the whole session."""
    with sdk_cell() as endpoints:
        spec = tmp_path_factory.mktemp("cell") / "wiring.yaml"
        spec.write_text(spec_text(endpoints))
        yield spec


@pytest.fixture(scope="session")
def live(cell_spec: Path, tmp_path_factory: pytest.TempPathFactory) -> Scrape:
    """/metrics and the route status codes of a daemon after its first reconcile."""
    log = tmp_path_factory.mktemp("live") / "wired.log"
    with running_daemon(cell_spec, log) as daemon:
        daemon.wait_ready()
        routes = {path: daemon.get(path)[0] for path in ROUTES}
        code, metrics = daemon.get("/metrics")
        assert code == 200, daemon.tail()
    return Scrape(metrics=metrics, routes=routes)
