"""The layouts the daemon keeps for its pages (``wired.web.layouts``), without a browser: a
layout is kept only if it draws its own graph, and the store stays bounded."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from wired.web.layouts import LayoutRefused, LayoutStore, refusal, shape_key

RECORDED = json.loads((Path(__file__).parent / "elk_lab_cell.json").read_text())
"""ELK's layout of one lab cell as its own group (the block of each of the 25 cells at 200
machines), as the page computed it in Chromium and keeps it (``layout.js``'s ``compact``)."""


def lab() -> tuple[dict[str, Any], dict[str, Any]]:
    """ELK's graph of the lab cell and its layout, copies to change."""
    return json.loads(RECORDED["shape"]), copy.deepcopy(RECORDED["layout"])


def test_elks_layout_of_the_lab_cell_draws_its_graph() -> None:
    """The layout ELK computed in the browser passes the check as it is."""
    assert refusal(*lab()) is None


def broken(change: str) -> dict[str, Any]:
    """The lab cell's layout with one fault."""
    _, layout = lab()
    nodes, edges = layout["nodes"], layout["edges"]
    if change == "resized":
        nodes["n0"][2] = 100
    elif change == "overlapping":
        nodes["n0"][:2] = [nodes["n2"][0] + 10, nodes["n2"][1] + 10]
    elif change == "through a box":  # e3 (n0 to n2) detoured across n3
        edges["e3"] = [[264, 345], [270, 345], [270, 100], [650, 100], [650, 345], [284, 345]]
    elif change == "off its port":
        edges["e0"][0][1] += 20
    elif change == "diagonal":
        edges["e7"] = [[556, 364], [576, 212]]
    elif change == "outside":
        edges["e0"] = [[556, 288], [556, -40], [576, -40], [576, 288]]
    elif change == "unplaced":
        del nodes["n1"]
    elif change == "extra node":
        nodes["n9"] = [0, 0, 1, 1]
    elif change == "unrouted":
        del edges["e4"]
    elif change == "huge":
        layout["width"] = 10**7
        nodes["g0"][2] = 10**7 - 20
    elif change == "out of its group":
        nodes["g0"][3] = 100
    elif change == "not numbers":
        nodes["n0"][0] = "10"
    return layout


@pytest.mark.parametrize(
    ("change", "why"),
    [
        ("resized", "node n0 is not drawn at its size"),
        ("overlapping", "overlap"),
        ("through a box", "edge e3 passes through node n3"),
        ("off its port", "edge e0 does not end at its port n2:E:111"),
        ("diagonal", "edge e7 is not orthogonal"),
        ("outside", "edge e0 leaves the drawing"),
        ("unplaced", "node n1 is not placed"),
        ("extra node", "the layout places nodes the graph does not have"),
        ("unrouted", "the layout's edges are not the graph's"),
        ("huge", "the drawing is far larger than its boxes"),
        ("out of its group", "is outside its group g0"),
        ("not numbers", "the layout is malformed"),
    ],
)
def test_a_layout_that_does_not_draw_its_graph_is_refused_saying_why(change: str, why: str) -> None:
    """A box at another size, two boxes overlapping, a wire through a box, off its port,
    diagonal or out of the drawing, a node or a wire missing or added, a drawing far larger
    than its boxes, a box out of its group, a coordinate that is no number: each refused."""
    graph, _ = lab()
    found = refusal(graph, broken(change))
    assert found is not None
    assert why in found, found


def test_the_first_layout_kept_for_a_shape_stays() -> None:
    """A shape's layout is kept under its key; another valid layout of the same shape posted
    later changes nothing (every browser draws the cell the same way)."""
    store = LayoutStore()
    key, new = store.put(RECORDED["shape"], RECORDED["layout"])
    assert (key, new, len(store)) == (shape_key(RECORDED["shape"]), True, 1)
    _, moved = lab()
    moved["width"] += 40  # the same boxes, in a wider drawing: valid too
    assert store.put(RECORDED["shape"], moved) == (key, False)
    assert store.get(key) == {"shape": RECORDED["shape"], "layout": RECORDED["layout"]}
    assert store.get("00000000") is None


def test_a_refused_layout_is_not_kept() -> None:
    """A layout that fails the check, or a shape that is not JSON: LayoutRefused, nothing kept."""
    store = LayoutStore()
    with pytest.raises(LayoutRefused, match="passes through node n3"):
        store.put(RECORDED["shape"], broken("through a box"))
    with pytest.raises(LayoutRefused, match="not JSON"):
        store.put("{", RECORDED["layout"])
    assert len(store) == 0


def shifted(n: int) -> tuple[str, dict[str, Any]]:
    """The lab cell's graph with its first box ``n`` pixels taller: another shape."""
    graph, layout = lab()
    graph["children"][0]["children"][0]["height"] += n
    layout["nodes"]["n0"][3] += n
    return json.dumps(graph), layout


def test_the_store_keeps_the_most_recent_within_its_bounds() -> None:
    """Beyond ``max_layouts`` shapes, or ``max_bytes``, the least recently used goes first."""
    store = LayoutStore(max_layouts=3)
    keys = [store.put(*shifted(n))[0] for n in range(3)]
    assert store.get(keys[0]) is not None  # used: now the most recent
    store.put(*shifted(3))
    assert [store.get(k) is not None for k in keys] == [True, False, True]
    small = LayoutStore(max_bytes=2 * len(json.dumps(RECORDED)))
    for n in range(4):
        small.put(*shifted(n))
    assert len(small) == 2


def test_the_key_is_fnv1a_of_the_utf8_as_the_page_computes_it() -> None:
    """FNV-1a (32 bits) of the UTF-8: the reference values, and a name that is not ASCII."""
    assert [shape_key(s) for s in ("", "a", "foobar")] == ["811c9dc5", "e40c292c", "bf9cf968"]
    assert shape_key("é") != shape_key("e")
