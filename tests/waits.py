"""Waiting in tests for what is meant, never for a fixed time.

``eventually`` polls a condition (plain or async) until it holds, within a deadline, and
fails with a message naming what did not happen (and, if given, what was seen instead).
``turns_until`` does the same without time at all: it yields to the event loop, for unit
tests on a fake clock where nothing may sleep.
"""

from __future__ import annotations

import asyncio
import inspect
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar, overload

T = TypeVar("T")


@overload
async def eventually(
    condition: Callable[[], Awaitable[T]],
    *,
    within: float,
    what: str,
    interval: float = ...,
    seen: Callable[[], object] | None = ...,
) -> T: ...


@overload
async def eventually(
    condition: Callable[[], T],
    *,
    within: float,
    what: str,
    interval: float = ...,
    seen: Callable[[], object] | None = ...,
) -> T: ...


async def eventually(
    condition: Callable[[], Any],
    *,
    within: float,
    what: str,
    interval: float = 0.05,
    seen: Callable[[], object] | None = None,
) -> Any:
    """The first truthy value of ``condition()`` within ``within`` seconds, or AssertionError
    ``"not within N s: WHAT"`` (with ``seen()`` appended, to show what was there instead)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + within
    while True:
        value = condition()
        if inspect.isawaitable(value):
            value = await value
        if value:
            return value
        if loop.time() >= deadline:
            detail = f"; saw {seen()}" if seen is not None else ""
            raise AssertionError(f"not within {within} s: {what}{detail}")
        await asyncio.sleep(interval)


async def turns_until(condition: Callable[[], bool], *, what: str, turns: int = 10_000) -> None:
    """Yield to the event loop until ``condition()`` holds, at most ``turns`` times (no time
    passes on any clock), or AssertionError naming ``what`` did not happen."""
    for _ in range(turns):
        if condition():
            return
        await asyncio.sleep(0)
    if not condition():
        raise AssertionError(f"not within {turns} loop turns: {what}")


async def idle_turns(turns: int) -> None:
    """Yield to the event loop ``turns`` times: what can happen without time passing does
    (to show that something did *not* happen, on a fake clock)."""
    for _ in range(turns):
        await asyncio.sleep(0)
