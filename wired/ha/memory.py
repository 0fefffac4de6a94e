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
from wired.model.actual import Actual
from wired.model.memory_codec import UnusableMemory, decode, down_part, encode


class EtcdMemory:
    """``load`` and ``save`` of the memory of down servers, in etcd, fenced by ``elector``."""

    def __init__(
        self, *, elector: Elector, spec: Callable[[], str], log: FilteringBoundLogger
    ) -> None:
        self._elector = elector
        self._spec = spec
        self._log = log
        self._written: tuple[str, bytes] | None = None

    def key(self) -> str:
        """Where the spec in force keeps its memory."""
        return f"{self._elector.settings.prefix}/{self._spec()}/memory"

    async def load(self) -> Actual | None:
        """The memory the leader wrote; None when there is none that can be used."""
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
        if self._written == (key, data):
            return False
        try:
            held, _ = await self._elector.client.txn(
                [created_at(self._elector.key(), revision)], [put(key, data)]
            )
        except EtcdUnavailable as exc:
            self._log.warning("ha.memory_save_failed", key="ha", error=str(exc)[:300])
            return False
        if held:
            self._written = (key, data)
        return held
