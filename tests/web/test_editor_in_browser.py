"""The engineer's editor in headless Chromium, against the simulated cell and ``wired run``:
the diff previewed before writing, undo, the keyboard, the providers ranked with why."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import Daemon, running_daemon, spec_text, wires_of
from tests.web.conftest import Browser
from tests.web.test_page_in_browser import CAP_STATE, PLOTTER2, all_good, wired_to
from wired.sim.cell import SimulatedCell, start_cell

pytestmark = pytest.mark.slow

SOUTH = "turntable1/SOUTH_CLIENT"
SOUTH_LINE = f"  - {{required: {SOUTH}, provided: plotter2/SyncServer}}"
DIFF = "const d = document.getElementById('pick-diff'); return !d.hidden && d.textContent"
RESULT = "return document.getElementById('pick-result').textContent"
ACTIVE = (
    "const a = document.activeElement;"
    " return a && (a.dataset.ref || a.dataset.provider || a.id || a.tagName)"
)


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    """The lab cell of 8 machines, unwired, on ephemeral ports."""
    async with start_cell() as running:
        yield running


def without_south(cell: SimulatedCell, spec: Path) -> str:
    """Write the lab cell's spec without turntable1's SOUTH wire; its text."""
    text = "# kept by hand\n" + spec_text(cell, wires_of(cell, omit=[SOUTH]))
    spec.write_text(text)
    return text


async def opened(daemon: Daemon, browser: Browser) -> None:
    """The page opened from the link with the token, the 7 wires drawn ok."""
    await browser.open(await daemon.page_link())
    await browser.until(all_good(7), within=30, what="7 wires ok")
    assert await browser.until(CAP_STATE, SOUTH, within=5, what="the SOUTH side") == "unwired"


async def press(browser: Browser, *keys: str) -> None:
    """Send keys to whatever has the focus, as a keyboard would."""
    from selenium.webdriver.common.action_chains import ActionChains

    def send() -> None:
        ActionChains(browser.driver).send_keys(*keys).perform()

    await asyncio.to_thread(send)


async def test_the_preview_shows_the_exact_changed_lines_and_only_confirm_writes(
    cell: SimulatedCell, browser: Browser, tmp_path: Path
) -> None:
    """Picking plotter2 shows the unified diff of the file (the one added line with its
    context) and writes nothing; Apply writes exactly that change and the daemon wires it."""
    spec = tmp_path / "spec.yaml"
    before = without_south(cell, spec)
    async with running_daemon(spec, "--allow-edit") as daemon:
        await opened(daemon, browser)
        await browser.click(f"g.cap[data-ref='{SOUTH}'] text.id")
        await browser.until(f'return document.querySelector("{PLOTTER2}")', within=5, what="p2")
        await browser.click(PLOTTER2)
        diff = await browser.until(DIFF, within=5, what="the diff")
        changed = [
            line
            for line in diff.splitlines()
            if line.startswith(("+", "-")) and not line.startswith(("+++", "---"))
        ]
        assert changed == ["+" + SOUTH_LINE]
        assert diff.startswith("--- a/spec.yaml\n+++ b/spec.yaml\n@@ ")
        assert await browser.js("return !document.getElementById('pick-hint').hidden")
        assert await browser.js(RESULT) == ""
        await asyncio.sleep(0.5)  # time for a write that should not happen
        assert spec.read_text() == before
        assert daemon.named("spec.edited") == []
        await browser.click("#apply")
        result = await browser.until(RESULT + ".startsWith('Written')", within=5, what="written")
        assert result
        assert spec.read_text() == before.replace("policy:", SOUTH_LINE + "\npolicy:", 1)
        await browser.until(all_good(8), within=20, what="8 wires ok after the edit")
        assert wired_to(cell, "turntable1", "SOUTH") == "plotter2"


async def test_undo_restores_the_previous_file_byte_for_byte_and_the_daemon_rewires_back(
    cell: SimulatedCell, browser: Browser, tmp_path: Path
) -> None:
    """After an edit from the page, Undo previews the reverse diff, writes only on confirm,
    restores the file byte for byte and the daemon unwires the side again; a second Undo
    says there is nothing to undo."""
    spec = tmp_path / "spec.yaml"
    without_south(cell, spec)
    original = spec.read_bytes()
    async with running_daemon(spec, "--allow-edit") as daemon:
        await opened(daemon, browser)
        await browser.click(f"g.cap[data-ref='{SOUTH}'] text.id")
        await browser.until(f'return document.querySelector("{PLOTTER2}")', within=5, what="p2")
        await browser.click(PLOTTER2)
        await browser.until(DIFF, within=5, what="the diff")
        await browser.click("#apply")
        await browser.until(RESULT + ".startsWith('Written')", within=5, what="written")
        await browser.until(all_good(8), within=20, what="8 wires ok after the edit")
        assert (tmp_path / "spec.yaml.previous").read_bytes() == original

        await browser.click("#undo")
        diff = await browser.until(DIFF, within=5, what="the undo's diff")
        assert "-" + SOUTH_LINE + "\n" in diff
        assert spec.read_bytes() != original  # nothing written before the confirm
        await browser.click("#apply")
        await browser.until(RESULT + ".startsWith('Restored')", within=5, what="restored")
        assert spec.read_bytes() == original
        await daemon.wait_for_event("spec.undone", within=5)
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable1", "SOUTH") is None, within=20
        )
        # The page draws no wire from the side any more.
        await browser.until(
            f"return !document.querySelector(`path.wire[data-required='{SOUTH}']`)",
            within=20,
            what="no wire from the SOUTH side",
        )

        await browser.click("#undo")
        message = await browser.until(RESULT, within=5, what="nothing to undo")
        assert message.startswith("Nothing to undo"), message
        assert spec.read_bytes() == original


async def test_pick_and_confirm_with_the_keyboard_only(
    cell: SimulatedCell, browser: Browser, tmp_path: Path
) -> None:
    """Tab reaches the unwired side (with a visible focus), Enter lists its providers with
    the first focused, arrows move among them, Enter previews and focuses Apply, Escape goes
    back to the providers, Enter then Enter again writes the spec."""
    spec = tmp_path / "spec.yaml"
    without_south(cell, spec)
    from selenium.webdriver.common.keys import Keys

    async with running_daemon(spec, "--allow-edit") as daemon:
        await opened(daemon, browser)
        await browser.js("document.activeElement && document.activeElement.blur()")
        for _ in range(300):
            await press(browser, Keys.TAB)
            if await browser.js(ACTIVE) == SOUTH:
                break
        else:
            raise AssertionError(f"Tab never reached {SOUTH}")
        stroke = await browser.js(
            "return getComputedStyle(document.activeElement.querySelector('rect.row')).stroke"
        )
        assert stroke not in ("", "none"), stroke  # the focus is visible on the drawing
        await press(browser, Keys.ENTER)
        first = await browser.until(
            "const a = document.activeElement;"
            " return a && a.closest('#pick-list') && a.dataset.rank === '1' && a.dataset.provider",
            within=5,
            what="the first provider focused",
        )
        count = await browser.js("return document.querySelectorAll('#pick-list button').length")
        if count > 1:
            await press(browser, Keys.ARROW_DOWN)
            assert await browser.js(ACTIVE) != first
            await press(browser, Keys.ARROW_UP)
            assert await browser.js(ACTIVE) == first
        while await browser.js(ACTIVE) != "plotter2/SyncServer":
            before = await browser.js(ACTIVE)
            await press(browser, Keys.ARROW_DOWN)
            assert await browser.js(ACTIVE) != before, "plotter2 is not among the providers"
        outline = await browser.js("return getComputedStyle(document.activeElement).outlineStyle")
        assert outline != "none"
        await press(browser, Keys.ENTER)
        await browser.until(DIFF, within=5, what="the diff")
        assert await browser.until(
            "return document.activeElement.id === 'apply'", within=5, what="Apply focused"
        )
        await press(browser, Keys.ESCAPE)
        assert await browser.js("return document.getElementById('pick-diff').hidden")
        assert await browser.js(ACTIVE) == "plotter2/SyncServer"
        await press(browser, Keys.ENTER)
        await browser.until(
            "return document.activeElement.id === 'apply'", within=5, what="Apply focused again"
        )
        await press(browser, Keys.ENTER)
        await browser.until(RESULT + ".startsWith('Written')", within=5, what="written")
        assert SOUTH_LINE in spec.read_text()
        await browser.until(all_good(8), within=20, what="8 wires ok after the edit")
        await press(browser, Keys.ESCAPE)
        assert await browser.js("return document.getElementById('pick').hidden")
        assert await browser.js(ACTIVE) == SOUTH  # back on the drawing where it began


async def test_candidates_come_ranked_with_their_reasons(
    cell: SimulatedCell, browser: Browser, tmp_path: Path
) -> None:
    """The providers of a wired side are listed in the daemon's rank, the one it uses first,
    each with its reasons (type, use, room) written beside it."""
    spec = tmp_path / "spec.yaml"
    without_south(cell, spec)
    async with running_daemon(spec, "--allow-edit") as daemon:
        await opened(daemon, browser)
        await browser.click("g.cap[data-ref='turntable1/NORTH_CLIENT'] text.id")
        shown = await browser.until(
            "const b = [...document.querySelectorAll('#pick-list button')];"
            " return b.length && b.map(x => [x.dataset.rank, x.dataset.provider,"
            " x.querySelector('.why').textContent])",
            within=5,
            what="the ranked providers",
        )
        assert [rank for rank, _, _ in shown] == [str(n) for n in range(1, len(shown) + 1)]
        _, provider, why = shown[0]
        assert provider == "plotter1/SyncServer"
        assert why.startswith("same type")
        assert "used by this consumer now, as the spec says" in why
        assert "room: keeps this consumer (used by 1 of 1)" in why
        free = {p: w for _, p, w in shown}["plotter2/SyncServer"]
        assert "room: 1 free (used by 0 of 1)" in free
        assert all("room:" in w for _, _, w in shown)


async def test_a_stale_preview_is_refused_in_the_page(
    cell: SimulatedCell, browser: Browser, tmp_path: Path
) -> None:
    """A spec changed by hand after the preview makes Apply say Refused (409), and the hand
    edit stays as it is, even once the daemon has loaded it."""
    spec = tmp_path / "spec.yaml"
    without_south(cell, spec)
    async with running_daemon(spec, "--allow-edit") as daemon:
        await opened(daemon, browser)
        await browser.click(f"g.cap[data-ref='{SOUTH}'] text.id")
        await browser.until(f'return document.querySelector("{PLOTTER2}")', within=5, what="p2")
        await browser.click(PLOTTER2)
        await browser.until(DIFF, within=5, what="the diff")
        by_hand = spec.read_text().replace("# kept by hand", "# kept by hand, changed meanwhile")
        spec.write_text(by_hand)
        await daemon.wait_for_event(
            "spec.loaded", within=10, where=lambda e: e.get("generation", 0) > 1
        )
        await browser.click("#apply")
        result = await browser.until(RESULT + ".startsWith('Refused')", within=5, what="refused")
        assert result
        assert "409" in await browser.js(RESULT)
        assert "the spec changed since this page read it" in await browser.js(RESULT)
        assert spec.read_text() == by_hand
        assert daemon.named("spec.edited") == []
