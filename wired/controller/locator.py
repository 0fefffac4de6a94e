"""Keeping track of where the servers named by identity are: asking the discovery servers.

The spec in force names some servers by ``applicationUri`` only. The locator asks the
spec's discovery servers where they are: at once when the spec changes what to look for,
every ``discovery.interval``, and soon after one of them is lost (a machine that comes
back at a new address is followed without an edit). Asks never overlap and are at least
``min_gap`` apart, so a server that keeps failing does not flood the discovery servers.
Each ask that changes something is told to ``on_change``; the daemon then places the
spec again (``wired.spec.placement``).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from wired.model.location import Answer, Location, locate
from wired.spec import parse_duration
from wired.spec.placement import by_identity
from wired.spec.schema import WiringSpec

MIN_GAP = 1.0
"""Seconds at least between two asks (a lost server asks again no sooner)."""


class Ask(Protocol):
    """Asks discovery servers what they list (``wired.opcua.lds.ask_all``)."""

    async def __call__(
        self, urls: Sequence[str], *, request_timeout: float, wanted: Collection[str] = ()
    ) -> list[Answer]: ...


@dataclass(frozen=True, slots=True)
class Asked:
    """One ask's outcome: the locations before and after, and every discovery server's answer."""

    before: Mapping[str, Location]
    after: Mapping[str, Location]
    answers: Sequence[Answer]


class Locator:
    """Where the servers of the spec in force that it names by identity are, kept current."""

    def __init__(
        self,
        *,
        ask: Ask,
        on_change: Callable[[Asked], None] = lambda asked: None,
        clock: Callable[[], float] = time.monotonic,
        min_gap: float = MIN_GAP,
    ) -> None:
        self.ask = ask
        self.on_change = on_change
        self.clock = clock
        self.min_gap = min_gap
        self.answers: tuple[Answer, ...] = ()
        """The last answer of each discovery server."""
        self._locations: dict[str, Location] = {}
        self._wanted: frozenset[str] = frozenset()
        self._servers: tuple[str, ...] = ()
        self._timeout = 5.0
        self._interval = 30.0
        self._asked_for: tuple[frozenset[str], tuple[str, ...]] | None = None
        self._last_ask = float("-inf")
        self._soon = asyncio.Event()
        self._stop = asyncio.Event()

    @property
    def locations(self) -> dict[str, Location] | None:
        """ApplicationUri to location; None until the discovery servers were first asked (a
        URI missing from it is not looked up yet; after an edit of the discovery servers,
        the places found before stand until the new ones answer)."""
        if self._asked_for is None:
            return None
        return dict(self._locations)

    def follow(self, spec: WiringSpec) -> None:
        """``spec`` is in force: look for its servers named by identity, through its
        discovery servers (now, if that changed what to look for or where)."""
        self._wanted = frozenset(by_identity(spec).values())
        discovery = spec.discovery
        self._servers = tuple(discovery.servers) if discovery is not None else ()
        if discovery is not None:
            self._timeout = parse_duration(discovery.timeout)
            self._interval = parse_duration(discovery.interval)
        if self._wanted and (self._wanted, self._servers) != self._asked_for:
            self._last_ask = float("-inf")  # a new question is asked at once
            self._soon.set()

    def ask_soon(self) -> None:
        """Ask again soon (paced by ``min_gap``): a server found through discovery was
        lost, or a resync was asked for."""
        if self._wanted:
            self._soon.set()

    def stop(self) -> None:
        """End ``run``."""
        self._stop.set()
        self._soon.set()

    async def run(self) -> None:
        """Ask when told to, and every ``discovery.interval``, until ``stop``."""
        while not self._stop.is_set():
            try:
                async with asyncio.timeout(self._interval if self._wanted else None):
                    await self._soon.wait()
            except TimeoutError:
                pass
            if self._stop.is_set():
                return
            wait = self._last_ask + self.min_gap - self.clock()
            if wait > 0:
                try:
                    async with asyncio.timeout(wait):
                        await self._stop.wait()
                    return
                except TimeoutError:
                    pass
            self._soon.clear()
            if self._wanted and self._servers:
                await self.ask_now()

    async def ask_now(self) -> Asked:
        """Ask every discovery server once, now; tell ``on_change`` what changed."""
        wanted, servers = self._wanted, self._servers
        self._last_ask = self.clock()
        answers = await self.ask(servers, request_timeout=self._timeout, wanted=wanted)
        before = self._locations if self._asked_for is not None else {}
        after = locate(wanted, answers, previous=self._locations)
        first = self._asked_for != (wanted, servers)
        upness = [a.error is None for a in self.answers]
        self._locations, self.answers = after, tuple(answers)
        self._asked_for = (wanted, servers)
        asked = Asked(before=before, after=after, answers=answers)
        if first or after != before or upness != [a.error is None for a in answers]:
            self.on_change(asked)
        return asked
