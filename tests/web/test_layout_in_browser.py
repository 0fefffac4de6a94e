"""The page's layout in headless Chromium: on the lab cell and on a line of 200 machines,
checked on the geometry the browser computes (the wires' points, the boxes' rectangles)."""

from __future__ import annotations

import os
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest

from tests.e2e.harness import running_daemon, spec_text, wires_of
from tests.web.conftest import Browser
from tests.web.fleet import FleetPage
from wired.sim.cell import SimulatedCell, start_cell

pytestmark = pytest.mark.slow

GEOMETRY = """
const svg = document.getElementById('graph');
const shift = document.getElementById('scene').transform.baseVal.getItem(0).matrix;
const width = Number(svg.dataset.width), height = Number(svg.dataset.height);
const boxes = [...document.querySelectorAll('g.machine, g.group.collapsed')].map(g => {
  const m = g.transform.baseVal.getItem(0).matrix;
  const r = g.querySelector('rect').getBBox();
  return {name: g.dataset.server || g.dataset.group,
          x: m.e + shift.e, y: m.f + shift.f, w: r.width, h: r.height};
});
const outside = [], through = [];
const paths = [...document.querySelectorAll('path.wire, g.bundle path')];
for (const p of paths) {
  const total = p.getTotalLength();
  const name = (p.dataset.required || 'bundle') + ' -> ' + (p.dataset.provider || '');
  for (let at = 0; at <= total; at += 3) {
    const q = p.getPointAtLength(at);
    const x = q.x + shift.e, y = q.y + shift.f;
    if (x < 0 || y < 0 || x > width || y > height) { outside.push([name, x, y]); break; }
    const hit = boxes.find(b => x > b.x + 1 && x < b.x + b.w - 1
      && y > b.y + 1 && y < b.y + b.h - 1);
    if (hit) { through.push([name, hit.name, x, y]); break; }
  }
}
return {boxes, wires: paths.length, outside, through};
"""
POSITIONS = (
    "return Object.fromEntries([...document.querySelectorAll('g.machine')]"
    ".map(g => [g.dataset.server, g.getAttribute('transform')]))"
)
DATA = "return document.getElementById('graph').dataset[arguments[0]]"
NOT_OK = (
    "const p = document.querySelector(`path.wire[data-required='${arguments[0]}']`);"
    " return p && p.dataset.state !== 'ok'"
)


FOCUSED = """
const g = document.getElementById('graph');
if (g.dataset.focus !== arguments[0]) return null;
const all = [...document.querySelectorAll('g.machine')];
const hit = document.querySelector(`g.machine[data-server='${arguments[0]}']`);
const r = hit.getBoundingClientRect(), pane = g.getBoundingClientRect();
return {matched: all.filter(m => m.classList.contains('match')).map(m => m.dataset.server),
        shown: all.length,
        onScreen: r.left >= pane.left && r.right <= pane.right && r.top >= pane.top
          && r.bottom <= pane.bottom};
"""
LINE_SCREENSHOT = "WIRED_LINE_SCREENSHOT"
"""Where the 200 machines' drawing is saved (docs/page-line.png), when set; the lab cell's
is tests/web/test_page_in_browser.py's (WIRED_PAGE_SCREENSHOT=docs/page.png)."""


async def search(browser: Browser, words: str) -> None:
    """Type ``words`` into the search box, as an operator would."""
    await browser.js(
        "const s = document.getElementById('search'); s.value = arguments[0];"
        " s.dispatchEvent(new Event('input'))",
        words,
    )


def drawn_ok(machines: int, wires: int) -> str:
    """A script true once ``machines`` are drawn and ``wires`` wires, all ok."""
    return (
        "const m = document.querySelectorAll('g.machine');"
        "const w = [...document.querySelectorAll('path.wire')];"
        f"return m.length === {machines} && w.length === {wires}"
        " && w.every(p => p.dataset.state === 'ok')"
    )


def assert_clean(geometry: dict[str, Any]) -> None:
    """No wire leaves the drawing, none passes through a box."""
    assert geometry["wires"] > 0
    assert geometry["outside"] == [], geometry["outside"][:5]
    assert geometry["through"] == [], geometry["through"][:5]


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    """The lab cell of 8 machines, unwired, on ephemeral ports."""
    async with start_cell() as running:
        yield running


async def test_the_lab_cell_reads_as_the_line_and_a_repair_moves_nothing(
    cell: SimulatedCell, browser: Browser, tmp_path: Path
) -> None:
    """On the lab cell every machine is drawn, no wire leaves the drawing or crosses a box,
    the line reads left to right (input, turntable1, turntable2, output) with each
    turntable's plotters north and south of it; a wire cleared behind the back and repaired
    changes colour without laying the cell out again; a search moves the view onto a
    machine."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec) as daemon:
        await browser.open(daemon.url + "/")
        await browser.until(drawn_ok(8, 8), within=30, what="8 machines and 8 wires ok")
        geometry = await browser.js(GEOMETRY)
        assert_clean(geometry)
        x = {b["name"]: b["x"] for b in geometry["boxes"]}
        assert sorted(x) == sorted(cell.machines)
        assert x["input1"] < x["turntable1"] < x["turntable2"] < x["output1"]
        y = {b["name"]: b["y"] for b in geometry["boxes"]}
        stations = [("plotter1", "turntable1", "plotter2"), ("plotter3", "turntable2", "plotter4")]
        for north, turntable, south in stations:  # plotters north and south, as in the cell
            assert y[north] < y[turntable] < y[south]
            assert x[north] == x[turntable] == x[south]
        before, layouts = await browser.js(POSITIONS), await browser.js(DATA, "drawn")
        cell.set_latency("turntable1", 0.3)  # the repair's calls take long enough to be seen
        await cell.clear_wire("turntable1", "NORTH_CLIENT")
        ref = "turntable1/NORTH_CLIENT"
        await browser.until(NOT_OK, ref, within=10, what="the cleared wire not ok")
        cell.set_latency("turntable1", 0)
        await browser.until(drawn_ok(8, 8), within=20, what="the wire repaired")
        assert await browser.js(POSITIONS) == before
        assert await browser.js(DATA, "drawn") == layouts  # recoloured, not laid out again
        await search(browser, "plotter3")
        focused = await browser.until(FOCUSED, "plotter3", within=5, what="the view on plotter3")
        assert focused == {"matched": ["plotter3"], "shown": 8, "onScreen": True}


@pytest.fixture
async def line(tmp_path: Path) -> AsyncIterator[FleetPage]:
    """25 lab cells, each a group in the spec: 200 machines, converged."""
    async with FleetPage(tmp_path, copies=25) as page:
        yield page


async def test_200_machines_are_drawn_in_groups_with_no_wire_out_or_through_a_box(
    line: FleetPage, browser: Browser
) -> None:
    """At 200 machines every machine is drawn within its group's box, and no wire leaves the
    drawing or crosses a box; the groups are packed in rows, not stacked in one column (how
    fast: bench/page.py)."""
    await browser.open(line.url + "/")
    await browser.until(drawn_ok(200, 200), within=20, what="200 machines and 200 wires")
    assert_clean(await browser.js(GEOMETRY))
    groups = await browser.js(
        "return [...document.querySelectorAll('g.group')].map(g => {"
        " const m = g.transform.baseVal.getItem(0).matrix; const r = g.querySelector('rect');"
        " const inside = [...document.querySelectorAll('g.machine')]"
        "  .filter(x => x.dataset.server.startsWith(g.dataset.group + '-')).every(x => {"
        "   const n = x.transform.baseVal.getItem(0).matrix;"
        "   return n.e >= m.e && n.f >= m.f && n.e <= m.e + r.width.baseVal.value"
        "     && n.f <= m.f + r.height.baseVal.value; });"
        " return [g.dataset.group, m.e, m.f, inside]; })"
    )
    assert len(groups) == 25
    assert all(inside for *_, inside in groups), [g for g in groups if not g[3]]
    assert len({round(x) for _, x, _, _ in groups}) > 1  # more than one column


async def test_a_second_browser_draws_the_line_from_the_daemons_layout(
    line: FleetPage, browser: Browser
) -> None:
    """A browser that keeps no layout lays the 200 machines out with ELK and gives the daemon
    the layout of their one shape (the 25 cells alike); another that keeps none then draws
    the same line without starting ELK: every machine where the first drew it, no wire out
    of the drawing or through a box."""
    await browser.open(line.url + "/")
    await browser.js("localStorage.clear()")
    await browser.open("about:blank")
    await browser.open(line.url + "/")
    await browser.until(drawn_ok(200, 200), within=30, what="200 machines laid out by ELK")
    assert await browser.js("return window.WiredLayout.ready() !== null")  # ELK ran
    await browser.until(  # the page's post, not waited for by its drawing
        "return window.WiredLayout.posting() === 0", within=10, what="the layout posted"
    )
    assert len(line.layouts) == 1
    first = await browser.js(POSITIONS)
    await browser.js("localStorage.clear()")
    await browser.open("about:blank")
    await browser.open(line.url + "/")
    await browser.until(drawn_ok(200, 200), within=20, what="200 machines from the daemon")
    assert await browser.js("return window.WiredLayout.ready() === null")  # ELK not started
    assert await browser.js(POSITIONS) == first
    assert_clean(await browser.js(GEOMETRY))


async def test_groups_collapse_to_one_box_with_their_wire_counts(
    line: FleetPage, browser: Browser
) -> None:
    """Collapse groups draws 25 boxes, each counting its 8 wires; a wire cleared behind the
    back shows on its group's count; expand redraws the 200 machines."""
    await browser.open(line.url + "/")
    await browser.until(drawn_ok(200, 200), within=20, what="200 machines")
    await browser.click("#collapse")
    await browser.until(
        "return document.querySelectorAll('g.group.collapsed').length === 25"
        " && !document.querySelector('g.machine')",
        within=10,
        what="25 collapsed groups",
    )
    counts = await browser.js(
        "return [...document.querySelectorAll('g.group.collapsed')].map(g => g.dataset.wires)"
    )
    assert counts == ["8"] * 25
    collapsed = await browser.js(GEOMETRY)
    assert (collapsed["outside"], collapsed["through"], len(collapsed["boxes"])) == ([], [], 25)
    line.world.servers["c007-turntable1"].capabilities["SOUTH_CLIENT"].wires = []
    line.world.fail["c007-turntable1/SOUTH_CLIENT"] = "BadUserAccessDenied"
    await line.settle()
    await browser.until(
        "const g = document.querySelector(\"g.group[data-group='c007']\");"
        " return g && g.dataset.notOk === '1' && g.classList.contains('attention')",
        within=10,
        what="c007 counting one wire not ok",
    )
    await browser.click("#expand")
    await browser.until(
        "return document.querySelectorAll('g.machine').length === 200",
        within=10,
        what="200 machines again",
    )


async def test_search_highlights_and_focuses_a_machine_of_200(
    line: FleetPage, browser: Browser
) -> None:
    """Fitted, 200 machines read by group: each group's name written across its box, the
    capabilities' rows not drawn; typing a machine's name highlights it, dims the others
    (none hidden) and moves the view onto it, its box then on the screen with its rows."""
    await browser.open(line.url + "/")
    await browser.until(drawn_ok(200, 200), within=20, what="200 machines")
    far = await browser.js(
        "return {far: document.getElementById('graph').classList.contains('far'),"
        " labels: [...document.querySelectorAll('text.glabel')]"
        "  .filter(t => getComputedStyle(t).display !== 'none').map(t => t.textContent),"
        " rows: document.querySelectorAll('g.cap').length}"
    )
    assert far == {"far": True, "labels": [f"c{i:03d}" for i in range(25)], "rows": 0}
    if path := os.environ.get(LINE_SCREENSHOT):  # WIRED_LINE_SCREENSHOT=docs/page-line.png
        await browser.screenshot(Path(path))
    fitted = float(await browser.js(DATA, "zoom"))
    await search(browser, "c013-turntable2")
    state = await browser.until(
        FOCUSED, "c013-turntable2", within=5, what="the view on c013-turntable2"
    )
    assert state == {"matched": ["c013-turntable2"], "shown": 200, "onScreen": True}
    assert float(await browser.js(DATA, "zoom")) > 3 * fitted
    near = await browser.js(
        "const all = [...document.querySelectorAll('g.machine')];"
        "return {dimmed: getComputedStyle(all[0]).opacity,"
        " rows: document.querySelectorAll(\"g.machine[data-server='c013-turntable2'] g.cap\")"
        "  .length, far: document.getElementById('graph').classList.contains('far')}"
    )
    assert float(near["dimmed"]) < 1
    assert (near["rows"], near["far"]) == (8, False)


async def test_a_position_hint_places_its_group_on_the_plan_of_the_line(
    tmp_path: Path, browser: Browser
) -> None:
    """Cells whose turntable1 has a position stand at their row and column of the plan (c003
    top left, c002 top right, c001 and c000 below), whatever the spec's order; a cell with
    none is drawn below the plan; no wire leaves the drawing or crosses a box."""
    plan = {0: (1, 1), 1: (1, 0), 2: (0, 1), 3: (0, 0)}
    async with FleetPage(tmp_path, copies=5, positions=plan) as page:
        await browser.open(page.url + "/")
        await browser.until(drawn_ok(40, 40), within=20, what="40 machines")
        boxes = await browser.js(
            "return Object.fromEntries([...document.querySelectorAll('g.group')].map(g => {"
            " const m = g.transform.baseVal.getItem(0).matrix;"
            " const r = g.querySelector('rect.gbox');"
            " return [g.dataset.group, [m.e, m.f, r.width.baseVal.value, r.height.baseVal.value]];"
            " }))"
        )
        assert_clean(await browser.js(GEOMETRY))
    x = {name: box[0] for name, box in boxes.items()}
    y = {name: box[1] for name, box in boxes.items()}
    assert x["c003"] == x["c001"] < x["c002"] == x["c000"]
    assert y["c003"] == y["c002"] < y["c001"] == y["c000"]
    bottom = max(box[1] + box[3] for name, box in boxes.items() if name != "c004")
    assert y["c004"] > bottom


async def test_a_repair_arrives_as_a_delta_and_a_gap_resyncs(
    line: FleetPage, browser: Browser
) -> None:
    """A wire cleared behind the back recolours as a delta (no new layout, no new whole
    document); the drift-only view dims every machine but its two ends; a delta for a
    version the page does not hold makes it reconnect and take the whole document."""
    await browser.open(line.url + "/")
    await browser.until(drawn_ok(200, 200), within=20, what="200 machines")
    layouts = await browser.js(DATA, "drawn")
    line.world.servers["c020-turntable2"].capabilities["EAST_CLIENT"].wires = []
    line.world.fail["c020-turntable2/EAST_CLIENT"] = "BadUserAccessDenied"
    await line.settle()
    ref = "c020-turntable2/EAST_CLIENT"
    await browser.until(NOT_OK, ref, within=10, what="the wire not ok")
    assert await browser.js(DATA, "drawn") == layouts
    assert int(await browser.js(DATA, "updates")) >= 1
    await browser.click("#drift-only")
    bright = await browser.js(
        "return [...document.querySelectorAll('g.machine')]"
        ".filter(g => getComputedStyle(g).opacity === '1').map(g => g.dataset.server).sort()"
    )
    assert bright == ["c020-output1", "c020-turntable2"]
    seq = int(await browser.js(DATA, "seq"))
    await browser.js(
        "window.wiredPage.receive('delta', {base: arguments[0] - 3, seq: arguments[0] + 1,"
        " set: {}, servers: [], wires: [], wiresRemoved: [], events: []})",
        seq,
    )
    await browser.until(
        "const g = document.getElementById('graph').dataset;"
        " return g.resyncs === '1' && g.seq === arguments[0]",
        str(seq),
        within=10,
        what="a resync to the daemon's version",
    )
