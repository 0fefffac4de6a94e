"""One desired state per cell: the spec the members follow lives in etcd, not in their files.

With ``--ha-etcd`` every member, leader or standby, plans against the spec kept under the
cell's prefix (``<prefix>/<metadata.name>/spec``: its text, digest, generation, who wrote
it and from where). A member's spec file is how people change it: when the file is edited
(or a page's Apply writes it), the member *proposes* it, in a transaction on the revision
of the cell's spec that member last saw. A proposal made on an older revision (someone
else's edit came first) is refused and said, never merged. When etcd holds no spec yet,
the first member to read a valid file publishes it (create only if absent).

A member whose file differs from the cell's spec is *out of sync*: it says so
(``SpecInSync=False`` with both digests), and every member lists the members out of sync
(each writes its file's digest under ``files/<member>``, on its lease). A takeover keeps the
cell's spec: the new leader already follows it, and a member calls nothing before it has
read it (``ready``). An invalid file never reaches etcd. While etcd does not answer, a
proposal waits and is tried again; the members keep the spec they last read.
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from structlog.typing import FilteringBoundLogger

from wired.ha.elector import Elector
from wired.ha.etcd import EtcdClient, EtcdUnavailable, KeyValue, b64, kvs_of, put, range_of
from wired.observability.events import EventLog
from wired.spec import LoadedSpec, SpecRejected, load_spec_bytes


@dataclass(frozen=True, slots=True)
class CellSpec:
    """The cell's spec as etcd holds it."""

    loaded: LoadedSpec
    generation: int
    by: str
    """The member that wrote it."""
    source: str
    """The file it was proposed from, on that member."""
    revision: int
    """etcd's mod revision of the key: what the next proposal must be made on."""


@dataclass(frozen=True, slots=True)
class Sync:
    """Whether this member's file says what the cell's spec says."""

    in_sync: bool
    file_digest: str
    cell_digest: str | None
    cell_generation: int
    out_of_sync: tuple[str, ...] = ()
    """Members (this one included) whose file differs from the cell's spec."""
    refused: str | None = None
    """Why this member's last proposal was refused (None: it was not)."""


class SharedSpec:
    """This member's side of the cell's spec in etcd; see the module."""

    def __init__(
        self,
        *,
        elector: Elector,
        spec: Callable[[], str],
        log: FilteringBoundLogger,
        events: EventLog,
    ) -> None:
        """``spec``: the cell's name (``metadata.name`` of the file)."""
        self._elector = elector
        self._name = spec
        self._log = log
        self._events = events
        self._emit = events.emit
        self.on_sync: Callable[[], None] = lambda: None
        """Told after each reading of etcd (the condition and gauge follow)."""
        self.cell: CellSpec | None = None
        """The cell's spec as last read (None: not read yet)."""
        self._file: tuple[LoadedSpec, bytes] | None = None
        self._proposal_on: int | None = None
        """The revision the file's proposal is made on (0: create only, when etcd holds no
        spec); None: nothing to propose (not edited, or answered)."""
        self._refused: str | None = None
        self._published: tuple[int | None, str] | None = None
        self.out_of_sync: tuple[str, ...] = ()

    @property
    def member(self) -> str:
        """This member's name."""
        return self._elector.settings.member

    def key(self, name: str = "spec") -> str:
        """Where the cell keeps ``name`` (its ``spec``, or ``files/<member>``)."""
        return f"{self._elector.settings.prefix}/{self._name()}/{name}"

    def ready(self) -> bool:
        """Whether the cell's spec has been read: before, nothing may be called."""
        return self.cell is not None

    # ------------------------------------------------------------------ the file

    async def file_read(self, loaded: LoadedSpec, raw: bytes, *, edited: bool) -> None:
        """This member's file now says ``loaded`` (its bytes ``raw``). ``edited``: it changed
        since the member last read it, so it is proposed on the revision of the cell's spec
        this member saw last. A first read (at start) is published only if etcd holds no
        spec: it is proposed on revision 0, which fails when any spec exists."""
        self._file = (loaded, raw)
        self._refused = None
        self._proposal_on = (self.cell.revision if self.cell is not None else 0) if edited else 0
        await self.refresh()

    # ------------------------------------------------------------------ etcd

    async def refresh(self) -> CellSpec | None:
        """Read the cell's spec from etcd (kept as it was when etcd does not answer or
        holds text that does not validate); say this member's file digest."""
        if not await self._read():
            return self.cell
        if await self._propose():
            await self._read()  # our own proposal is now the cell's spec
        await self._publish_file()
        self._say_sync()
        return self.cell

    async def _read(self) -> bool:
        """The cell's spec from etcd into ``cell``; False when etcd does not answer."""
        try:
            found = await self._elector.client.get(self.key())
        except EtcdUnavailable as exc:
            self._log.warning("ha.spec_unreadable", key="ha", error=str(exc)[:300])
            return False
        if found is not None:
            cell = self._decode(found)
            if cell is not None:
                self.cell = cell
        return True

    def _say_sync(self) -> None:
        """An event when this member's file comes into or out of sync with the cell's."""
        sync = self.sync()
        if sync.cell_digest is None or not sync.file_digest:
            return
        self._events.state(
            "spec.in_sync" if sync.in_sync else "spec.out_of_sync",
            "spec-sync",
            "in" if sync.in_sync else "out",
            member=self.member,
            file_digest=sync.file_digest[:12],
            cell_digest=sync.cell_digest[:12],
            cell_generation=sync.cell_generation,
            refused=sync.refused,
        )
        self.on_sync()

    def _decode(self, found: KeyValue) -> CellSpec | None:
        if self.cell is not None and self.cell.revision == found.mod_revision:
            return self.cell
        try:
            record: dict[str, Any] = json.loads(found.value.decode("utf-8"))
            text = str(record["text"]).encode("utf-8")
            loaded = load_spec_bytes(text, source=f"etcd:{self.key()}")
            cell = CellSpec(
                loaded=loaded,
                generation=int(record.get("generation", 1)),
                by=str(record.get("by", "")),
                source=str(record.get("source", "")),
                revision=found.mod_revision,
            )
        except SpecRejected as rejection:
            self._emit(
                "spec.cell_rejected",
                key="spec-cell-rejected",
                etcd_key=self.key(),
                errors=[str(e) for e in rejection.errors],
            )
            return None
        except (UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            self._emit(
                "spec.cell_rejected",
                key="spec-cell-rejected",
                etcd_key=self.key(),
                errors=[str(exc)],
            )
            return None
        self._emit(
            "spec.cell_read",
            key=f"spec-cell:{cell.revision}",
            generation=cell.generation,
            digest=cell.loaded.digest[:12],
            by=cell.by,
            source=cell.source,
        )
        return cell

    async def _propose(self) -> bool:
        """Propose the file's spec (see ``file_read``) unless the cell's says the same;
        True if the proposal was accepted."""
        on = self._proposal_on
        if on is None or self._file is None:
            return False
        loaded, raw = self._file
        cell = self.cell
        if cell is not None and (cell.loaded.digest == loaded.digest or on == 0):
            self._proposal_on = None  # the same already, or a first read that finds a spec:
            return False  # this member follows the cell's (out of sync until it is edited)
        record = {
            "text": raw.decode("utf-8"),
            "digest": loaded.digest,
            "generation": (cell.generation if cell is not None and on else 0) + 1,
            "by": self.member,
            "source": loaded.source,
        }
        key = self.key()
        try:
            accepted, responses = await self._elector.client.txn(
                [{"key": b64(key), "target": "MOD", "mod_revision": str(on)}],
                [put(key, json.dumps(record))],
                [range_of(key)],
            )
        except EtcdUnavailable as exc:
            self._log.warning("ha.spec_proposal_waits", key="ha", error=str(exc)[:300])
            return False  # tried again at the next refresh
        self._proposal_on = None
        if accepted:
            self._emit(
                "spec.proposed",
                key=f"spec-proposed:{loaded.digest[:12]}",
                digest=loaded.digest[:12],
                generation=record["generation"],
                on_revision=on,
            )
            return True
        current = kvs_of(responses[0]) if responses else []
        theirs = self._decode(current[0]) if current else None
        if theirs is not None:
            self.cell = theirs
        self._refused = (
            f"this member's file ({loaded.digest[:12]}) was proposed on revision {on}, but the "
            f"cell's spec changed meanwhile ({theirs.loaded.digest[:12] if theirs else 'gone'},"
            f" generation {theirs.generation if theirs else 0}, by {theirs.by if theirs else '?'})"
        )
        self._emit(
            "spec.proposal_refused",
            key=f"spec-refused:{loaded.digest[:12]}",
            file_digest=loaded.digest[:12],
            cell_digest=theirs.loaded.digest[:12] if theirs else None,
            on_revision=on,
            message=self._refused,
        )
        return False

    async def _publish_file(self) -> None:
        """Write this member's file digest beside the cell's spec (on its lease), and read
        every member's: who is out of sync."""
        if self._file is None:
            return
        digest = self._file[0].digest
        lease = self._elector.lease
        prefix = self.key("files/")
        try:
            if self._published != (lease, digest) and lease is not None:
                await self._elector.client.put(prefix + self.member, digest, lease=lease)
                self._published = (lease, digest)
            files = await self._elector.client.prefixed(prefix)
        except EtcdUnavailable:
            return
        cell = self.cell.loaded.digest if self.cell is not None else None
        self.out_of_sync = tuple(
            sorted(
                kv.key.removeprefix(prefix)
                for kv in files
                if cell is not None and kv.value.decode("utf-8", "replace") != cell
            )
        )

    def current(self) -> tuple[LoadedSpec, int] | None:
        """The cell's spec as last read, with its generation (None: not read yet)."""
        return (self.cell.loaded, self.cell.generation) if self.cell is not None else None

    def sync(self) -> Sync:
        """Whether this member's file matches the cell's spec, as far as known."""
        file_digest = self._file[0].digest if self._file is not None else ""
        cell = self.cell
        return Sync(
            in_sync=cell is not None and cell.loaded.digest == file_digest,
            file_digest=file_digest,
            cell_digest=cell.loaded.digest if cell is not None else None,
            cell_generation=cell.generation if cell is not None else 0,
            out_of_sync=self.out_of_sync,
            refused=self._refused,
        )


async def compare_with_cell(
    endpoints: tuple[str, ...], *, name: str, loaded: LoadedSpec, prefix: str = "/wired"
) -> str:
    """How the file ``loaded`` differs from the cell ``name``'s spec in etcd, as text (a
    unified diff, or a line saying they are the same or that etcd holds none)."""
    client = EtcdClient(list(endpoints), timeout=5.0)
    key = f"{prefix}/{name}/spec"
    try:
        found = await client.get(key)
    finally:
        await client.close()
    if found is None:
        return (
            f"etcd holds no spec for cell {name} yet ({key}): the first member publishes its file"
        )
    try:
        record = json.loads(found.value.decode("utf-8"))
        text = str(record["text"])
    except (UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        return f"the cell's spec in etcd ({key}) cannot be read: {exc}"
    theirs = f"{key} (generation {record.get('generation', '?')}, by {record.get('by', '?')})"
    mine = loaded.raw.decode("utf-8", "replace")
    if mine == text:
        return f"{loaded.source} is the cell's spec in etcd: {theirs}"
    diff = difflib.unified_diff(
        text.splitlines(keepends=True),
        mine.splitlines(keepends=True),
        fromfile=theirs,
        tofile=loaded.source,
    )
    return f"{loaded.source} differs from the cell's spec in etcd:\n" + "".join(diff).rstrip()
