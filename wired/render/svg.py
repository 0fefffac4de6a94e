"""SVG through Graphviz: the DOT text piped into ``dot -Tsvg``, with a clear message if absent."""

from __future__ import annotations

import shutil
import subprocess


class GraphvizError(RuntimeError):
    """Graphviz is missing or failed; the message says what to do."""


def render_svg(dot_source: str, *, program: str = "dot", timeout: float = 60.0) -> str:
    """The SVG that Graphviz's ``dot`` draws from ``dot_source``."""
    path = shutil.which(program)
    if path is None:
        raise GraphvizError(
            f"--format svg needs Graphviz, but {program!r} is not on PATH. Install it"
            " (Debian/Ubuntu: apt-get install graphviz) or use --format dot and render"
            " elsewhere."
        )
    try:
        done = subprocess.run(
            [path, "-Tsvg"],
            input=dot_source,
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )
    except subprocess.TimeoutExpired:
        raise GraphvizError(f"Graphviz did not finish within {timeout:g} s") from None
    if done.returncode != 0:
        raise GraphvizError(f"Graphviz failed ({done.returncode}): {done.stderr.strip()}")
    return done.stdout
