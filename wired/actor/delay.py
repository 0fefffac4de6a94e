"""A fault for tests and simulators: a server's Wiring calls answer late, or not at all.

    host.wiring_delay.set(3.0)          # SetWiring / ClearWiring answer after 3 s
    host.wiring_delay.set(None)         # they hang until the delay is lifted
    await host.wiring_delay.entered.wait()   # a call is being held now
    host.wiring_delay.set(0)            # normal again: held calls go on at once

Only the Wiring methods wait (SetWiring, ClearWiring, the prototype's SET_WIRING): reads,
browses and subscriptions answer at normal speed. Note that asyncua serves the requests of
one connection one at a time, so a held call also holds what its own client sends next on
that connection; other connections to the server are not affected.

A held call waits *before* it does anything, so it changes nothing until it goes on. It
measures its delay from when it arrived: lifting a hang to 3 s lets a call held for 5 s go
on at once. ``abandon`` (called by ``ActorHost.stop``) answers every held call
BadShutdown, so that no call outlives its server.
"""

from __future__ import annotations

import asyncio
import math


class Abandoned(Exception):
    """A held call given up because its server stops: it answers BadShutdown."""


class WiringDelay:
    """How long the Wiring calls of one server wait before they are handled.

    ``seconds`` is 0 (no delay, the default), a number of seconds, or None (hang until
    the delay is lifted or the server stops).
    """

    def __init__(self, seconds: float | None = 0.0) -> None:
        self.seconds: float | None = 0.0
        self.entered = asyncio.Event()
        """Set when a call starts to wait (never cleared here: clear it to await the next)."""
        self.held = 0
        """How many calls are waiting now."""
        self._changed = asyncio.Event()
        self._abandoned = 0
        self.set(seconds)

    def set(self, seconds: float | None) -> None:
        """Delay calls by ``seconds`` from their arrival (None: hang; 0: none), held ones too."""
        if seconds is not None and not 0 <= seconds < math.inf:
            raise ValueError(f"a wiring delay is 0 or more seconds, or None (hang), not {seconds}")
        self.seconds = seconds
        self._wake()

    def abandon(self) -> None:
        """Answer every call held now BadShutdown (the setting stays for later calls)."""
        self._abandoned += 1
        self._wake()

    async def hold(self) -> None:
        """Wait as long as the setting says; Abandoned if ``abandon`` is called meanwhile."""
        if self.seconds == 0:
            return
        loop = asyncio.get_running_loop()
        arrived, abandoned = loop.time(), self._abandoned
        self.held += 1
        self.entered.set()
        try:
            while True:
                if self._abandoned != abandoned:
                    raise Abandoned("the server is stopping")
                left = None if self.seconds is None else arrived + self.seconds - loop.time()
                if left is not None and left <= 0:
                    return
                changed = self._changed
                try:
                    async with asyncio.timeout(left):
                        await changed.wait()
                except TimeoutError:
                    pass  # the delay has passed, unless it changed meanwhile: look again
        finally:
            self.held -= 1

    def _wake(self) -> None:
        # A fresh event for the next change; every call waiting now looks at the setting.
        changed, self._changed = self._changed, asyncio.Event()
        changed.set()
