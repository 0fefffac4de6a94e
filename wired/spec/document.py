"""Reading a YAML document into plain data, remembering where each value stood.

ruamel.yaml parses YAML 1.2 (so ``NO`` stays a string) and keeps line and column on
every mapping and sequence; we turn its tree into plain dicts, lists and scalars and a
table from each value's path (``("wires", 0, "required")``) to its position, so that any
later error can name the file, line and column. Limits on size, depth and node count
keep a hostile or broken file from exhausting memory.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import MarkedYAMLError, YAMLError

from wired.spec.errors import Location, SpecError

Path = tuple[str | int, ...]

MAX_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_NODES = 100_000


@dataclass(frozen=True, slots=True)
class Document:
    """Plain data parsed from YAML, and where each value and key stood in the file."""

    data: Any
    source: str
    values: Mapping[Path, tuple[int, int]] = field(default_factory=dict)
    keys: Mapping[Path, tuple[int, int]] = field(default_factory=dict)

    def locate(self, path: Path, *, key: bool = False) -> Location:
        """The position of ``path``, or of its nearest ancestor that has one."""
        table = self.keys if key else self.values
        probe = path
        while probe:
            if probe in table:
                line, column = table[probe]
                return Location(self.source, line + 1, column + 1)
            if key and probe in self.values:
                line, column = self.values[probe]
                return Location(self.source, line + 1, column + 1)
            probe = probe[:-1]
        return Location(self.source, 1, 1)


def parse(raw: bytes, *, source: str) -> Document:
    """Parse ``raw`` YAML bytes; SpecError (with a location) if it cannot be read as data."""
    if len(raw) > MAX_BYTES:
        raise SpecError(Location(source, 1, 1), "", f"file is larger than {MAX_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        column = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise SpecError(Location(source, line, column), "", "the file is not UTF-8 text") from None
    yaml = YAML(typ="rt")
    try:
        tree = yaml.load(text)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = Location(source, mark.line + 1, mark.column + 1) if mark else Location(source, 1, 1)
        problem = exc.problem or exc.context or "invalid YAML"
        raise SpecError(where, "", f"YAML syntax: {problem}") from None
    except (YAMLError, RecursionError, ValueError) as exc:
        raise SpecError(Location(source, 1, 1), "", f"YAML syntax: {exc}") from None
    builder = _Builder(source)
    return Document(builder.plain(tree, ()), source, builder.values, builder.keys)


class _Builder:
    """Walks ruamel's tree into plain data, counting nodes and depth."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.values: dict[Path, tuple[int, int]] = {}
        self.keys: dict[Path, tuple[int, int]] = {}
        self.nodes = 0

    def plain(self, node: Any, path: Path) -> Any:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise SpecError(self._at(path), dotted(path), f"more than {MAX_NODES} values")
        if len(path) > MAX_DEPTH:
            raise SpecError(self._at(path), dotted(path), f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, CommentedMap):
            result: dict[Any, Any] = {}
            for key, value in node.items():
                if not isinstance(key, str | int | float | bool) or key is None:
                    raise SpecError(self._at(path), dotted(path), "a key must be a plain value")
                child = (*path, str(key))
                key_pos, value_pos = _positions(node, key)
                self.keys[child] = (key_pos[0], key_pos[1])
                self.values[child] = (value_pos[0], value_pos[1])
                result[str(key)] = self.plain(value, child)
            return result
        if isinstance(node, CommentedSeq):
            items = []
            for index, value in enumerate(node):
                child = (*path, index)
                line, column = node.lc.item(index)
                self.values[child] = self.keys[child] = (line, column)
                items.append(self.plain(value, child))
            return items
        if isinstance(node, str):
            return str(node)  # ruamel's scalar string subclasses become plain str
        if isinstance(node, bool | int | float) or node is None:
            return node
        return str(node)  # dates and other YAML tags: keep as text, the schema decides

    def _at(self, path: Path) -> Location:
        line, column = self.values.get(path, (0, 0))
        return Location(self.source, line + 1, column + 1)


def _positions(node: CommentedMap, key: Any) -> tuple[tuple[int, int], tuple[int, int]]:
    """Where a key and its value stand; a key merged in (``<<: *anchor``) has no position
    of its own in ruamel, so it takes the mapping's."""
    try:
        return tuple(node.lc.key(key)), tuple(node.lc.value(key))
    except (KeyError, TypeError):
        here = (node.lc.line, node.lc.col)
        return here, here


def dotted(path: Path) -> str:
    """``("wires", 0, "required")`` as ``wires[0].required``."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text
