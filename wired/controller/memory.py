"""The memory of down servers on disk, so that it outlives a restart of the daemon.

A server that does not answer may still be wired, and restores its stored wires when it
comes back; until then its last-seen wires keep their exclusive providers taken
(``wired.model.actual.remember``). Kept only in the process, that memory is lost when
wired restarts while a turntable is down, and its plotter could be given to someone else.

``MemoryStore`` keeps the down servers' part of the last pass's wiring in one file per spec,
``<state dir>/<metadata.name>.memory.json`` (``wired.model.memory_codec`` says what is in it):

* written only when that part changes (a server goes down, comes back, or wired changed a
  down server's wiring in its last pass), never on a pass that changed nothing; once every
  server is seen again the file lists none;
* written atomically: a temporary file in the same folder, fsynced, renamed over the old
  one, and the folder fsynced. A crash leaves the old file or the new one, never a torn one;
* read once, at the first pass. A missing file is an empty memory; an unreadable one, of
  another schema or of another spec is logged as a warning naming the file and ignored (the
  daemon starts with no memory and replaces it at the next change). Nothing here ends the
  daemon: a write that fails is a warning and is tried again at the next pass.

The file IO runs in a worker thread (``asyncio.to_thread``). The file is small (down servers
only, a few kilobytes per turntable), but fsync is what takes the time: on an edge box's
SD card or a busy disk it blocks for tenths of a second or more, and the event loop must
meanwhile answer /healthz, feed the watchdog and keep the sessions alive. Writes are rare
(only on a change), so the thread costs nothing that matters.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from structlog.typing import FilteringBoundLogger

from wired.durable import write_durably
from wired.model.actual import Actual
from wired.model.memory_codec import UnusableMemory, decode, down_part, encode

SUFFIX = ".memory.json"


class MemoryStore:
    """Loads and saves the memory of down servers in ``directory``, one file per spec."""

    def __init__(
        self, directory: Path, *, spec: Callable[[], str], log: FilteringBoundLogger
    ) -> None:
        """``spec`` names the spec in force (its ``metadata.name``) when asked."""
        self.directory = directory
        self._spec = spec
        self._log = log
        self._on_disk: tuple[Path, dict[str, Any] | None] | None = None
        """The file and the document it holds as far as we know (None: unknown or unusable)."""
        self._failure: str | None = None

    @property
    def path(self) -> Path:
        """The file of the spec in force."""
        return self.directory / f"{self._spec()}{SUFFIX}"

    async def load(self) -> Actual | None:
        """The saved memory of the spec in force; None when there is none that can be used."""
        path, spec = self.path, self._spec()
        try:
            raw = await asyncio.to_thread(_read, path)
        except OSError as exc:
            self._unusable(path, f"cannot read it: {exc}")
            return None
        if raw is None:
            self._on_disk = (path, encode(Actual(), spec=spec))
            return None
        try:
            memory = decode(json.loads(raw.decode("utf-8")), spec=spec)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            self._unusable(path, f"not valid JSON: {exc}")
            return None
        except UnusableMemory as exc:
            self._unusable(path, str(exc))
            return None
        self._on_disk = (path, encode(memory, spec=spec))
        self._log.info(
            "memory.loaded", key="memory", path=str(path), servers=sorted(memory.remembered)
        )
        return memory

    def _unusable(self, path: Path, reason: str) -> None:
        self._on_disk = (path, None)
        self._log.warning(
            "memory.unusable",
            key="memory",
            path=str(path),
            reason=reason,
            consequence="starting with no memory of down servers; the file is replaced "
            "at the next change",
        )

    async def save(self, last_seen: Actual) -> bool:
        """Keep the down servers' part of ``last_seen``, if it changed; True if written."""
        path, spec = self.path, self._spec()
        document = encode(down_part(last_seen), spec=spec)
        if self._on_disk == (path, document):
            return False
        if self._on_disk is None and not document["servers"]:
            return False  # never loaded, nothing to keep: no file is needed
        data = (json.dumps(document, indent=2) + "\n").encode("utf-8")  # in encode's order
        try:
            await asyncio.to_thread(_write, path, data)
        except OSError as exc:
            failure = f"{type(exc).__name__}: {exc}"
            if failure != self._failure:  # once per cause, not once per pass
                self._failure = failure
                self._log.warning(
                    "memory.save_failed",
                    key="memory",
                    path=str(path),
                    error=failure,
                    consequence="the memory of down servers is kept in this process only "
                    "until a write succeeds",
                )
            return False
        self._failure = None
        self._on_disk = (path, document)
        self._log.info(
            "memory.saved", key="memory", path=str(path), servers=sorted(document["servers"])
        )
        return True


def _read(path: Path) -> bytes | None:
    """The file's bytes (None if there is none); temporary files left by a crash go."""
    for stale in path.parent.glob(f".{path.name}.*.tmp"):
        stale.unlink(missing_ok=True)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        return None


def _write(path: Path, data: bytes) -> None:
    """Replace ``path`` with ``data``, atomically and durably."""
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    write_durably(path, data)
