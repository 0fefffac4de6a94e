"""Fixtures of the HA tests: a three-member etcd cluster, the simulated cell, and the
headless browser of tests/web (for the page's leadership badge)."""

from __future__ import annotations

from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import pytest

from tests.ha.etcd_process import Cluster, running_cluster
from tests.web.conftest import browser  # noqa: F401  (a fixture: registered by importing it)
from wired.sim.cell import SimulatedCell, start_cell


@pytest.fixture
def etcd(tmp_path: Path) -> Iterator[Cluster]:
    """A three-member etcd cluster on loopback."""
    with running_cluster(tmp_path) as running:
        yield running


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    """The simulated cell (the paper's lab cell) on free loopback ports."""
    async with start_cell() as running:
        yield running
