"""The actuator: one planned action as one OPC UA method call, and what its answer means.

SetWiring/ClearWiring (native) and SET_WIRING (prototype) are found by browse name under
the node the plan names, once per session. tenacity retries the single call only for
transport trouble (a lost connection, a timeout, a busy server); an answer from the actor
is final for this attempt and is classified as retryable (the actor could not reach the
remote, or is busy) or permanent (type mismatch, unknown node, access denied: calling
again cannot help until something changes).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from asyncua import Client, ua
from tenacity import AsyncRetrying, retry_if_exception, stop_after_attempt, wait_exponential

from wired.contract import Dialect, Native, Prototype
from wired.model.plan import Action, Op
from wired.opcua.errors import status_name

UNKNOWN_OUTCOME = frozenset({"Timeout", "ConnectionLost"})
"""Failures after which the actor may or may not have done what it was asked."""
PERMANENT = frozenset(
    {
        "BadTypeMismatch",
        "BadNodeIdUnknown",
        "BadNodeIdInvalid",
        "BadInvalidArgument",
        "BadArgumentsMissing",
        "BadTooManyArguments",
        "BadUserAccessDenied",
        "BadMethodInvalid",
        "BadNotExecutable",
        "BadNoMatch",
        "UnexpectedAnswer",
    }
)
"""Answers that a repeat of the same call cannot change."""

_TRANSPORT = frozenset(
    {"BadServerNotConnected", "BadTooManySessions", "BadSessionClosed", "BadConnectionClosed"}
)


@dataclass(frozen=True, slots=True)
class CallOutcome:
    """What a wiring call came to."""

    ok: bool
    method: str
    status: str
    """``Good``, a Bad status name, or ``Timeout``, ``ConnectionLost``, ``UnexpectedAnswer``."""
    message: str = ""

    @property
    def unknown(self) -> bool:
        """Whether the call may have taken effect although it failed (no answer came)."""
        return not self.ok and self.status in UNKNOWN_OUTCOME

    @property
    def permanent(self) -> bool:
        """Whether retrying the same call is pointless until something changes."""
        return not self.ok and self.status in PERMANENT

    @property
    def reason(self) -> str:
        """CamelCase reason for conditions: AccessDenied, TypeMismatch, ..."""
        if self.status == "BadUserAccessDenied":
            return "AccessDenied"
        return self.status.removeprefix("Bad") if self.status.startswith("Bad") else self.status


class _Transport(Exception):
    """A failure of the channel, not an answer of the actor: worth one more try."""


NOT_LEADER = "NotLeader"
"""The status of a call the fence stopped before it was sent: nothing went out."""


class Actuator:
    """Executes actions on connected clients; remembers method nodes per client.

    ``fence``: asked right before each request is sent, every attempt included (None: it
    may go; else why not). With others of an active/standby pair it is the leader's own
    look at its lease, so that what came between the HA gate and the send (finding the
    method on a new session, the wait before another attempt, a pause of the process)
    never lets a deposed leader's call out.
    """

    def __init__(
        self,
        *,
        timeout: float = 5.0,
        attempts: int = 3,
        fence: Callable[[], str | None] | None = None,
    ) -> None:
        self.timeout = timeout
        self.attempts = attempts
        self.fence = fence
        self._methods: dict[tuple[int, str, str], ua.NodeId] = {}

    def method_name(self, action: Action) -> str:
        """The browse name of the method that carries out ``action``."""
        if action.rewire.dialect is Dialect.PROTOTYPE:
            return Prototype.SET_WIRING
        return Native.SET_WIRING if action.op is Op.SET else Native.CLEAR_WIRING

    async def execute(self, client: Client, action: Action) -> CallOutcome:
        """Call the method for ``action`` on ``client`` and classify the answer."""
        method = self.method_name(action)
        try:
            async for attempt in AsyncRetrying(
                stop=stop_after_attempt(self.attempts),
                wait=wait_exponential(multiplier=0.1, max=1.0),
                retry=retry_if_exception(lambda exc: isinstance(exc, _Transport)),
                reraise=True,
            ):
                with attempt:
                    return await self._call(client, action, method)
        except _Transport as exc:
            return CallOutcome(False, method, str(exc.args[0]), str(exc.args[1]))
        raise AssertionError("unreachable: AsyncRetrying either returns or raises")

    async def _call(self, client: Client, action: Action, method: str) -> CallOutcome:
        try:
            async with asyncio.timeout(self.timeout):
                method_id = await self._method_id(client, action, method)
                if method_id is None:
                    return CallOutcome(
                        False,
                        method,
                        "BadMethodInvalid",
                        f"no {method} under {action.rewire.object_node_id}",
                    )
                request = ua.CallMethodRequest()
                request.ObjectId = ua.NodeId.from_string(action.rewire.object_node_id)
                request.MethodId = method_id
                request.InputArguments = [
                    ua.Variant(a, ua.VariantType.String) for a in arguments(action)
                ]
                # Between this look and the request's bytes leaving, nothing but asyncua's
                # look at its session (which waits only while asyncua itself reconnects a
                # session, which wired's pool never has it do).
                fenced = self.fence() if self.fence is not None else None
                if fenced is not None:
                    return CallOutcome(False, method, NOT_LEADER, fenced)
                [result] = await client.uaclient.call([request])
        except TimeoutError:
            raise _Transport("Timeout", f"no answer within {self.timeout:g} s") from None
        except ua.UaStatusCodeError as exc:
            name = status_name(exc)
            if name in _TRANSPORT:
                raise _Transport(name, "the session broke") from None
            return CallOutcome(False, method, name, "refused for the whole request")
        except (ConnectionError, OSError, ua.UaError) as exc:
            raise _Transport("ConnectionLost", str(exc) or type(exc).__name__) from None
        return interpret(method, result)

    async def _method_id(self, client: Client, action: Action, method: str) -> ua.NodeId | None:
        key = (id(client), action.rewire.object_node_id, method)
        if key not in self._methods:
            node = client.get_node(action.rewire.object_node_id)
            for child in await node.get_children_descriptions(refs=ua.ObjectIds.HasComponent):
                if child.BrowseName.Name == method and child.NodeClass == ua.NodeClass.Method:
                    self._methods[key] = child.NodeId
                    break
            else:
                return None
        return self._methods[key]

    def forget(self, client: Client) -> None:
        """Drop what was learnt through ``client`` (it was closed or replaced)."""
        for key in [k for k in self._methods if k[0] == id(client)]:
            del self._methods[key]


def arguments(action: Action) -> list[str]:
    """The String input arguments of the call, in the contract's order."""
    capability = action.target.capability
    remote = action.remote
    if action.op is Op.SET and remote is not None:
        return [capability, remote.capability_id, remote.endpoint, remote.node_id, remote.role]
    if action.rewire.dialect is Dialect.PROTOTYPE:
        return [capability, "", "", "", ""]  # SET_WIRING with an empty endpoint unsets
    if remote is None:
        return [capability, "", ""]
    return [capability, remote.endpoint, remote.node_id]


def interpret(method: str, result: Any) -> CallOutcome:
    """The outcome of a CallMethodResult: the status, or the prototype's answer text."""
    status = ua.StatusCode(result.StatusCode.value)
    if not status.is_good():
        marked = [
            i for i, code in enumerate(result.InputArgumentResults or []) if not code.is_good()
        ]
        detail = f"argument {marked[0] + 1} was refused" if marked else ""
        return CallOutcome(False, method, str(status.name), detail)
    if method != Prototype.SET_WIRING:
        return CallOutcome(True, method, "Good")
    outputs = result.OutputArguments or []
    text = outputs[0].Value if outputs and isinstance(outputs[0].Value, str) else None
    if text == Prototype.WIRING_COMPLETED:
        return CallOutcome(True, method, "Good")
    if text is None:
        return CallOutcome(False, method, "UnexpectedAnswer", "SET_WIRING gave no text")
    name, _, message = text.partition(":")
    if name.startswith("Bad") and name.isidentifier():
        return CallOutcome(False, method, name, message.strip())
    return CallOutcome(False, method, "UnexpectedAnswer", text[:200])
