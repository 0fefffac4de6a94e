"""The memory of down servers in etcd, shared by the members of a spec.

The same document as ``wired.controller.memory`` keeps in a file (``wired.model.memory_codec``,
schema ``wired.memory/v1``), kept at ``<prefix>/<metadata.name>/memory``:

* written only by the leader, in a transaction that also compares the leader key's create
  revision (``Elector.revision``): a deposed leader's write fails and changes nothing;
* written only when the document changed, like the file;
* read at a member's first pass, so a standby starts from what the leader saw, and again
  when the member becomes leader (``reload``): the new leader knows the last-seen wires of
  a turntable that was down at the takeover and keeps its exclusive plotter taken.

etcd unreachable or a document that cannot be used is a warning, never the end of the
daemon: the member goes on with what it saw itself.
"""

from __future__ import annotations

import json
from collections.abc import Callable

from structlog.typing import FilteringBoundLogger

from wired.ha.elector import Elector
from wired.ha.etcd import EtcdUnavailable, created_at, put
from wired.ha.holds import SharedRetryBook
from wired.model.actual import Actual
from wired.model.memory_codec import UnusableMemory, decode, down_part, encode


class EtcdMemory:
    """``load`` and ``save`` of the memory of down servers, in etcd, fenced by ``elector``."""

    def __init__(
        self,
        *,
        elector: Elector,
        spec: Callable[[], str],
        log: FilteringBoundLogger,
        queue: SharedRetryBook | None = None,
    ) -> None:
        """``queue``: whose holds and backoffs are kept beside the memory (None: not kept)."""
        self._elector = elector
        self._queue = queue
        self._holds_written: tuple[str, bytes] | None = None
        self._spec = spec
        self._log = log
        self._written: tuple[str, bytes] | None = None

    def key(self, name: str = "memory") -> str:
        """Where the spec in force keeps its memory (or its ``holds``)."""
        return f"{self._elector.settings.prefix}/{self._spec()}/{name}"

    async def _load_holds(self) -> None:
        if self._queue is None:
            return
        key = self.key("holds")
        try:
            found = await self._elector.client.get(key)
        except EtcdUnavailable:
            return
        if found is None:
            return
        try:
            adopted = self._queue.adopt(json.loads(found.value.decode("utf-8")))
        except (UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            self._log.warning("ha.holds_unusable", key="ha", etcd_key=key, reason=str(exc)[:300])
            return
        self._holds_written = (key, found.value)
        self._log.info("ha.holds_adopted", key="ha", holds=adopted)

    async def load(self) -> Actual | None:
        """The memory the leader wrote; None when there is none that can be used."""
        await self._load_holds()
        key, spec = self.key(), self._spec()
        try:
            found = await self._elector.client.get(key)
        except EtcdUnavailable as exc:
            self._log.warning("ha.memory_unreadable", key="ha", error=str(exc)[:300])
            return None
        if found is None:
            return None
        try:
            memory = decode(json.loads(found.value.decode("utf-8")), spec=spec)
        except (UnicodeDecodeError, json.JSONDecodeError, UnusableMemory) as exc:
            self._log.warning("ha.memory_unusable", key="ha", etcd_key=key, reason=str(exc)[:300])
            return None
        self._written = (key, found.value)
        self._log.info("ha.memory_loaded", key="ha", servers=sorted(memory.remembered))
        return memory

    async def save(self, last_seen: Actual) -> bool:
        """Write the down servers' part of ``last_seen`` if this member leads and it changed."""
        revision = self._elector.revision
        if not revision or not self._elector.leads():
            return False
        key, spec = self.key(), self._spec()
        data = (json.dumps(encode(down_part(last_seen), spec=spec)) + "\n").encode("utf-8")
        writes = []
        if self._written != (key, data):
            writes.append(put(key, data))
        holds: tuple[str, bytes] | None = None
        if self._queue is not None:
            holds = (self.key("holds"), json.dumps(self._queue.export()).encode("utf-8"))
            if holds != self._holds_written:
                writes.append(put(*holds))
        if not writes:
            return False
        try:
            held, _ = await self._elector.client.txn(
                [created_at(self._elector.key(), revision)], writes
            )
        except EtcdUnavailable as exc:
            self._log.warning("ha.memory_save_failed", key="ha", error=str(exc)[:300])
            return False
        if held:
            self._written, self._holds_written = (key, data), holds
        return held
