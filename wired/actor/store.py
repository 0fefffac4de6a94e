"""The actor's persisted wirings: one JSON file, replaced atomically on every change.

Writing goes to a temporary file in the same folder, is fsynced, renamed over the old
file, and the folder is fsynced: a crash at any point leaves either the old or the new
file, never a torn one. Loading never fails the actor: an unreadable file or a bad entry
becomes a ``StoreIssue`` that the SDK reports, and the rest is kept.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from wired.actor.wire import Wire
from wired.durable import write_durably

STORE_VERSION = 1


@dataclass(frozen=True, slots=True)
class StoreIssue:
    """Something in the store that could not be used, and where."""

    path: Path
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}"


@dataclass(frozen=True, slots=True)
class StoredWirings:
    """What was loaded: wires by local capability id, and what was wrong."""

    wires: Mapping[str, tuple[Wire, ...]] = field(default_factory=dict)
    issues: tuple[StoreIssue, ...] = ()


class WiringStore:
    """Reads and atomically writes one actor host's wirings file."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def load(self) -> StoredWirings:
        """The stored wirings; a missing file is an empty store, a broken one an issue."""
        try:
            raw = self.path.read_bytes()
        except FileNotFoundError:
            return StoredWirings()
        except OSError as exc:
            return StoredWirings(issues=(StoreIssue(self.path, f"cannot read: {exc}"),))
        try:
            document = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            return StoredWirings(issues=(StoreIssue(self.path, f"not valid JSON: {exc}"),))
        return self._parse(document)

    def _parse(self, document: object) -> StoredWirings:
        if not isinstance(document, dict) or document.get("version") != STORE_VERSION:
            return StoredWirings(
                issues=(StoreIssue(self.path, f"not a version {STORE_VERSION} wirings file"),)
            )
        capabilities = document.get("capabilities")
        if not isinstance(capabilities, dict):
            return StoredWirings(issues=(StoreIssue(self.path, "'capabilities' is not an object"),))
        wires: dict[str, tuple[Wire, ...]] = {}
        issues: list[StoreIssue] = []
        for capability_id, entries in capabilities.items():
            if not isinstance(entries, list):
                issues.append(StoreIssue(self.path, f"{capability_id}: wires are not a list"))
                continue
            kept: list[Wire] = []
            for index, entry in enumerate(entries):
                try:
                    kept.append(Wire.from_json(entry))
                except ValueError as exc:
                    issues.append(StoreIssue(self.path, f"{capability_id}[{index}]: {exc}"))
            wires[capability_id] = tuple(kept)
        return StoredWirings(wires=wires, issues=tuple(issues))

    def save(self, wires: Mapping[str, Sequence[Wire]]) -> None:
        """Replace the file with ``wires``, atomically and durably."""
        document = {
            "version": STORE_VERSION,
            "capabilities": {
                capability_id: [wire.to_json() for wire in entries]
                for capability_id, entries in sorted(wires.items())
                if entries
            },
        }
        data = json.dumps(document, indent=2, sort_keys=True).encode("utf-8")
        folder = self.path.parent
        folder.mkdir(parents=True, exist_ok=True)
        write_durably(self.path, data)
