"""The page's stream: the whole document once, then numbered deltas; a stale page resyncs."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from tests.web.fleet import FleetPage
from wired.web.delta import apply_delta, delta

CONSUMER = "c003-turntable2/NORTH_CLIENT"
DELTA_LIMIT = 5_000
"""Bytes of one event after a one-wire change (issue 25's target), at 200 machines."""


@pytest.fixture
async def fleet(tmp_path: Path) -> AsyncIterator[FleetPage]:
    """25 lab cells (200 machines) converged, the page on loopback."""
    async with FleetPage(tmp_path, copies=25) as page:
        yield page


class Stream:
    """One ``/api/stream``, read event by event."""

    def __init__(self, response: aiohttp.ClientResponse) -> None:
        self.response = response
        self.sizes: list[int] = []

    async def next(self) -> tuple[str, str, dict[str, Any]]:
        """The next event: (id, kind, data)."""
        fields: dict[str, str] = {}
        while True:
            line = (await self.response.content.readline()).decode().rstrip("\n")
            if line == "" and "data" in fields:
                self.sizes.append(len(fields["data"]))
                return fields.get("id", ""), fields["event"], json.loads(fields["data"])
            if line and not line.startswith(":"):
                name, _, value = line.partition(": ")
                fields[name] = value


async def open_stream(
    session: aiohttp.ClientSession, fleet: FleetPage, last: str | None = None
) -> Stream:
    headers = {"Last-Event-ID": last} if last is not None else {}
    response = await session.get(fleet.url + "/api/stream", headers=headers)
    assert response.status == 200
    return Stream(response)


async def whole(session: aiohttp.ClientSession, fleet: FleetPage) -> dict[str, Any]:
    async with session.get(fleet.url + "/api/cell") as reply:
        document: dict[str, Any] = await reply.json()
        return document


def test_a_delta_names_only_the_changed_server_wire_and_new_events() -> None:
    """Between two documents that differ in one wire's state and one new event, the delta
    carries that server's entry, that wire and that event, nothing else."""
    server = {"name": "t1", "capabilities": [{"ref": "t1/N", "state": "ok"}]}
    other = {"name": "p1", "capabilities": []}
    wire = {"required": "t1/N", "provider": "p1/S", "state": "ok"}
    before = {
        "lastPass": 1,
        "servers": [server, other],
        "wires": [wire],
        "events": [{"seq": 1}],
        "calls": [],
    }
    changed = {**server, "capabilities": [{"ref": "t1/N", "state": "drift"}]}
    after = {
        **before,
        "lastPass": 2,
        "servers": [changed, other],
        "wires": [{**wire, "state": "drift", "missing": True}],
        "events": [{"seq": 2}, {"seq": 1}],
    }
    made = delta(before, after)
    assert made == {
        "set": {"lastPass": 2},
        "servers": [changed],
        "wires": [after["wires"][0]],
        "wiresRemoved": [],
        "events": [{"seq": 2}],
    }
    assert apply_delta(before, made) == after
    assert delta(before, {**after, "servers": [other, changed]}) is None  # reordered: whole


async def test_a_one_wire_repair_at_200_machines_is_sent_as_small_numbered_deltas(
    fleet: FleetPage,
) -> None:
    """After the whole document, a wire cleared behind the back and then repaired arrive as
    deltas numbered one after the other, each naming its base, each under 5 KB, carrying the
    consumer's server and its wire; applied in order they give the document /api/cell has."""
    async with aiohttp.ClientSession() as session:
        stream = await open_stream(session, fleet)
        _, kind, document = await stream.next()
        assert kind == "cell"
        assert len(document["servers"]) == 200
        assert stream.sizes[0] > 100_000  # the whole: what every event used to carry
        fleet.world.servers[CONSUMER.split("/")[0]].capabilities["NORTH_CLIENT"].wires = []
        for expected in ("applying", "ok"):  # the pass that calls, the pass that sees it
            await fleet.settle()
            ident, kind, change = await stream.next()
            assert kind == "delta"
            assert (change["base"], change["seq"]) == (document["seq"], document["seq"] + 1)
            assert ident.endswith(f".{change['seq']}")
            assert [s["name"] for s in change["servers"]] == ["c003-turntable2"]
            assert [(w["required"], w["state"]) for w in change["wires"]] == [(CONSUMER, expected)]
            assert stream.sizes[-1] < DELTA_LIMIT, stream.sizes
            document = {**apply_delta(document, change), "seq": change["seq"]}
        now = await whole(session, fleet)
        assert now["seq"] == document["seq"]
        for key in ("servers", "wires", "drift", "plan", "events", "ready", "lastPass"):
            assert document[key] == now[key], key
        stream.response.close()


async def test_a_reconnect_gets_the_missed_delta_and_a_stale_or_foreign_id_the_whole(
    fleet: FleetPage,
) -> None:
    """A page that reconnects naming the version before the latest gets the delta; naming one
    before those kept, another daemon's or none, it gets the whole document (a resync)."""
    async with aiohttp.ClientSession() as session:
        first = await open_stream(session, fleet)
        ident, _, document = await first.next()
        first.response.close()
        fleet.world.servers["c000-turntable1"].capabilities["WEST_CLIENT"].wires = []
        await fleet.settle()
        again = await open_stream(session, fleet, last=ident)
        _, kind, change = await again.next()
        assert (kind, change["base"]) == ("delta", document["seq"])
        again.response.close()
        epoch = ident.split(".")[0]
        for stale in (f"{epoch}.{document['seq'] - 1}", f"other.{change['seq']}", "junk"):
            resync = await open_stream(session, fleet, last=stale)
            _, kind, body = await resync.next()
            assert (kind, body["seq"]) == ("cell", change["seq"]), stale
            resync.response.close()


async def test_a_page_that_read_api_cell_starts_its_stream_from_that_version(
    fleet: FleetPage,
) -> None:
    """``/api/cell`` names its version (X-Wired-Version); a stream opened ``?since=`` it sends
    no whole document, only the delta of the next change; a ``since`` of another daemon
    gets the whole."""
    async with aiohttp.ClientSession() as session:
        async with session.get(fleet.url + "/api/cell") as reply:
            version = reply.headers["X-Wired-Version"]
            document = await reply.json()
        assert version.endswith(f".{document['seq']}")
        since = await session.get(fleet.url + "/api/stream", params={"since": version})
        fleet.world.servers["c001-turntable2"].capabilities["EAST_CLIENT"].wires = []
        await fleet.settle()
        _, kind, change = await Stream(since).next()
        assert (kind, change["base"]) == ("delta", document["seq"])
        since.close()
        foreign = await session.get(fleet.url + "/api/stream", params={"since": "other.1"})
        _, kind, _ = await Stream(foreign).next()
        assert kind == "cell"
        foreign.close()
