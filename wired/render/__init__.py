"""Output formats of the discovered cell: tree, JSON, DOT, Mermaid and SVG.

All but SVG are pure text functions of a ``wired.model.Cell``; SVG pipes the DOT text
through Graphviz. ``wired.render.command`` is the ``wired discover`` command.
"""

from wired.render.dot import render_dot
from wired.render.json_document import json_schema, parse_json, render_json
from wired.render.mermaid import render_mermaid
from wired.render.svg import GraphvizError, render_svg
from wired.render.tree import render_tree

__all__ = [
    "GraphvizError",
    "json_schema",
    "parse_json",
    "render_dot",
    "render_json",
    "render_mermaid",
    "render_svg",
    "render_tree",
]
