"""One atomic, durable file write: a temporary file beside it, fsync, rename, fsync the folder.

A crash at any point leaves the old file or the new one, never a torn one, and once this
returns the new one survives a power cut. Used by every file wired writes in place of
another: the SDK's wiring store, the daemon's memory of down servers, the page's spec
edits and ``wired export -o``. Temporary files are named ``.NAME.*.tmp``, so a reader can
sweep what a crash left.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_durably(path: Path, data: bytes, *, mode: int | None = None) -> None:
    """Replace the file at ``path`` with ``data``, atomically and durably.

    ``mode``: the new file's permission bits (None: 0600, only this user reads it). The
    folder must exist; ``path`` is written as given (resolve a symlink first to keep it).
    """
    folder = path.parent
    fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        if mode is not None:
            os.chmod(temporary, mode)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    directory = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
