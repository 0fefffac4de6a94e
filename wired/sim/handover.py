"""The providing side of pallet sync: State, Initiate and Start on a machine's own server.

``HandoverServer`` runs the protocol (see ``wired.sim.protocol``) for one provided sync
capability; the machine supplies a ``Provider`` that decides what may be loaded or
unloaded and performs the physical transfer. The server checks two things before anything
else, in this order:

1. **Exclusivity.** A consumer is *engaged* from its Initiate until its handover is done
   (for a plotter: from loading the pallet until it is unloaded again). Another consumer
   calling meanwhile is the paper's "two robots in one machine": refused with CONFLICT and
   reported as an incident.
2. **Physics.** The consumer names its position; a provider that does not face it refuses
   with WRONG_POSITION (a wrong wire) and reports it.

A READY handover that is not started within ``reservation`` seconds expires. Start is
idempotent: repeating the last completed token returns the same result, so a consumer
whose call timed out can ask again.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
from dataclasses import dataclass
from typing import Any, Protocol

from asyncua import Node, Server, ua

from wired.sim import nodes
from wired.sim.incidents import IncidentKind, IncidentLog
from wired.sim.physics import Physics, PhysicsError
from wired.sim.protocol import Direction, HandoverState, Pallet, Reason, Reply, ReplyStatus

log = logging.getLogger(__name__)

INITIATE_INPUTS = (
    ("Direction", "LOAD, UNLOAD or ABORT."),
    ("Consumer", "The consumer's physical position, e.g. turntable1/NORTH."),
    ("Pallet", "LOAD: the pallet record (JSON); ABORT: the token; UNLOAD: empty."),
)
START_INPUTS = (
    ("Token", "The token Initiate returned."),
    ("Consumer", "The consumer's physical position, as in Initiate."),
)
RESULT_OUTPUTS = (("Result", "JSON: status READY/COMPLETE/ABORTED/REFUSED, token, pallet."),)


class Denied(Exception):
    """A provider's "no" to a LOAD or UNLOAD, with the reason the consumer gets."""

    def __init__(self, reason: Reason, message: str) -> None:
        super().__init__(reason, message)
        self.reason = reason
        self.message = message


@dataclass(eq=False, slots=True)
class Handover:
    """One handover from Initiate to completion."""

    token: str
    consumer: str
    direction: Direction
    pallet: Pallet
    deadline: float
    context: object = None
    """What the provider attached when it admitted the handover."""
    executing: bool = False


class Provider(Protocol):
    """What a machine decides and does for one of its provided sync capabilities."""

    def idle_state(self) -> HandoverState:
        """IDLE_EMPTY, IDLE_LOADED or BUSY, from the machine's own state."""
        ...

    async def admit(self, pallet: Pallet, consumer: str) -> object:
        """Accept a LOAD of ``pallet`` (return a context) or raise Denied."""
        ...

    async def offer(self, consumer: str) -> tuple[Pallet, object]:
        """The pallet an UNLOAD would hand out (and a context), or raise Denied."""
        ...

    async def execute(self, handover: Handover) -> Pallet:
        """Move the pallet (physics included); return the record the consumer gets."""
        ...

    async def release(self, handover: Handover) -> None:
        """Undo what admit or offer reserved: the handover was aborted or expired."""
        ...

    async def finished(self, handover: Handover) -> None:
        """The handover is complete: go on with the machine's work."""
        ...

    def keeps_consumer(self, handover: Handover) -> bool:
        """Whether the consumer stays engaged after this handover (a plotter's job)."""
        ...


class HandoverServer:
    """The protocol engine of one provided sync capability."""

    def __init__(
        self,
        *,
        machine: str,
        position: str,
        provider: Provider,
        physics: Physics,
        incidents: IncidentLog,
        reservation: float,
    ) -> None:
        self.machine = machine
        self.position = position
        self.provider = provider
        self.physics = physics
        self.incidents = incidents
        self.reservation = reservation
        self.state = HandoverState.IDLE_EMPTY
        self.active: Handover | None = None
        self.held_by: str | None = None
        """The consumer that stays engaged between handovers (a plotter's job)."""
        self._last: tuple[str, Reply] | None = None
        self._tokens = itertools.count(1)
        self._lock = asyncio.Lock()
        self._changed = asyncio.Event()
        self._server: Server | None = None
        self._state_node: Node | None = None

    @property
    def engaged(self) -> str | None:
        """The consumer this provider is busy with, if any."""
        return self.active.consumer if self.active is not None else self.held_by

    # ------------------------------------------------------------------ OPC UA

    async def expose(self, server: Server, parent: Node, ns: int, path: str) -> list[Node]:
        """Add State, Initiate and Start under ``parent``; return them (for ImplementedBy)."""
        self._server = server
        self.state = self.provider.idle_state() if self.active is None else self.state
        self._state_node = await nodes.add_text(parent, ns, f"{path}/State", self.state.value)
        initiate = await nodes.add_method(
            parent, ns, f"{path}/Initiate", self._on_initiate, INITIATE_INPUTS, RESULT_OUTPUTS
        )
        start = await nodes.add_method(
            parent, ns, f"{path}/Start", self._on_start, START_INPUTS, RESULT_OUTPUTS
        )
        return [self._state_node, initiate, start]

    async def _on_initiate(self, parent: ua.NodeId, *args: Any) -> Any:
        texts = nodes.strings(args, len(INITIATE_INPUTS))
        if texts is None:
            return ua.StatusCode(ua.StatusCodes.BadInvalidArgument)
        return await self._answer(self.initiate(*texts))

    async def _on_start(self, parent: ua.NodeId, *args: Any) -> Any:
        texts = nodes.strings(args, len(START_INPUTS))
        if texts is None:
            return ua.StatusCode(ua.StatusCodes.BadInvalidArgument)
        return await self._answer(self.start(*texts))

    async def _answer(self, call: Any) -> list[ua.Variant]:
        try:
            reply: Reply = await call
        except Exception as exc:  # a method that raises reaches the client as BadUnexpectedError
            log.exception("%s: handover call failed", self.machine)
            reply = Reply.refused(Reason.INTERNAL, f"{type(exc).__name__}: {exc}")
        return [ua.Variant(reply.encode(), ua.VariantType.String)]

    # ------------------------------------------------------------------ protocol

    async def initiate(self, direction_text: str, consumer: str, argument: str) -> Reply:
        """Initiate: reserve a LOAD or UNLOAD for ``consumer``, or ABORT its READY handover."""
        try:
            direction = Direction(direction_text)
        except ValueError:
            return Reply.refused(Reason.BAD_REQUEST, f"direction {direction_text!r} is unknown")
        if not consumer:
            return Reply.refused(Reason.BAD_REQUEST, "the consumer must name its position")
        if direction is Direction.ABORT:
            return await self.abort(argument, consumer)
        async with self._lock:
            refusal = self._check_consumer(consumer)
            if refusal is not None:
                return refusal
            if self.active is not None and self.active.executing:
                return Reply.refused(Reason.BUSY, f"{self.position} is moving a pallet")
            if self.active is not None:  # the same consumer starts over
                await self._drop(self.active)
            try:
                if direction is Direction.LOAD:
                    pallet = Pallet.decode(argument)
                    context = await self.provider.admit(pallet, consumer)
                else:
                    pallet, context = await self.provider.offer(consumer)
            except ValueError as exc:
                return Reply.refused(Reason.BAD_REQUEST, str(exc))
            except Denied as denied:
                return Reply.refused(denied.reason, denied.message)
            token = f"{self.machine}-{next(self._tokens)}"
            deadline = asyncio.get_running_loop().time() + self.reservation
            self.active = Handover(token, consumer, direction, pallet, deadline, context)
            await self._show(HandoverState.READY)
            self._changed.set()
        offered = pallet if direction is Direction.UNLOAD else None
        return Reply(ReplyStatus.READY, token=token, pallet=offered)

    async def start(self, token: str, consumer: str) -> Reply:
        """Start: perform the READY handover ``token`` (the same answer again on a repeat)."""
        async with self._lock:
            if self._last is not None and self._last[0] == token:
                return self._last[1]
            handover = self.active
            if handover is not None and handover.consumer != consumer:
                return self._conflict(consumer, handover.consumer)
            if handover is None or handover.token != token or handover.executing:
                return Reply.refused(Reason.UNKNOWN_TOKEN, f"no READY handover {token!r}")
            handover.executing = True
            await self._show(HandoverState.EXECUTE)
        try:
            pallet = await self.provider.execute(handover)
        except PhysicsError as exc:
            async with self._lock:
                await self._drop(handover)
            self.incidents.report(IncidentKind.PROTOCOL, self.machine, consumer, str(exc))
            return Reply.refused(Reason.PHYSICS, str(exc))
        except BaseException:
            async with self._lock:  # cancelled (machine stopped) or a bug: nothing moved
                await self._drop(handover)
            raise
        async with self._lock:
            self.active = None
            self.held_by = consumer if self.provider.keeps_consumer(handover) else None
            reply = Reply(ReplyStatus.COMPLETE, token=token, pallet=pallet)
            self._last = (token, reply)
            await self._show(HandoverState.COMPLETE)
            self._changed.set()
        await self.provider.finished(handover)
        await self.refresh()
        return reply

    async def abort(self, token: str, consumer: str) -> Reply:
        """Drop the consumer's READY handover ``token`` (nothing happens for another one)."""
        async with self._lock:
            handover = self.active
            if (
                handover is not None
                and handover.token == token
                and handover.consumer == consumer
                and not handover.executing
            ):
                await self._drop(handover)
        return Reply(ReplyStatus.ABORTED, token=token)

    def _check_consumer(self, consumer: str) -> Reply | None:
        if (
            self.active is None
            and self.held_by is not None
            and self.held_by != self.physics.facing(self.position)
        ):
            # The consumer it kept no longer faces it: the machine was carried away. A Start
            # that completed while it was being switched off for the move set it afterwards.
            log.info("%s: %s no longer faces it, released", self.machine, self.held_by)
            self.held_by = None
        engaged = self.engaged
        if engaged is not None and engaged != consumer:
            return self._conflict(consumer, engaged)
        facing = self.physics.facing(self.position)
        if facing != consumer:
            where = f"it faces {facing}" if facing else "nothing faces it"
            message = f"{consumer} asked {self.position}, but {where}"
            self.incidents.report(IncidentKind.WRONG_WIRE, self.machine, consumer, message)
            return Reply.refused(Reason.WRONG_POSITION, message)
        return None

    def _conflict(self, intruder: str, engaged: str) -> Reply:
        message = f"{intruder} reached into {self.position} while {engaged} is engaged with it"
        self.incidents.report(IncidentKind.CONFLICT, self.machine, intruder, message)
        return Reply.refused(Reason.CONFLICT, message)

    async def _drop(self, handover: Handover) -> None:
        """Forget a handover that will not complete (under the lock)."""
        if self.active is handover:
            self.active = None
            await self.provider.release(handover)
            self.state = self.provider.idle_state()
            await self._show(self.state)
            self._changed.set()

    async def reset(self) -> None:
        """Forget a READY handover and the server's nodes (the machine was switched off)."""
        async with self._lock:
            if self.active is not None:
                await self._drop(self.active)
        self._server, self._state_node = None, None

    # ------------------------------------------------------------------ state

    async def refresh(self) -> None:
        """Show the machine's idle state, unless a handover is under way."""
        if self.active is None:
            await self._show(self.provider.idle_state())

    async def _show(self, state: HandoverState) -> None:
        self.state = state
        if self._server is not None:
            await nodes.write(self._server, self._state_node, state.value)

    async def run(self) -> None:
        """Expire READY handovers that are not started in time (runs until cancelled)."""
        loop = asyncio.get_running_loop()
        while True:
            self._changed.clear()
            handover = self.active
            wait = None
            if handover is not None and not handover.executing:
                wait = max(0.0, handover.deadline - loop.time())
            try:
                async with asyncio.timeout(wait):
                    await self._changed.wait()
            except TimeoutError:
                async with self._lock:
                    if self.active is handover and handover is not None and not handover.executing:
                        log.info("%s: handover %s expired", self.machine, handover.token)
                        await self._drop(handover)
