"""The locator: asks the discovery servers when told, paced, and says what changed."""

from __future__ import annotations

import asyncio
from collections.abc import Collection, Sequence

from wired.controller.locator import Asked, Locator
from wired.model.location import Answer, Location, Registration
from wired.spec import load_spec_bytes
from wired.spec.schema import WiringSpec

SPEC = """\
apiVersion: wired/v1
kind: WiringSpec
metadata: {name: cell}
servers:
  p1: {applicationUri: "urn:wired:plotter1"}
discovery: {servers: ["opc.tcp://lds:4840"], interval: 1h}
"""


def spec(text: str = SPEC) -> WiringSpec:
    return load_spec_bytes(text.encode(), source="spec.yaml").spec


class FakeDiscovery:
    """Discovery servers that list plotter1 where ``at`` says, counting the asks."""

    def __init__(self) -> None:
        self.at: str | None = "opc.tcp://a:1"
        self.asks = 0
        self.asked = asyncio.Event()

    async def __call__(
        self, urls: Sequence[str], *, request_timeout: float, wanted: Collection[str] = ()
    ) -> list[Answer]:
        self.asks += 1
        self.asked.set()
        listing = (Registration("urn:wired:plotter1", (self.at,)),) if self.at else ()
        return [Answer(url, listing) for url in urls]


async def test_nothing_is_placed_before_the_first_ask_and_everything_after() -> None:
    """``locations`` is None until the discovery servers of the spec in force answered."""
    fake = FakeDiscovery()
    changes: list[Asked] = []
    locator = Locator(ask=fake, on_change=changes.append)
    locator.follow(spec())
    assert locator.locations is None
    await locator.ask_now()
    assert locator.locations == {
        "urn:wired:plotter1": Location("opc.tcp://a:1", sources=("opc.tcp://lds:4840",))
    }
    assert len(changes) == 1


async def test_an_ask_that_changes_nothing_is_not_told() -> None:
    """``on_change`` hears of a move, not of an answer that repeats the last one."""
    fake = FakeDiscovery()
    changes: list[Asked] = []
    locator = Locator(ask=fake, on_change=changes.append)
    locator.follow(spec())
    await locator.ask_now()
    await locator.ask_now()
    assert len(changes) == 1
    fake.at = "opc.tcp://b:2"
    await locator.ask_now()
    assert len(changes) == 2
    assert changes[-1].before["urn:wired:plotter1"].endpoint == "opc.tcp://a:1"
    assert changes[-1].after["urn:wired:plotter1"].endpoint == "opc.tcp://b:2"


async def test_the_run_loop_asks_on_follow_and_when_a_server_is_lost() -> None:
    """``run`` asks at once for a new spec and again after ``lost``; nothing in between
    (the interval is an hour)."""
    fake = FakeDiscovery()
    locator = Locator(ask=fake, min_gap=0.0)
    async with asyncio.TaskGroup() as group:
        group.create_task(locator.run())
        locator.follow(spec())
        await asyncio.wait_for(fake.asked.wait(), 5)
        fake.asked.clear()
        assert fake.asks == 1
        locator.follow(spec())  # the same question: not asked again
        locator.ask_soon()
        await asyncio.wait_for(fake.asked.wait(), 5)
        assert fake.asks == 2
        locator.stop()
