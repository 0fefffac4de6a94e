"""Layouts the page computed, kept by the daemon so that a browser that has none draws at once.

A layout is ELK's answer for one block of the drawing (see ``assets/layout.js``): the graph
the page gave ELK (``shape``, its JSON text: sizes, ports, wires, options, local names) and
where ELK put each node and routed each wire (``layout``). ELK needs about a second of CPU
to compile and warm up in a browser, whatever the size of the cell; the first page that
lays a shape out posts it here, and every page opened later in another browser reads it
instead of starting ELK.

Keeping one is not a write of the spec and changes no call, so it asks for no token (a
daemon without ``--allow-edit``, the default, keeps them too); another site's page cannot
post one (``wired.observability.guard`` refuses it before any route), and the body must be
JSON. What any process of the box could still post is checked (``refusal``): a layout is
kept only if it draws its own graph, every node at its size, no two boxes overlapping,
every wire orthogonal from its port to its port, through no box, inside the drawing. So a
layout served is a correct drawing of the graph it is kept for; the page takes it only for
that same graph (it compares the shape, the key is a short hash). The first layout kept
for a shape stays: every browser draws the same cell the same way.
"""

from __future__ import annotations

import itertools
import json
import math
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

MAX_LAYOUTS = 256
"""Shapes kept at most (the oldest goes first), as the browser keeps its own."""
MAX_BYTES = 4 * 1024 * 1024
"""Bytes of shapes and layouts kept at most: a bound on what a loop of posts can pin."""
TOLERANCE = 1.0
"""Pixels: ELK's coordinates are floats; a port or an edge may be off by rounding."""
SLACK = 200.0
"""Pixels of room per node, on each axis, beyond the nodes' own sizes: ELK's spacing and
padding are tens of pixels, and a layout much larger than its boxes is no drawing."""


def shape_key(shape: str) -> str:
    """The short name of a shape in URLs: FNV-1a (32 bits) of its UTF-8, in hex, as
    ``layout.js`` computes it. Not a digest: the page compares the shape itself."""
    value = 0x811C9DC5
    for byte in shape.encode():
        value = ((value ^ byte) * 0x01000193) & 0xFFFFFFFF
    return f"{value:08x}"


@dataclass(frozen=True, slots=True)
class _Box:
    x: float
    y: float
    w: float
    h: float

    def contains(self, x: float, y: float, tolerance: float) -> bool:
        return (
            self.x - tolerance <= x <= self.x + self.w + tolerance
            and self.y - tolerance <= y <= self.y + self.h + tolerance
        )

    def crossed_by(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether the axis-parallel segment ``a``-``b`` enters the box's inside."""
        x0, x1 = sorted((a[0], b[0]))
        y0, y1 = sorted((a[1], b[1]))
        return (
            x1 > self.x + TOLERANCE
            and x0 < self.x + self.w - TOLERANCE
            and y1 > self.y + TOLERANCE
            and y0 < self.y + self.h - TOLERANCE
        )

    def overlaps(self, other: _Box) -> bool:
        return (
            self.x + TOLERANCE < other.x + other.w
            and other.x + TOLERANCE < self.x + self.w
            and self.y + TOLERANCE < other.y + other.h
            and other.y + TOLERANCE < self.y + self.h
        )


def _number(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{value!r} is not a number")
    return float(value)


def _nodes(graph: Mapping[str, Any]) -> Iterator[tuple[dict[str, Any], str | None]]:
    """Every node of ELK's graph below the root, with its parent's id (None: the root)."""
    stack: list[tuple[Any, str | None]] = [(c, None) for c in graph.get("children") or []]
    while stack:
        node, parent = stack.pop()
        if not isinstance(node, dict) or not isinstance(node.get("id"), str):
            raise ValueError("a node without an id")
        yield node, parent
        stack += [(c, node["id"]) for c in node.get("children") or []]


def refusal(graph: object, layout: object) -> str | None:
    """Why ``layout`` is not a drawing of ``graph`` (ELK's input), or None when it is."""
    try:
        return _refusal(graph, layout)
    except (ValueError, TypeError, KeyError, IndexError, AttributeError) as exc:
        return f"the layout is malformed: {exc}"


def _refusal(graph: object, layout: object) -> str | None:
    if not isinstance(graph, dict) or not isinstance(layout, dict):
        return "the shape and the layout must be JSON objects"
    width, height = _number(layout["width"]), _number(layout["height"])
    placed, routed = layout["nodes"], layout["edges"]
    if not isinstance(placed, dict) or not isinstance(routed, dict):
        return "the layout's nodes and edges must be objects"
    boxes: dict[str, _Box] = {}
    leaves: list[str] = []
    parents: dict[str, str | None] = {}
    ports: dict[str, tuple[float, float, str]] = {}  # port id -> its offset, its node
    for node, parent in _nodes(graph):
        name = node["id"]
        if name in boxes:
            return f"two nodes are named {name}"
        if name not in placed:
            return f"node {name} is not placed"
        x, y, w, h = (_number(v) for v in placed[name])
        boxes[name] = _Box(x, y, w, h)
        parents[name] = parent
        if node.get("children"):
            continue
        leaves.append(name)
        if max(abs(w - _number(node["width"])), abs(h - _number(node["height"]))) > TOLERANCE:
            return f"node {name} is not drawn at its size"
        for port in node.get("ports") or []:
            ports[port["id"]] = (_number(port["x"]), _number(port["y"]), name)
    if set(placed) != set(boxes):
        return "the layout places nodes the graph does not have"
    whole = _Box(0, 0, width, height)
    for name, box in boxes.items():
        corners = ((box.x, box.y), (box.x + box.w, box.y + box.h))
        if not all(whole.contains(x, y, TOLERANCE) for x, y in corners):
            return f"node {name} is outside the drawing"
        parent = parents[name]
        inside = parent is None or all(boxes[parent].contains(*c, TOLERANCE) for c in corners)
        if not inside:
            return f"node {name} is outside its group {parent}"
    room = SLACK * (len(leaves) + 1)
    if width > sum(boxes[n].w for n in leaves) + room or height > (
        sum(boxes[n].h for n in leaves) + room
    ):
        return "the drawing is far larger than its boxes"
    for i, one in enumerate(leaves):
        for other in leaves[i + 1 :]:
            if boxes[one].overlaps(boxes[other]):
                return f"nodes {one} and {other} overlap"
    edges = graph.get("edges") or []
    if {e["id"] for e in edges} != set(routed):
        return "the layout's edges are not the graph's"
    for edge in edges:
        points = [(_number(p[0]), _number(p[1])) for p in routed[edge["id"]]]
        if len(points) < 2:
            return f"edge {edge['id']} has no route"
        for end, point in ((edge["sources"][0], points[0]), (edge["targets"][0], points[-1])):
            if end in ports:
                dx, dy, owner = ports[end]
                at = (boxes[owner].x + dx, boxes[owner].y + dy)
                if abs(at[0] - point[0]) > TOLERANCE or abs(at[1] - point[1]) > TOLERANCE:
                    return f"edge {edge['id']} does not end at its port {end}"
            elif end not in boxes or not boxes[end].contains(*point, TOLERANCE):
                return f"edge {edge['id']} does not end at its node {end}"
        for a, b in itertools.pairwise(points):
            if abs(a[0] - b[0]) > TOLERANCE and abs(a[1] - b[1]) > TOLERANCE:
                return f"edge {edge['id']} is not orthogonal"
            if not (whole.contains(*a, TOLERANCE) and whole.contains(*b, TOLERANCE)):
                return f"edge {edge['id']} leaves the drawing"
            hit = next((n for n in leaves if boxes[n].crossed_by(a, b)), None)
            if hit is not None:
                return f"edge {edge['id']} passes through node {hit}"
    return None


class LayoutRefused(ValueError):
    """A layout that is not kept; the message says why, for the poster."""


class LayoutStore:
    """The layouts kept, by shape key, the oldest dropped beyond ``max_layouts`` or
    ``max_bytes``; in memory (``wired.web.layout_file`` keeps them across restarts)."""

    def __init__(self, *, max_layouts: int = MAX_LAYOUTS, max_bytes: int = MAX_BYTES) -> None:
        self.max_layouts = max_layouts
        self.max_bytes = max_bytes
        self._kept: OrderedDict[str, tuple[str, dict[str, Any], int]] = OrderedDict()
        self._bytes = 0

    def __len__(self) -> int:
        return len(self._kept)

    def get(self, key: str) -> dict[str, Any] | None:
        """The shape and layout kept under ``key`` (``{"shape", "layout"}``), or None."""
        found = self._kept.get(key)
        if found is None:
            return None
        self._kept.move_to_end(key)
        return {"shape": found[0], "layout": found[1]}

    def put(self, shape: str, layout: dict[str, Any]) -> tuple[str, bool]:
        """Keep ``layout`` for ``shape`` if it draws it: its key, and whether it is new
        (False: this shape's layout was kept already, and stays). LayoutRefused if not."""
        try:
            graph = json.loads(shape)
        except ValueError:
            raise LayoutRefused("the shape is not JSON") from None
        if (why := refusal(graph, layout)) is not None:
            raise LayoutRefused(why)
        key = shape_key(shape)
        held = self._kept.get(key)
        if held is not None and held[0] == shape:
            self._kept.move_to_end(key)
            return key, False
        if held is not None:
            self._bytes -= held[2]
        size = len(shape) + len(json.dumps(layout))
        self._kept[key] = (shape, layout, size)
        self._kept.move_to_end(key)
        self._bytes += size
        while len(self._kept) > self.max_layouts or self._bytes > self.max_bytes:
            _, (_, _, dropped) = self._kept.popitem(last=False)
            self._bytes -= dropped
        return key, True

    def entries(self) -> list[dict[str, Any]]:
        """Every layout kept, ``{"shape", "layout"}``, the least recently used first (put
        back in this order, they are kept in it)."""
        return [{"shape": shape, "layout": layout} for shape, layout, _ in self._kept.values()]

    def clear(self) -> None:
        """Forget every layout (the benchmark's load of a first browser ever)."""
        self._kept.clear()
        self._bytes = 0
