"""The Wiring endpoint's OPC UA methods: String arguments in, book calls, status codes out.

asyncua calls a method handler as ``handler(parent_node_id, *variants)``. Each handler
here checks the arguments, calls the wiring book's ``set_wiring`` or ``clear_wiring``, and turns
a ``Refused`` into what the caller receives: a Bad status code with InputArgumentResults
(native), or the refusal as text (the prototype's SET_WIRING). It never raises: asyncua
would answer a raised exception with BadUnexpectedError and no reason. Each call first
waits out the host's ``wiring_delay`` (a fault, normally none; see wired/actor/delay.py)
and is recorded in its call log.
"""

from __future__ import annotations

import logging
from collections.abc import Awaitable, Callable, Sequence
from typing import Any, Protocol

from asyncua import ua

from wired.actor.calls import CallLog
from wired.actor.delay import Abandoned, WiringDelay
from wired.actor.wire import Refused, Wire, check_wire_arguments
from wired.contract import (
    CLEAR_WIRING_INPUTS,
    SET_WIRING_INPUTS,
    SET_WIRING_PROTOTYPE_INPUTS,
    Prototype,
    Refusal,
)

log = logging.getLogger(__name__)

Handler = Callable[..., Awaitable[Any]]


class Book(Protocol):
    """What the methods change: the wires of the server's capabilities (``book.WiringBook``)."""

    async def set_wiring(
        self, capability_id: str, wire: Wire, *, scope: object | None = None
    ) -> None: ...

    async def clear_wiring(
        self,
        capability_id: str,
        endpoint: str = "",
        node_id: str = "",
        *,
        scope: object | None = None,
    ) -> None: ...


#: What a call held by the wiring delay answers when its server stops.
SHUTDOWN = "BadShutdown"


def _native(
    name: str,
    count: int,
    operation: Callable[[list[str]], Awaitable[None]],
    calls: CallLog,
    delay: WiringDelay,
) -> Handler:
    """A native method: Good with no outputs, or the refusal's status code; each call recorded."""

    async def handler(parent: ua.NodeId, *args: ua.Variant) -> Any:
        local_id = first_string(args)
        try:
            await delay.hold()
            await operation(strings(args, count))
        except Abandoned:
            calls.record(name, local_id, SHUTDOWN)
            return ua.StatusCode(ua.StatusCodes.BadShutdown)
        except Refused as refused:
            log.warning("%s refused: %s", name, refused)
            calls.record(name, local_id, refused.refusal.value)
            return refusal_result(refused, count)
        except Exception:  # a bug must be logged here, not hidden as BadUnexpectedError
            log.exception("%s failed", name)
            calls.record(name, local_id, "BadInternalError")
            return ua.StatusCode(ua.StatusCodes.BadInternalError)
        calls.record(name, local_id, "Good")
        return []

    return handler


def set_wiring(book: Book, actor: object, *, calls: CallLog, delay: WiringDelay) -> Handler:
    """SetWiring(LocalCapabilityId, RemoteCapabilityId, RemoteEndpoint, RemoteNodeId, Role)."""

    async def operation(args: list[str]) -> None:
        local_id, *remote = args
        await book.set_wiring(local_id, check_wire_arguments(*remote), scope=actor)

    return _native("SetWiring", len(SET_WIRING_INPUTS), operation, calls, delay)


def clear_wiring(book: Book, actor: object, *, calls: CallLog, delay: WiringDelay) -> Handler:
    """ClearWiring(LocalCapabilityId, RemoteEndpoint, RemoteNodeId)."""

    async def operation(args: list[str]) -> None:
        local_id, endpoint, node_id = args
        await book.clear_wiring(local_id, endpoint, node_id, scope=actor)

    return _native("ClearWiring", len(CLEAR_WIRING_INPUTS), operation, calls, delay)


def prototype_set_wiring(
    book: Book, capability_id: str, unit: object, *, calls: CallLog, delay: WiringDelay
) -> Handler:
    """SET_WIRING of the prototype unit ``unit``: "Wiring completed", or the refusal as text."""

    async def handler(parent: ua.NodeId, *args: ua.Variant) -> Any:
        try:
            await delay.hold()
            local_id, *remote = strings(args, len(SET_WIRING_PROTOTYPE_INPUTS))
            if local_id != capability_id:
                raise Refused(
                    Refusal.INVALID_ARGUMENT, f"{local_id!r} is not this unit's capability", 0
                )
            if remote[1] == "":
                await book.clear_wiring(capability_id, scope=unit)
            else:
                await book.set_wiring(capability_id, check_wire_arguments(*remote))
        except Abandoned:
            calls.record("SET_WIRING", first_string(args), SHUTDOWN)
            return [ua.Variant(f"{SHUTDOWN}: the server is stopping", ua.VariantType.String)]
        except Refused as refused:
            log.warning("SET_WIRING refused: %s", refused)
            calls.record("SET_WIRING", first_string(args), refused.refusal.value)
            return [ua.Variant(str(refused), ua.VariantType.String)]
        except Exception as exc:  # the prototype reports every failure as text
            log.exception("SET_WIRING failed")
            calls.record("SET_WIRING", first_string(args), "BadInternalError")
            return [ua.Variant(f"BadInternalError: {exc}", ua.VariantType.String)]
        calls.record("SET_WIRING", first_string(args), "Good")
        return [ua.Variant(Prototype.WIRING_COMPLETED, ua.VariantType.String)]

    return handler


def first_string(args: Sequence[Any]) -> str:
    """The first argument if it is a String (the LocalCapabilityId), else ""."""
    value = args[0].Value if args and isinstance(args[0], ua.Variant) else None
    return value if isinstance(value, str) else ""


def strings(args: Sequence[Any], count: int) -> list[str]:
    """The method's arguments as strings; Refused unless exactly ``count`` String arguments."""
    if len(args) != count:
        raise Refused(Refusal.INVALID_ARGUMENT, f"expected {count} arguments, got {len(args)}")
    values = []
    for index, arg in enumerate(args):
        value = arg.Value if isinstance(arg, ua.Variant) else arg
        if value is None:
            value = ""
        if not isinstance(value, str):
            raise Refused(Refusal.INVALID_ARGUMENT, f"argument {index + 1} is not a String", index)
        values.append(value)
    return values


def refusal_result(refused: Refused, count: int) -> ua.CallMethodResult:
    """The CallMethodResult of a refused call, marking the argument at fault."""
    result = ua.CallMethodResult()
    result.StatusCode = refused.status
    result.InputArgumentResults = [
        ua.StatusCode(ua.StatusCodes.BadInvalidArgument)
        if index == refused.argument
        else ua.StatusCode(ua.StatusCodes.Good)
        for index in range(count)
    ]
    return result
