"""Output formats of the discovered cell: tree, JSON, DOT, Mermaid and SVG.

All but SVG are pure text functions of a ``wired.model.Cell``; SVG pipes the DOT text
through Graphviz. Also pure: the plan, the status, the conformance report and the spec
export. The commands that print them are ``wired.commands``; nothing here talks to a
server or writes a file.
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
