"""The operator's page in headless Chromium, against the simulated cell and ``wired run``."""

from __future__ import annotations

import os
import shutil
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import running_daemon, spec_text, wires_of
from tests.web.conftest import Browser
from wired.sim.cell import SimulatedCell, start_cell

pytestmark = pytest.mark.slow

MACHINES = (
    "return [...document.querySelectorAll('g.machine')].map(g => [g.dataset.server, g.dataset.up])"
)
WIRES = (
    "return [...document.querySelectorAll('path.wire')]"
    ".map(p => [p.dataset.required, p.dataset.provider, p.dataset.state])"
)
CAP = "document.querySelector(`g.cap[data-ref='${arguments[0]}']`)"
CAP_STATE = f"const c = {CAP}; return c && c.dataset.state"
NOT_OK = f"const c = {CAP}; return c && c.dataset.state !== 'ok' && c.dataset.state"
PLOTTER2 = "#pick-list button[data-provider='plotter2/SyncServer']"
SCREENSHOTS = "WIRED_PAGE_SCREENSHOT"


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    """The lab cell of 8 machines, unwired, on ephemeral ports."""
    async with start_cell() as running:
        yield running


def wired_to(cell: SimulatedCell, turntable: str, side: str) -> str | None:
    """The machine a turntable side is wired to, as the turntable itself knows it."""
    active = cell.side(turntable, side).wire
    if active is None:
        return None
    endpoint = active.wire.remote_endpoint.rstrip("/")
    return next(m for m in cell.machines if cell.endpoint(m).rstrip("/") == endpoint)


def all_good(wires: int) -> str:
    """A script true once the 8 machines are up and ``wires`` wires are drawn, all ok."""
    return (
        "const m = [...document.querySelectorAll('g.machine')];"
        "const w = [...document.querySelectorAll('path.wire')];"
        "return m.length === 8 && m.every(g => g.dataset.up === 'true')"
        f" && w.length === {wires} && w.every(p => p.dataset.state === 'ok')"
    )


async def test_the_cell_shows_good_then_a_removed_wire_drifts_and_returns_then_a_server_down(
    cell: SimulatedCell, browser: Browser, tmp_path: Path
) -> None:
    """8 machines and 8 wires show good; a wire cleared behind the back shows drift and comes
    back without a reload; a stopped server shows down, and the wire needing it waits."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec) as daemon:
        await browser.open(daemon.url + "/")
        await browser.until(all_good(8), within=30, what="8 machines up and 8 wires ok")
        assert sorted(name for name, _ in await browser.js(MACHINES)) == sorted(cell.machines)
        assert await browser.js("return document.getElementById('live').textContent") == "live"
        await browser.screenshot(tmp_path / "1-good.png")
        if path := os.environ.get(SCREENSHOTS):  # WIRED_PAGE_SCREENSHOT=docs/page.png
            shutil.copy(tmp_path / "1-good.png", path)

        # The page reloads nothing from here on: a marker set now must survive.
        await browser.js("window.notReloaded = true")
        cell.set_latency("turntable1", 0.3)  # the repair's calls take long enough to be seen
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        state = await browser.until(
            NOT_OK, "turntable1/NORTH_CLIENT", within=10, what="turntable1/NORTH_CLIENT not ok"
        )
        assert state in {"drift", "applying"}
        await browser.screenshot(tmp_path / "2-drift.png")
        cell.set_latency("turntable1", 0)
        await browser.until(all_good(8), within=20, what="the wire repaired")
        assert await browser.js("return window.notReloaded === true")
        assert wired_to(cell, "turntable1", "NORTH") == "plotter1"

        await cell.stop_machine("plotter4")
        await browser.until(
            "const g = document.querySelector(\"g.machine[data-server='plotter4']\");"
            " return g && g.dataset.up === 'false'",
            within=20,
            what="plotter4 down",
        )
        badge = await browser.js(
            "return document.querySelector(\"g.machine[data-server='plotter4'] "
            "[data-testid='server-state']\").textContent"
        )
        assert "down" in badge
        await browser.screenshot(tmp_path / "3-server-down.png")


COMMENTED = "# the lab cell, kept by hand\n"


async def test_picking_plotter2_for_turntable1_south_writes_the_spec_and_rewires(
    cell: SimulatedCell, browser: Browser, tmp_path: Path
) -> None:
    """Without its SOUTH wire turntable1's side shows unwired; picking plotter2 and Apply
    (the page opened from the link wired run printed, with its token) writes the spec with
    its comments kept, and the daemon wires it."""
    spec = tmp_path / "spec.yaml"
    text = spec_text(cell, wires_of(cell, omit=["turntable1/SOUTH_CLIENT"]))
    text = COMMENTED + text.replace("wires:\n", "wires:  # who feeds whom\n")
    spec.write_text(text)
    async with running_daemon(spec, "--allow-edit") as daemon:
        link = await daemon.page_link()
        assert link.startswith(daemon.url + "/#token=")
        await browser.open(link)
        await browser.until(all_good(7), within=30, what="7 wires ok")
        # The token is kept for the tab and out of the address bar (bookmarks, screen shares).
        assert await browser.js("return location.href") == daemon.url + "/"
        assert await browser.js("return document.getElementById('token-label').hidden")
        ref = "turntable1/SOUTH_CLIENT"
        assert await browser.until(CAP_STATE, ref, within=5, what="the SOUTH side") == "unwired"
        await browser.click(f"g.cap[data-ref='{ref}'] text.id")
        await browser.until(
            f'return document.querySelector("{PLOTTER2}")',
            within=5,
            what="plotter2 among the compatible providers",
        )
        await browser.screenshot(tmp_path / "4-candidates.png")
        await browser.click(PLOTTER2)
        diff = await browser.until(
            "const d = document.getElementById('pick-diff'); return !d.hidden && d.textContent",
            within=5,
            what="the diff",
        )
        assert f"+  - {{required: {ref}, provided: plotter2/SyncServer}}" in diff
        await browser.js("document.getElementById('by').value = 'browser-test'")
        await browser.click("#apply")
        result = await browser.until(
            "return document.getElementById('pick-result').textContent", within=5, what="a result"
        )
        assert result.startswith("Written"), result
        written = spec.read_text()
        assert written.startswith(COMMENTED)
        assert "wires:  # who feeds whom\n" in written
        assert f"{{required: {ref}, provided: plotter2/SyncServer}}" in written
        await browser.until(all_good(8), within=20, what="8 wires ok after the edit")
        await browser.screenshot(tmp_path / "5-applied.png")
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable1", "SOUTH") == "plotter2", within=10
        )
        edited = await daemon.wait_for_event("spec.edited", within=5)
        assert (edited["by"], edited["required"], edited["provided"]) == (
            "browser-test",
            ref,
            "plotter2/SyncServer",
        )
