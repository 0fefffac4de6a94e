"""Wiring by pick: the spec change for "wire REQUIRED to PROVIDER", as a diff and as a write.

Rules it keeps:

* **Every other byte stays.** ruamel reads the file (round-trip mode: comments and the
  place of every node) to find the wire; the change is spliced into the text at that place,
  so comments, alignment and quoting elsewhere are untouched and the diff is one line.
  Dumping the whole document again would re-flow the aligned ``{required: ..., provided:
  ...}`` lines of a hand-kept spec; it is the fallback only for a shape the splice does not
  know (block-style entries, a flow-style ``wires: [...]``), and keeps the comments too.
* **The result is a valid spec** (``load_spec_bytes``) or nothing is written.
* **Optimistic concurrency.** The caller names the digest of the spec it saw
  (``LoadedSpec.digest``: SHA-256 of the file's bytes); when the file's bytes no longer
  hash to it, the edit is refused (``StaleSpec``) and the page reloads.
* **Atomic.** A temporary file in the same folder, fsync, the old file's mode, rename: a
  crash leaves the old spec or the new one, never half of one. A symlink (a ConfigMap's)
  is written through, at the file it points to.
* **One undo.** Before each write the spec as it was is kept beside it, byte for byte, in
  ``SPEC.previous`` (``previous_path``), durably, before the spec itself is replaced. Undo
  is a change like a pick (``undo``: diff, digest check, validation) that restores it and
  then removes ``SPEC.previous``: one level, the last write. A crash between the two leaves
  a ``SPEC.previous`` equal to the spec, which is "nothing to undo".
"""

from __future__ import annotations

import difflib
import hashlib
import io
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq

from wired.durable import write_durably
from wired.spec import SpecRejected
from wired.spec.load import load_spec_bytes

PLAIN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_./:-]*")
TOKEN = re.compile(r"\"(?:[^\"\\]|\\.)*\"|'(?:[^']|'')*'|[^\s,}\]#]+")


class EditRefused(Exception):
    """The edit cannot be made; ``status`` is the HTTP status that says why."""

    status = 422


class StaleSpec(EditRefused):
    """The spec changed since the caller read it."""

    status = 409


class NothingToUndo(EditRefused):
    """No write from the page to undo."""

    status = 404


@dataclass(frozen=True, slots=True)
class Change:
    """A spec change: the new text, its digest, and the unified diff from the old."""

    text: str
    digest: str
    diff: str
    previous: str | None
    """The provider the wire named before (None: a new wire, or an undo)."""
    before: bytes = b""
    """The spec's bytes the change applies to (kept as ``SPEC.previous`` by ``write``)."""
    base: str = ""
    """Their digest: the one the caller named."""


def digest_of(raw: bytes) -> str:
    """The digest ``LoadedSpec`` gives the same bytes."""
    return hashlib.sha256(raw).hexdigest()


def _scalar(value: str) -> str:
    return value if PLAIN.fullmatch(value) else '"' + value.replace('"', '\\"') + '"'


def _splice(line: str, column: int, value: str) -> str:
    """``line`` with the scalar token starting at ``column`` replaced by ``value``."""
    match = TOKEN.match(line, column)
    end = match.end() if match else column
    return line[:column] + _scalar(value) + line[end:]


def rewired(text: str, *, required: str, provider: str) -> tuple[str, str | None]:
    """The spec text with ``required`` wired to ``provider``, and the provider it had."""
    yaml = YAML(typ="rt")
    data: Any = yaml.load(text)
    if not isinstance(data, CommentedMap):
        raise EditRefused("the spec is not a mapping")
    wires = data.get("wires")
    lines = text.splitlines(keepends=True)
    if isinstance(wires, CommentedSeq) and not wires.fa.flow_style():
        for entry in wires:
            if not isinstance(entry, CommentedMap) or str(entry.get("required")) != required:
                continue
            previous = entry.get("provided")
            if "provided" in entry:
                line, column = entry.lc.value("provided")
                lines[line] = _splice(lines[line], column, provider)
                return "".join(lines), None if previous is None else str(previous)
            break  # an entry without ``provided``: let the round trip add it
        else:
            last = wires[-1] if len(wires) else None
            if isinstance(last, CommentedMap) and last.fa.flow_style() and _one_line(last, wires):
                index = wires.lc.item(len(wires) - 1)[0]
                template = lines[index]
                r_line, r_col = last.lc.value("required")
                p_line, p_col = last.lc.value("provided")
                if r_line == p_line == index and r_col < p_col:
                    new = _splice(template, p_col, provider)
                    new = _splice(new, r_col, required)
                    if not new.endswith("\n"):
                        new += "\n"
                    if not lines[index].endswith("\n"):
                        lines[index] += "\n"
                    lines.insert(index + 1, new)
                    return "".join(lines), None
    return _round_trip(yaml, data, required=required, provider=provider)


def _one_line(entry: CommentedMap, wires: CommentedSeq) -> bool:
    """Whether a flow-style wire entry sits on the line of its dash."""
    if "required" not in entry or "provided" not in entry:
        return False
    line = wires.lc.item(len(wires) - 1)[0]
    return bool(entry.lc.value("required")[0] == line == entry.lc.value("provided")[0])


def _round_trip(yaml: YAML, data: Any, *, required: str, provider: str) -> tuple[str, str | None]:
    """The fallback: change the loaded document and dump it (comments kept by ruamel)."""
    wires = data.get("wires")
    if not isinstance(wires, CommentedSeq):
        wires = CommentedSeq()
        data["wires"] = wires
    previous = None
    for entry in wires:
        if isinstance(entry, CommentedMap) and str(entry.get("required")) == required:
            previous = entry.get("provided")
            entry["provided"] = provider
            break
    else:
        entry = CommentedMap([("required", required), ("provided", provider)])
        entry.fa.set_flow_style()
        wires.append(entry)
    yaml.indent(mapping=2, sequence=4, offset=2)
    out = io.StringIO()
    yaml.dump(data, out)
    return out.getvalue(), None if previous is None else str(previous)


def previous_path(path: Path) -> Path:
    """Where the spec as it was before the page's last write is kept: beside it."""
    return path.with_name(path.name + ".previous")


def _current(path: Path, digest: str) -> bytes:
    """The spec's bytes, when they still hash to ``digest``; else StaleSpec."""
    raw = path.read_bytes()
    current = digest_of(raw)
    if digest != current:
        raise StaleSpec(
            f"the spec changed since this page read it (it had digest {digest[:12]}, the file"
            f" now has {current[:12]}): reload the page and pick again"
        )
    return raw


def _checked(path: Path, raw: bytes, new: str, previous: str | None) -> Change:
    """The change from ``raw`` to ``new``, when ``new`` is a valid spec; else EditRefused."""
    try:
        load_spec_bytes(new.encode(), source=str(path))
    except SpecRejected as rejection:
        raise EditRefused(f"the changed spec would not validate: {rejection}") from None
    old = raw.decode("utf-8")
    lines = difflib.unified_diff(
        old.splitlines(keepends=True),
        new.splitlines(keepends=True),
        fromfile=f"a/{path.name}",
        tofile=f"b/{path.name}",
    )
    # A last line without its newline is marked as diff(1) does, not glued to the next.
    diff = "".join(
        line if line.endswith("\n") else line + "\n\\ No newline at end of file\n" for line in lines
    )
    return Change(new, digest_of(new.encode()), diff, previous, raw, digest_of(raw))


def change(path: Path, *, required: str, provider: str, digest: str) -> Change:
    """The change to the spec at ``path``; StaleSpec or EditRefused when it cannot be made."""
    raw = _current(path, digest)
    old = raw.decode("utf-8")
    new, previous = rewired(old, required=required, provider=provider)
    if new == old:
        raise EditRefused(f"the spec already wires {required} to {provider}")
    return _checked(path, raw, new, previous)


def undo(path: Path, *, digest: str) -> Change:
    """The change restoring the spec kept before the page's last write; NothingToUndo,
    StaleSpec or EditRefused when it cannot be made."""
    kept = previous_path(path)
    try:
        before = kept.read_bytes()
    except FileNotFoundError:
        raise NothingToUndo(
            f"nothing to undo: no spec from before an edit of the page is kept (there is no"
            f" {kept.name} beside the spec)"
        ) from None
    raw = _current(path, digest)
    if before == raw:
        raise NothingToUndo(
            f"nothing to undo: the spec is already as it was before the last edit ({kept.name})"
        )
    try:
        text = before.decode("utf-8")
    except UnicodeDecodeError:
        raise EditRefused(f"{kept.name} is not UTF-8 text: restore it by hand") from None
    return _checked(path, raw, text, None)


def write(path: Path, edit: Change) -> None:
    """Write a pick's change: the spec as it was kept as ``SPEC.previous``, then the new."""
    target = path.resolve()
    mode = target.stat().st_mode & 0o7777
    write_durably(previous_path(path), edit.before, mode=mode)
    write_durably(target, edit.text.encode("utf-8"), mode=mode)


def write_undo(path: Path, edit: Change) -> None:
    """Write an undo: the spec restored, then ``SPEC.previous`` removed (one level of undo)."""
    target = path.resolve()
    mode = target.stat().st_mode & 0o7777
    write_durably(target, edit.text.encode("utf-8"), mode=mode)
    previous_path(path).unlink(missing_ok=True)
