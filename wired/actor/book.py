"""The wiring book: every capability's wires on one server, and how they change.

Setting a wire checks its remote end first (through the internal wiring client); every
change is committed the same way, under the capability's lock: persisted (all wirings,
atomically), shown (publishing), then told to the subsystem through the capability's
callback. At start the stored wirings are restored: every stored wire is checked again
before it counts; a valid one is recorded and handed to the subsystem; one whose remote
cannot be reached is kept and listed (the plant's intent survives a restart of either side)
and re-checked in the background with backoff; one refused for good is dropped and reported.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Protocol

from wired.actor.capability import Capability, WiringChange
from wired.actor.remote import ActiveWire, RemoteChecker
from wired.actor.store import StoreIssue, WiringStore
from wired.actor.wire import Refused, Wire, check_endpoint, check_node_id, normalise_endpoint
from wired.contract import Refusal

log = logging.getLogger(__name__)

REVALIDATE_FIRST_DELAY = 1.0
REVALIDATE_MAX_DELAY = 30.0

Wires = Mapping[tuple[str, str], ActiveWire]


class Steps(Protocol):
    """The steps of a change: ``ActorHost``, whose subclass may change any of them.

    The conformance kit's broken servers (tests/conformance/servers.py) are such subclasses,
    so the book takes each step through this; the host's steps call the book's own.
    """

    async def commit(
        self, capability: Capability, wires: dict[tuple[str, str], ActiveWire]
    ) -> None: ...

    async def persist(self, changed: Mapping[str, Wires] | None = None) -> None: ...

    async def show(self, capability: Capability) -> None: ...

    async def notify(self, capability: Capability) -> None: ...


class WiringBook:
    """The capabilities of one server and their wires: set, clear, commit, restore."""

    def __init__(
        self,
        *,
        checker: RemoteChecker,
        store: WiringStore | None,
        steps: Steps,
        store_path: Path,
    ) -> None:
        self.checker = checker
        self.store = store
        self.steps = steps
        self.store_path = store_path
        """The wirings file, named in store issues (a placeholder when nothing persists)."""
        self.capabilities: dict[str, Capability] = {}
        self._persist_lock = asyncio.Lock()
        self._revalidation: asyncio.Task[None] | None = None

    def local(self, capability_id: str, scope: object | None) -> Capability:
        """The capability ``capability_id`` of ``scope`` (None: of this server); else Refused."""
        capability = self.capabilities.get(capability_id)
        if capability is None or (scope is not None and capability.scope is not scope):
            where = "this actor" if scope is not None else "this server"
            raise Refused(
                Refusal.INVALID_ARGUMENT, f"{capability_id!r} is not a capability of {where}", 0
            )
        return capability

    # ------------------------------------------------------------------ changing

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None:
        """Check ``wire``'s remote end, then record it on the capability; Refused if not."""
        capability = self.local(capability_id, scope)
        async with capability.lock:
            present = wire.key in capability.wires
            if (
                not capability.single_wire
                and not present
                and capability.max_wirings is not None
                and len(capability.wires) >= capability.max_wirings
            ):
                raise Refused(
                    Refusal.TOO_MANY_OPERATIONS,
                    f"{capability_id} already serves {len(capability.wires)} of at most"
                    f" {capability.max_wirings} consumers",
                    0,
                )
            remote = await self.checker.check(capability.local, wire)
            same = capability.wires.get(wire.key)
            unchanged = (
                same is not None
                and same.wire == wire
                and same.remote is not None
                and (not capability.single_wire or len(capability.wires) == 1)
            )
            if unchanged:
                return  # idempotent: nothing stored again, no model change announced
            active = ActiveWire(wire, remote)
            if capability.single_wire:
                wires = {wire.key: active}
            else:
                wires = {**capability.wires, wire.key: active}
            await self.steps.commit(capability, wires)
        log.info(
            "wired %s to %s at %s", capability_id, wire.remote_capability_id, wire.remote_endpoint
        )

    async def clear_wiring(
        self,
        capability_id: str,
        endpoint: str = "",
        node_id: str = "",
        *,
        scope: object | None = None,
    ) -> None:
        """Remove the wire to ``endpoint``/``node_id``, or every wire when endpoint is empty."""
        capability = self.local(capability_id, scope)
        if endpoint:
            check_endpoint(endpoint, argument=1)
            check_node_id(node_id, argument=2)
        async with capability.lock:
            if endpoint:
                key = (normalise_endpoint(endpoint), node_id)
                wires = {k: v for k, v in capability.wires.items() if k != key}
            else:
                wires = {}
            if wires.keys() != capability.wires.keys():
                await self.steps.commit(capability, wires)
        log.info("cleared %s %s", capability_id, endpoint or "(all wires)")

    async def commit(self, capability: Capability, wires: Wires) -> None:
        """Persist, then show, then tell the subsystem: in that order, under the lock."""
        await self.steps.persist({capability.id: wires})
        await self.steps.show(capability)
        await self.steps.notify(capability)

    async def persist(self, changed: Mapping[str, Wires] | None = None) -> None:
        """Write every capability's wires, with ``changed`` applied, then apply ``changed``.

        Under one lock, so that concurrent commits on different capabilities never write a
        snapshot that misses another's change. A failed write changes nothing.
        """
        changed = changed or {}
        async with self._persist_lock:
            if self.store is not None:
                snapshot = {cid: list(c.wires.values()) for cid, c in self.capabilities.items()}
                for cid, wires in changed.items():
                    snapshot[cid] = list(wires.values())
                await asyncio.to_thread(
                    self.store.save, {cid: [a.wire for a in ws] for cid, ws in snapshot.items()}
                )
            for cid, wires in changed.items():
                self.capabilities[cid].wires = dict(wires)

    async def notify(self, capability: Capability) -> None:
        """Hand the capability's wires to the vendor's callback; its failure undoes nothing."""
        if capability.on_change is None:
            return
        change = WiringChange(capability.id, capability.provided, tuple(capability.wires.values()))
        try:
            await capability.on_change(change)
        except Exception:  # the vendor's logic failing must not undo a recorded wire
            log.exception("subsystem callback of %s failed", capability.id)

    # ------------------------------------------------------------------ restart

    async def start(self) -> tuple[StoreIssue, ...]:
        """Restore the stored wirings; re-check those whose remote was away in the background."""
        issues = await self.restore()
        if any(a.remote is None for c in self.capabilities.values() for a in c.wires.values()):
            self._revalidation = asyncio.create_task(self.revalidate())
        return issues

    async def stop(self) -> None:
        """Stop the background re-checking."""
        task, self._revalidation = self._revalidation, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    async def restore(self) -> tuple[StoreIssue, ...]:
        """Load the store, re-check every wire, record the valid ones; return the issues."""
        if self.store is None:
            return ()
        stored = await asyncio.to_thread(self.store.load)
        issues = list(stored.issues)
        limit = asyncio.Semaphore(8)

        async def recheck(capability: Capability, wire: Wire) -> ActiveWire | None:
            async with limit:
                try:
                    return ActiveWire(wire, await self.checker.check(capability.local, wire))
                except Refused as refused:
                    if refused.refusal is Refusal.COMMUNICATION_ERROR:
                        return ActiveWire(wire, None)
                    issues.append(
                        StoreIssue(self.store_path, f"{capability.id}: dropped {refused}")
                    )
                    return None

        restored: dict[str, list[ActiveWire]] = {}
        async with asyncio.TaskGroup() as group:
            tasks = []
            for capability_id, wires in stored.wires.items():
                capability = self.capabilities.get(capability_id)
                if capability is None:
                    issues.append(
                        StoreIssue(self.store_path, f"{capability_id}: no such capability here")
                    )
                    continue
                if capability.single_wire and len(wires) > 1:
                    issues.append(
                        StoreIssue(
                            self.store_path,
                            f"{capability_id}: kept the last of {len(wires)} wires",
                        )
                    )
                    wires = wires[-1:]
                for wire in wires:
                    tasks.append((capability, group.create_task(recheck(capability, wire))))
        for capability, task in tasks:
            active = task.result()
            if active is not None:
                restored.setdefault(capability.id, []).append(active)
        # Record everything first and persist once: a crash now loses nothing.
        for capability_id, actives in restored.items():
            self.capabilities[capability_id].wires = {a.wire.key: a for a in actives}
        if restored or issues:
            await self.steps.persist()
        for capability_id in restored:
            await self.steps.show(self.capabilities[capability_id])
            await self.steps.notify(self.capabilities[capability_id])
        for issue in issues:
            log.warning("wiring store: %s", issue)
        return tuple(issues)

    async def revalidate(self) -> None:
        """Keep re-checking restored wires whose remote was unreachable, with backoff."""
        delay = REVALIDATE_FIRST_DELAY
        while True:
            await asyncio.sleep(delay)
            pending = [
                (capability, active)
                for capability in self.capabilities.values()
                for active in capability.wires.values()
                if active.remote is None
            ]
            if not pending:
                return
            for capability, active in pending:
                async with capability.lock:
                    if capability.wires.get(active.wire.key) is not active:
                        continue  # rewired meanwhile
                    wires = dict(capability.wires)
                    try:
                        wires[active.wire.key] = ActiveWire(
                            active.wire, await self.checker.check(capability.local, active.wire)
                        )
                    except Refused as refused:
                        if refused.refusal is Refusal.COMMUNICATION_ERROR:
                            continue
                        del wires[active.wire.key]
                        log.warning("restored wire of %s dropped: %s", capability.id, refused)
                    await self.steps.commit(capability, wires)
            delay = min(delay * 2, REVALIDATE_MAX_DELAY)
