"""``wired run`` as a process: who may reach the page and API, and with which credential."""

from __future__ import annotations

import asyncio
import json
import urllib.error
import urllib.request
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import Daemon, running_daemon, spec_text, wires_of
from wired.sim.cell import SimulatedCell, start_cell

SOUTH = "turntable1/SOUTH_CLIENT"


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    """The lab cell of 8 machines, unwired, on ephemeral ports."""
    async with start_cell() as running:
        yield running


async def request(
    daemon: Daemon, method: str, path: str, *, body: object = None, **headers: str
) -> tuple[int, str]:
    """One request to the daemon with ``headers`` (Host included when given): status, body."""

    def send() -> tuple[int, str]:
        data = None if body is None else json.dumps(body).encode()
        ask = urllib.request.Request(daemon.url + path, data=data, method=method)
        if data is not None:
            ask.add_header("Content-Type", "application/json")
        for name, value in headers.items():
            ask.add_header(name.replace("_", "-"), value)
        try:
            with urllib.request.urlopen(ask, timeout=5) as answer:
                return int(answer.status), answer.read().decode()
        except urllib.error.HTTPError as refused:
            return int(refused.code), refused.read().decode()

    return await asyncio.to_thread(send)


async def offered(daemon: Daemon, required: str, provider: str, *, within: float = 20) -> None:
    """Wait until the daemon offers ``provider`` for ``required`` (its pass has seen it)."""
    async with asyncio.timeout(within):
        while True:
            status, body = await request(daemon, "GET", f"/api/candidates?required={required}")
            if status == 200 and provider in {
                c["provider"] for c in json.loads(body)["candidates"]
            }:
                return
            await asyncio.sleep(0.1)


async def test_allow_edit_on_loopback_prints_a_link_whose_token_alone_edits(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """``--allow-edit`` without a token file prints the page's link with a token once (never
    as an event); an edit without it is 401, from a rebound name 403, with it 200."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell, omit=[SOUTH])))
    async with running_daemon(spec, "--allow-edit") as daemon:
        link = await daemon.page_link()
        token = link.split("#token=", 1)[1]
        assert sum(token in line for line in daemon.lines) == 1
        assert not any(token in json.dumps(event) for event in daemon.events)
        _, body = await request(daemon, "GET", "/api/cell")
        assert token not in body
        digest = json.loads(body)["spec"]["digest"]
        await offered(daemon, SOUTH, "plotter2/SyncServer")
        pick = {"required": SOUTH, "provider": "plotter2/SyncServer", "digest": digest}
        before = spec.read_text()

        assert (await request(daemon, "POST", "/api/edit", body=pick))[0] == 401
        rebound = f"rebind.attacker.example:{daemon.port}"
        status, refusal = await request(
            daemon,
            "POST",
            "/api/edit",
            body=pick,
            Host=rebound,
            Origin=f"http://{rebound}",
            Authorization=f"Bearer {token}",
        )
        assert (status, "--allowed-host" in refusal) == (403, True)
        assert spec.read_text() == before

        status, _ = await request(
            daemon, "POST", "/api/edit", body=pick, Authorization=f"Bearer {token}"
        )
        assert status == 200
        assert "plotter2/SyncServer" in spec.read_text()


async def test_an_allowed_host_is_answered_and_others_are_not(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """``--allowed-host wired.plant.example``: /status answers that name and the address, a
    rebinding name gets 403 naming the option."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec, "--allowed-host", "wired.plant.example") as daemon:
        assert (await request(daemon, "GET", "/status", Host="wired.plant.example"))[0] == 200
        assert (await request(daemon, "GET", "/status"))[0] == 200
        status, body = await request(daemon, "GET", "/metrics", Host="other.example")
        assert status == 403
        assert "--allowed-host" in body


async def test_a_layout_kept_in_the_state_dir_is_served_after_a_restart(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """``wired run --state-dir``: a layout a page posted is on disk, and the next daemon
    serves it under the same key before any page posted it again."""
    layout = json.loads((Path(__file__).parents[1] / "web" / "elk_lab_cell.json").read_text())
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    state = tmp_path / "state"
    state.mkdir()
    async with running_daemon(spec, "--state-dir", str(state)) as first:
        code, body = await request(first, "POST", "/api/layouts", body=layout)
        assert code == 201, body
        key = json.loads(body)["key"]
    assert (state / "layouts.json").is_file()
    async with running_daemon(spec, "--state-dir", str(state)) as second:
        code, body = await request(second, "GET", f"/api/layouts?keys={key}")
        assert code == 200, body
        assert json.loads(body) == {"layouts": {key: layout}}
