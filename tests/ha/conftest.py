"""Fixtures of the HA tests: a three-member etcd cluster and the simulated cell."""

from __future__ import annotations

from collections.abc import AsyncIterator, Iterator
from pathlib import Path

import pytest

from tests.ha.etcd_process import Cluster, running_cluster
from wired.sim.cell import Cell, start_cell


@pytest.fixture
def etcd(tmp_path: Path) -> Iterator[Cluster]:
    """A three-member etcd cluster on loopback."""
    with running_cluster(tmp_path) as running:
        yield running


@pytest.fixture
async def cell() -> AsyncIterator[Cell]:
    """The simulated cell (the paper's lab cell) on free loopback ports."""
    async with start_cell() as running:
        yield running
