"""The daemon sees a spec edit through inotify, also when a ConfigMap swaps its symlink."""

from __future__ import annotations

import asyncio
import os
import random
import time
from pathlib import Path

import pytest
from prometheus_client import CollectorRegistry

from tests.unit.fake_cell import FakeInformer, FakeWorld, lab
from wired.controller.cache import CellCache
from wired.controller.daemon import Daemon, DaemonSettings
from wired.controller.publisher import StatusPublisher
from wired.controller.report import Reporter
from wired.controller.retries import RetryBook
from wired.controller.status import StatusBook
from wired.controller.workers import Controller
from wired.controller.workqueue import WorkQueue
from wired.observability.events import EventLog
from wired.observability.logging import get_logger
from wired.observability.metrics import Metrics

pytestmark = pytest.mark.timeout(60)


def spec(wires: list[tuple[str, str]]) -> str:
    lines = ["apiVersion: wired/v1", "kind: WiringSpec", "metadata: {name: watched}", "servers:"]
    lines += [f'  {n}: {{endpoint: "opc.tcp://{n}:4840"}}' for n in ("t1", "p1", "p2")]
    lines += ["wires:"] + [f"  - {{required: {r}, provided: {p}}}" for r, p in wires]
    return "\n".join(lines) + "\n"


class Quiet:
    def notify(self, *states: str) -> None:
        pass

    def watchdog_interval(self) -> float | None:
        return None


def daemon_on(path: Path, world: FakeWorld) -> Daemon:
    """A keyed daemon on ``path`` that polls the file only once a minute."""
    registry = CollectorRegistry()
    status = StatusBook(name="watched")
    reporter = Reporter(
        metrics=Metrics(registry=registry), events=EventLog(log=get_logger("t")), status=status
    )
    informer = FakeInformer(world)
    cache = CellCache()
    controller = informer.controller = Controller(
        cache=cache,
        effector=informer,
        retries=RetryBook(clock=time.monotonic, rng=random.Random(1)),
        queue=WorkQueue(clock=time.monotonic),
    )
    publisher = StatusPublisher(cache=cache, controller=controller, on_view=lambda view: None)
    controller.on_change = publisher.poke
    return Daemon(
        settings=DaemonSettings(spec_path=path, spec_poll_interval=60.0),
        informer=informer,
        controller=controller,
        publisher=publisher,
        reporter=reporter,
        notifier=Quiet(),
    )


async def wait_for(condition: object, within: float) -> None:
    deadline = asyncio.get_running_loop().time() + within
    while not condition():  # type: ignore[operator]
        assert asyncio.get_running_loop().time() < deadline, "not seen in time"
        await asyncio.sleep(0.01)


async def run_edit(path: Path, edit: object) -> FakeWorld:
    base = lab()
    world = FakeWorld(base.servers)
    daemon = daemon_on(path, world)
    task = asyncio.create_task(daemon.run())
    try:
        await wait_for(lambda: world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"], 10)
        edit()  # type: ignore[operator]
        # Far sooner than the minute between polls: only the inotify watch can see it.
        await wait_for(lambda: world.wired_to("t1/NORTH_CLIENT") == ["p2/SyncServer"], 5)
        assert daemon.generation == 2
    finally:
        daemon.request_stop()
        await asyncio.wait_for(task, 10)
    return world


async def test_an_edit_in_place_is_seen_without_polling(tmp_path: Path) -> None:
    """Rewriting the spec file rewires within seconds although polling is once a minute."""
    path = tmp_path / "spec.yaml"
    path.write_text(spec([("t1/NORTH_CLIENT", "p1/SyncServer")]))
    await run_edit(path, lambda: path.write_text(spec([("t1/NORTH_CLIENT", "p2/SyncServer")])))


async def test_a_configmap_symlink_swap_is_seen(tmp_path: Path) -> None:
    """A Kubernetes ConfigMap update (a new folder, ..data re-pointed atomically) is seen."""
    first, second = tmp_path / "..2026_1", tmp_path / "..2026_2"
    first.mkdir()
    (first / "spec.yaml").write_text(spec([("t1/NORTH_CLIENT", "p1/SyncServer")]))
    (tmp_path / "..data").symlink_to(first.name)
    path = tmp_path / "spec.yaml"
    path.symlink_to("..data/spec.yaml")

    def swap() -> None:
        second.mkdir()
        (second / "spec.yaml").write_text(spec([("t1/NORTH_CLIENT", "p2/SyncServer")]))
        (tmp_path / "..data_tmp").symlink_to(second.name)
        os.replace(tmp_path / "..data_tmp", tmp_path / "..data")

    await run_edit(path, swap)
