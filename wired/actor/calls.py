"""The actor's record of Wiring calls: when, which method, which client session, the outcome.

An actor is the one witness of who rewired it that does not depend on the callers telling
the truth. ``CallLog`` keeps the last ``limit`` calls in memory (a bounded deque; nothing is
written to disk) and ``ActorHost.calls`` exposes it: vendors can show it on a panel, and the
HA tests read it to prove that only the leader calls.

The caller is named by its OPC UA session's SessionName (``wired`` names its sessions
``wired <member> Session<n>``). asyncua 2.1 hands a method handler neither the session nor
its name, so two small hooks, both here:

* the server's ``create_session`` is wrapped so that each new session's CreateSession
  parameters are seen; its SessionName is kept in a weak map (nothing on asyncua's objects);
* asyncua runs each connection's requests in one task, and a coroutine method handler runs
  inside it, so the session whose connection task is the current task is the caller.

When either cannot be found (another asyncua, a handler run some other way), the caller is
``"?"``: the record is still kept.
"""

from __future__ import annotations

import asyncio
import collections
import time
import weakref
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from asyncua import Server

UNKNOWN_CALLER = "?"


@dataclass(frozen=True, slots=True)
class CallRecord:
    """One Wiring call as the actor received it."""

    at: float
    """Wall-clock seconds (``time.time()``) when the call arrived."""
    method: str
    """``SetWiring``, ``ClearWiring`` or the prototype's ``SET_WIRING``."""
    caller: str
    """The calling session's name (``wired box-a Session1``), or ``"?"``."""
    local_id: str
    """The LocalCapabilityId argument ("" when the arguments were unreadable)."""
    outcome: str
    """``Good``, or the name of the refusing status code."""


class CallLog:
    """The last ``limit`` Wiring calls of one actor host, oldest first."""

    def __init__(self, server: Server, *, limit: int = 1000) -> None:
        self._server = server
        self._records: collections.deque[CallRecord] = collections.deque(maxlen=limit)
        self._names: weakref.WeakKeyDictionary[Any, str] = weakref.WeakKeyDictionary()
        _name_sessions(server, self._names)

    def record(self, method: str, local_id: str, outcome: str, *, at: float | None = None) -> None:
        """Note a call that the current task (the caller's connection) is making."""
        stamp = time.time() if at is None else at
        who = caller(self._server, self._names)
        self._records.append(CallRecord(stamp, method, who, local_id, outcome))

    def __iter__(self) -> Iterator[CallRecord]:
        return iter(tuple(self._records))

    def __len__(self) -> int:
        return len(self._records)


def caller(server: Server, names: weakref.WeakKeyDictionary[Any, str]) -> str:
    """The SessionName of the session whose connection runs the current task, or ``"?"``."""
    task = asyncio.current_task()
    binary: Any = getattr(server, "bserver", None)
    for protocol in getattr(binary, "clients", ()):
        # asyncua 2.1: one task per connection (``_task``) processes its requests in order.
        if getattr(protocol, "_task", None) is not task:
            continue
        session = getattr(getattr(protocol, "processor", None), "session", None)
        return names.get(session, UNKNOWN_CALLER) if session is not None else UNKNOWN_CALLER
    return UNKNOWN_CALLER


def _name_sessions(server: Server, names: weakref.WeakKeyDictionary[Any, str]) -> None:
    """Wrap ``server``'s session factory so that each session's SessionName lands in ``names``."""
    internal: Any = server.iserver
    make = internal.create_session

    def create_session(*args: Any, **kwargs: Any) -> Any:
        session = make(*args, **kwargs)
        opening = session.create_session

        async def create(params: Any, *rest: Any, **options: Any) -> Any:
            name = getattr(params, "SessionName", None)
            if isinstance(name, str) and name:
                names[session] = name
            return await opening(params, *rest, **options)

        session.create_session = create
        return session

    internal.create_session = create_session
