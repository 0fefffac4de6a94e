"""Reading a YAML document into plain data, remembering where each value stood.

ruamel.yaml parses YAML 1.2 (so ``NO`` stays a string). The document is composed into
ruamel's node tree, which carries the line and column of every node, with ruamel's C
parser (``ruamel.yaml.clib``: a spec of 200 servers in 30 ms, against 300 ms for the pure
Python round-trip loader; the pure parser is used where the C one is missing). We turn
the tree into plain dicts, lists and scalars (each scalar as ruamel's safe constructor
reads it) and a table from each value's path (``("wires", 0, "required")``) to its
position, so that any later error can name the file, line and column. Limits on size,
depth and node count keep a hostile or broken file from exhausting memory.
"""

from __future__ import annotations

import datetime
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from wired.spec.errors import Location, SpecError

Path = tuple[str | int, ...]

MAX_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_NODES = 100_000
MERGE = "tag:yaml.org,2002:merge"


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
    yaml = YAML(typ="safe")  # the C parser when ruamel.yaml.clib is there
    try:
        tree = yaml.compose(text)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = Location(source, mark.line + 1, mark.column + 1) if mark else Location(source, 1, 1)
        problem = exc.problem or exc.context or "invalid YAML"
        raise SpecError(where, "", f"YAML syntax: {problem}") from None
    except (YAMLError, RecursionError, ValueError) as exc:
        raise SpecError(Location(source, 1, 1), "", f"YAML syntax: {exc}") from None
    builder = _Builder(source, yaml)
    data = builder.plain(tree, ()) if tree is not None else None
    return Document(data, source, builder.values, builder.keys)


class _Builder:
    """Walks ruamel's node tree into plain data, counting nodes and depth."""

    def __init__(self, source: str, yaml: YAML) -> None:
        self.source = source
        self.constructor = yaml.constructor
        self.values: dict[Path, tuple[int, int]] = {}
        self.keys: dict[Path, tuple[int, int]] = {}
        self.nodes = 0

    def plain(self, node: Node, path: Path) -> Any:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise SpecError(self._at(path), dotted(path), f"more than {MAX_NODES} values")
        if len(path) > MAX_DEPTH:
            raise SpecError(self._at(path), dotted(path), f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, MappingNode):
            result: dict[Any, Any] = {}
            for key_node, value_node, explicit in self._pairs(node, path, set()):
                key = self.scalar(key_node, path)
                if not isinstance(key, str | int | float | bool) or key is None:
                    raise SpecError(self._at(path), dotted(path), "a key must be a plain value")
                if str(key) in result:
                    if not explicit:
                        continue  # a merged key the mapping sets itself, or an earlier merge
                    where = _position(key_node)
                    raise SpecError(
                        Location(self.source, where[0] + 1, where[1] + 1),
                        dotted(path),
                        f'YAML syntax: found duplicate key "{key}"',
                    )
                child = (*path, str(key))
                self.keys[child] = _position(key_node) if explicit else _position(node)
                self.values[child] = _position(value_node) if explicit else _position(node)
                result[str(key)] = self.plain(value_node, child)
            return result
        if isinstance(node, SequenceNode):
            items = []
            for index, value in enumerate(node.value):
                child = (*path, index)
                self.values[child] = self.keys[child] = _position(value)
                items.append(self.plain(value, child))
            return items
        value = self.scalar(node, path)
        if isinstance(value, bool | int | float | str) or value is None:
            return value
        if isinstance(value, datetime.date):  # and datetime: as written, ISO 8601
            return value.isoformat()
        return str(value)  # other YAML tags: keep as text, the schema decides

    def scalar(self, node: Node, path: Path) -> Any:
        """A scalar node as ruamel's safe constructor reads it (YAML 1.2)."""
        if not isinstance(node, ScalarNode):
            return node  # a mapping or a sequence as a key: refused by the caller
        try:
            return self.constructor.construct_object(node, deep=True)
        except (YAMLError, ValueError, OverflowError) as exc:
            where = _position(node)
            location = Location(self.source, where[0] + 1, where[1] + 1)
            raise SpecError(location, dotted(path), f"YAML syntax: {exc}") from None

    def _pairs(
        self, node: MappingNode, path: Path, seen: set[int]
    ) -> Iterator[tuple[Node, Node, bool]]:
        """The mapping's own pairs (explicit), then those merged in by ``<<`` (the
        first merged mapping before the later ones, as YAML's merge key says)."""
        if id(node) in seen:
            raise SpecError(self._at(path), dotted(path), "a merge key refers to itself")
        seen = seen | {id(node)}
        merged: list[MappingNode] = []
        for key_node, value_node in node.value:
            if key_node.tag == MERGE:
                sources = value_node.value if isinstance(value_node, SequenceNode) else [value_node]
                for source in sources:
                    if not isinstance(source, MappingNode):
                        raise SpecError(
                            self._at(path), dotted(path), "a merge key (<<) must name mappings"
                        )
                    merged.append(source)
            else:
                yield key_node, value_node, True
        for source in merged:
            for key_node, value_node, _ in self._pairs(source, path, seen):
                yield key_node, value_node, False

    def _at(self, path: Path) -> Location:
        line, column = self.values.get(path, (0, 0))
        return Location(self.source, line + 1, column + 1)


def _position(node: Node) -> tuple[int, int]:
    """Where ``node`` starts: its line and column, from 0."""
    return node.start_mark.line, node.start_mark.column


def dotted(path: Path) -> str:
    """``("wires", 0, "required")`` as ``wires[0].required``."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text
