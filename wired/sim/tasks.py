"""Ending the simulator's own tasks: cancel, wait, and never swallow the caller's cancellation."""

from __future__ import annotations

import asyncio
from typing import Any


async def cancel_and_wait(task: asyncio.Task[Any]) -> None:
    """Cancel ``task`` and wait until it has ended.

    Its CancelledError is expected and absorbed; one aimed at the *caller* while it waits (a
    timeout around a switch-off, a test's own deadline) is raised on, so that a task that
    does not end cannot hold its caller forever.
    """
    current = asyncio.current_task()
    before = current.cancelling() if current is not None else 0
    task.cancel()
    try:
        await task
    except asyncio.CancelledError:
        if current is not None and current.cancelling() > before:
            raise
