"""The page's kept layouts on disk, in the daemon's state directory: a restarted daemon's
first page draws at once instead of starting ELK.

The file is ``layouts.json`` (``{"version": 1, "layouts": [{"shape", "layout"}, ...]}``,
the least recently used first), written atomically and durably after each layout newly
kept. On start every entry is put through ``LayoutStore.put`` again, so a layout read
from disk is checked as one a page posts: an entry that does not draw its graph is
skipped, and a file that cannot be read or is not such a document is said once and
replaced at the next layout kept. Nothing here stops the daemon: layouts are a cache.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

from structlog.typing import FilteringBoundLogger

from wired.durable import write_durably
from wired.web.layouts import LayoutRefused, LayoutStore

FILE_NAME = "layouts.json"
VERSION = 1


class LayoutFile:
    """Loads a ``LayoutStore`` from its file, and saves it there (see the module)."""

    def __init__(self, path: Path, *, log: FilteringBoundLogger) -> None:
        self.path = path
        self._log = log
        self._lock = asyncio.Lock()

    def load_into(self, store: LayoutStore) -> int:
        """Put every valid layout of the file into ``store``; how many were kept."""
        try:
            raw = self.path.read_bytes()
        except FileNotFoundError:
            return 0
        except OSError as exc:
            return self._unusable(f"cannot read it: {exc.strerror or exc}")
        try:
            document = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            return self._unusable(f"not valid JSON: {exc}")
        entries = document.get("layouts") if isinstance(document, dict) else None
        if not isinstance(document, dict) or document.get("version") != VERSION:
            return self._unusable(f"not a version {VERSION} layouts document")
        if not isinstance(entries, list):
            return self._unusable("its layouts are not a list")
        kept = skipped = 0
        for entry in entries:
            shape = entry.get("shape") if isinstance(entry, dict) else None
            layout = entry.get("layout") if isinstance(entry, dict) else None
            if not isinstance(shape, str) or not isinstance(layout, dict):
                skipped += 1
                continue
            try:
                store.put(shape, layout)
            except LayoutRefused:
                skipped += 1
                continue
            kept += 1
        self._log.info(
            "layouts.loaded", key="layouts", path=str(self.path), kept=kept, skipped=skipped
        )
        return kept

    async def save(self, store: LayoutStore) -> bool:
        """Write ``store``'s layouts to the file (one write at a time); True if written."""
        async with self._lock:
            document: dict[str, Any] = {"version": VERSION, "layouts": store.entries()}
            data = json.dumps(document, separators=(",", ":")).encode("utf-8")
            try:
                await asyncio.to_thread(write_durably, self.path, data)
            except OSError as exc:
                self._log.warning(
                    "layouts.unsaved",
                    key="layouts",
                    path=str(self.path),
                    reason=exc.strerror or str(exc),
                    consequence="kept in memory; a restarted daemon lays the cell out again",
                )
                return False
            return True

    def _unusable(self, reason: str) -> int:
        self._log.warning(
            "layouts.unusable",
            key="layouts",
            path=str(self.path),
            reason=reason,
            consequence="starting with no kept layouts; the file is replaced at the next one",
        )
        return 0
