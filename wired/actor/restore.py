"""Restoring an actor's wirings at start, and re-checking those whose remote was away.

Every stored wire is checked again before it counts: a valid one is recorded and handed
to the subsystem; one whose remote cannot be reached is kept and listed (the plant's
intent survives a restart of either side) and re-checked in the background with backoff;
one refused for good is dropped and reported.
"""

from __future__ import annotations

import asyncio
import logging
from typing import TYPE_CHECKING

from wired.actor.remote import ActiveWire
from wired.actor.store import StoreIssue
from wired.actor.wire import Refused, Wire
from wired.contract import Refusal

if TYPE_CHECKING:
    from wired.actor.host import ActorHost, Capability

log = logging.getLogger(__name__)

REVALIDATE_FIRST_DELAY = 1.0
REVALIDATE_MAX_DELAY = 30.0


async def restore(host: ActorHost) -> tuple[StoreIssue, ...]:
    """Load the store, re-check every wire, record the valid ones; return the issues."""
    if host.store is None:
        return ()
    stored = await asyncio.to_thread(host.store.load)
    issues = list(stored.issues)
    limit = asyncio.Semaphore(8)

    async def recheck(capability: Capability, wire: Wire) -> ActiveWire | None:
        async with limit:
            try:
                return ActiveWire(wire, await host.checker.check(capability.local, wire))
            except Refused as refused:
                if refused.refusal is Refusal.COMMUNICATION_ERROR:
                    return ActiveWire(wire, None)
                issues.append(StoreIssue(host.store_path, f"{capability.id}: dropped {refused}"))
                return None

    restored: dict[str, list[ActiveWire]] = {}
    async with asyncio.TaskGroup() as group:
        tasks = []
        for capability_id, wires in stored.wires.items():
            capability = host.capabilities.get(capability_id)
            if capability is None:
                issues.append(
                    StoreIssue(host.store_path, f"{capability_id}: no such capability here")
                )
                continue
            if capability.single_wire and len(wires) > 1:
                issues.append(
                    StoreIssue(
                        host.store_path, f"{capability_id}: kept the last of {len(wires)} wires"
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
        host.capabilities[capability_id].wires = {a.wire.key: a for a in actives}
    if restored or issues:
        await host.persist()
    for capability_id in restored:
        await host.show(host.capabilities[capability_id])
        await host.notify(host.capabilities[capability_id])
    for issue in issues:
        log.warning("wiring store: %s", issue)
    return tuple(issues)


async def revalidate(host: ActorHost) -> None:
    """Keep re-checking restored wires whose remote was unreachable, with backoff."""
    delay = REVALIDATE_FIRST_DELAY
    while True:
        await asyncio.sleep(delay)
        pending = [
            (capability, active)
            for capability in host.capabilities.values()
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
                        active.wire, await host.checker.check(capability.local, active.wire)
                    )
                except Refused as refused:
                    if refused.refusal is Refusal.COMMUNICATION_ERROR:
                        continue
                    del wires[active.wire.key]
                    log.warning("restored wire of %s dropped: %s", capability.id, refused)
                await host.commit(capability, wires)
        delay = min(delay * 2, REVALIDATE_MAX_DELAY)
