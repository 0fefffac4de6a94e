"""The write cases' test rig: call, look at what is listed, and note each change's event.

Every call is followed by a reading of the capability's wire list (its ``Wirings``
folder, or the unit's ``WIRING_INFO``: a few requests, not a scan); when it changed, the
rig waits (bounded) for the GeneralModelChangeEvent naming it and records whether it
came. After two changes without an event it stops waiting, so a server that emits none
costs two waits, not one per call.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from wired.conformance.answers import Answer, WireValues, judge_answer
from wired.conformance.subjects import Remote, Target
from wired.contract import NATIVE_WIRE_PROPERTIES, PROTOTYPE_WIRE_VARIABLES, Native, Prototype
from wired.model.addressing import normalise_endpoint
from wired.opcua.conformance_probe import CallAnswer, Child, SeenEvent

EVENT_WAIT = 1.0
"""Seconds an event may take after a change (the probe publishes every 50 ms)."""
MISSES_BEFORE_GIVING_UP = 2

Restart = Callable[[], Awaitable[None]]
"""Restarts the server under test; returns once the restart was started or done."""


class Probe(Protocol):
    """What the rig needs of its client (``wired.opcua.conformance_probe``)."""

    subscribed: bool

    async def children(self, node_ids: Sequence[str]) -> list[list[Child]]: ...

    async def texts(self, node_ids: Sequence[str]) -> list[str | None]: ...

    async def call(self, object_node_id: str, method: str, args: Sequence[str]) -> CallAnswer: ...

    async def wait_event(
        self, node_id: str, *, since: float, within: float
    ) -> SeenEvent | None: ...

    def now(self) -> float: ...

    async def reopen(self, *, within: float) -> bool: ...


@dataclass(frozen=True, slots=True)
class Change:
    """A change of listed wires the kit caused, and whether its event came."""

    case_id: str
    capability_id: str
    event: bool | None
    """True: came; False: did not within the wait; None: not waited for (given up)."""


@dataclass(frozen=True, slots=True)
class Refusal:
    """A native call the server refused, and how it said so."""

    case_id: str
    answer: Answer
    at_fault: int | None = None
    """The input argument IM-21 names for this refusal (None: the case did not say)."""
    arguments: int = 0
    """How many input arguments the call had."""


@dataclass
class Rig:
    """One server under test, its probe, and what the cases observed so far."""

    probe: Probe
    changes: list[Change] = field(default_factory=list)
    refusals: list[Refusal] = field(default_factory=list)
    touched: dict[str, Target] = field(default_factory=dict)
    case_id: str = ""
    at_fault: int | None = None
    """The argument the next call's refusal must mark (IM-29); cleared by each call."""
    _misses: int = 0
    _folders: dict[str, str | None] = field(default_factory=dict)
    _last: dict[str, tuple[WireValues, ...]] = field(default_factory=dict)

    def forget(self) -> None:
        """Drop what was learnt of the server's nodes and lists (it restarted)."""
        self._folders.clear()
        self._last.clear()

    async def _folder(self, target: Target) -> str | None:
        key = target.capability.node_id
        if key not in self._folders:
            parent = key if target.native else target.actor.node_id
            name = Native.WIRINGS if target.native else Prototype.WIRING_INFO
            [kids] = await self.probe.children([parent])
            self._folders[key] = next((k.node_id for k in kids if k.browse_name == name), None)
        return self._folders[key]

    async def listed(self, target: Target) -> tuple[WireValues, ...]:
        """The wires ``target`` lists now, each with its four values (endpoint normalised)."""
        folder = await self._folder(target)
        if folder is None:
            return ()
        if target.native:
            [wires] = await self.probe.children([folder])
            objects = [w.node_id for w in wires if w.node_class == "Object"]
            groups = await self.probe.children(objects)
            names = NATIVE_WIRE_PROPERTIES
        else:
            groups = await self.probe.children([folder])
            names = PROTOTYPE_WIRE_VARIABLES
        places = [{c.browse_name: c.node_id for c in group} for group in groups]
        wanted = [place[name] for place in places for name in names if name in place]
        texts = dict(zip(wanted, await self.probe.texts(wanted), strict=True))
        found = []
        for place in places:
            values = [texts.get(place[n], "") if n in place else "" for n in names]
            capability_id, endpoint, node_id, role = (v if v is not None else "?" for v in values)
            if not target.native and not (capability_id or endpoint or node_id):
                continue  # an empty WIRING_INFO: unwired
            found.append((capability_id, normalise_endpoint(endpoint), node_id, role))
        listed = tuple(found)
        self._last[target.capability.node_id] = listed
        return listed

    async def _call(
        self, target: Target, method: str, args: Sequence[str], *, local: str | None = None
    ) -> tuple[Answer, tuple[WireValues, ...]]:
        self.touched.setdefault(target.capability.node_id, target)
        before = self._last.get(target.capability.node_id)
        if before is None:
            before = await self.listed(target)
        started = self.probe.now()
        arguments = [local or target.name, *args]
        raw = await self.probe.call(target.method_object, method, arguments)
        answer = judge_answer(
            raw.status, raw.text, native=target.native, input_results=raw.input_results
        )
        at_fault, self.at_fault = self.at_fault, None
        after = await self.listed(target)
        if not answer.accepted and target.native:
            self.refusals.append(Refusal(self.case_id, answer, at_fault, len(arguments)))
        if after != before:
            await self._await_event(target, started)
        return answer, after

    async def _await_event(self, target: Target, started: float) -> None:
        if self._misses >= MISSES_BEFORE_GIVING_UP:
            seen = await self.probe.wait_event(target.capability.node_id, since=started, within=0)
            self.changes.append(Change(self.case_id, target.name, True if seen else None))
            return
        seen = await self.probe.wait_event(
            target.capability.node_id, since=started, within=EVENT_WAIT
        )
        self._misses = 0 if seen else self._misses + 1
        self.changes.append(Change(self.case_id, target.name, seen is not None))

    async def set(
        self, target: Target, remote: Remote, *, local: str | None = None
    ) -> tuple[Answer, tuple[WireValues, ...]]:
        """SetWiring (or SET_WIRING) of ``target`` to ``remote``; the answer and the listing."""
        return await self._call(target, target.set_method, remote.values, local=local)

    async def set_raw(
        self, target: Target, values: Sequence[str]
    ) -> tuple[Answer, tuple[WireValues, ...]]:
        """A set call with the four remote arguments as given (malformed ones too)."""
        return await self._call(target, target.set_method, values)

    async def clear(
        self, target: Target, remote: Remote | None = None
    ) -> tuple[Answer, tuple[WireValues, ...]]:
        """ClearWiring of one wire (or all; prototype: SET_WIRING with an empty endpoint)."""
        if not target.native:
            return await self._call(target, target.set_method, ["", "", "", ""])
        args = [remote.endpoint, remote.node_id] if remote else ["", ""]
        return await self._call(target, "ClearWiring", args)

    async def reset(self, target: Target) -> tuple[WireValues, ...]:
        """Clear every wire of ``target``; what it lists afterwards."""
        _, after = await self.clear(target)
        return after
