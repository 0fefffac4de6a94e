"""The cell as the versioned JSON document (``wired.discovery/v1``) and its JSON Schema."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from wired.model.cell import Cell, CompatibleProviders


def render_json(cell: Cell, *, compatible: Sequence[CompatibleProviders] | None = None) -> str:
    """The cell as indented JSON, with ``"schema": "wired.discovery/v1"`` first.

    ``compatible``: unwired required capabilities and their providers
    (``wired.render.cell_advice``) as its ``compatible`` field; None: the cell's own.
    """
    if compatible is not None:
        cell = cell.model_copy(update={"compatible": tuple(compatible)})
    return cell.model_dump_json(by_alias=True, indent=2) + "\n"


def json_schema() -> dict[str, Any]:
    """The JSON Schema of the document, for validators and the docs."""
    return Cell.model_json_schema(by_alias=True, mode="serialization")


def parse_json(text: str) -> Cell:
    """A cell back from its JSON document (what the daemon or a script reads)."""
    return Cell.model_validate(json.loads(text))
