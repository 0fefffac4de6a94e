"""The daemon's view of each server, kept fresh in the background: the informer of the cell.

Every server lives on its own: its connection attempt and each of its scans are tasks of
their own, so a server that answers slowly, or never (a black hole that accepts TCP and
says nothing), costs its own time and never delays another server's scan or call. What a
scan found is handed to ``on_server`` as soon as it lands; the controller turns that into
keys of work.

A server is scanned again when it is dirty: it announced a model change (its event,
through the pool), its session was (re)made, a call of ours was made on it, or the resync
(``invalidate``) asks. A scan asked for while one runs is made once that one ends. When
every reason for a scan is an event that names the capabilities whose wires changed
(IM-38's Affected), only those wire lists are browsed and read again, spliced into the
server's last scan (``ServerBrowser.rescan``); anything else (an event that names nothing
or a node that is no capability, a new session, a call whose event did not come, the
resync, a namespace array that moved) scans the whole server. Each scan is reported with
the strongest of its causes (``SCAN_CAUSES``): an operator sees why a server is browsed.

The resync is the safety net for a change no event announced. A server that has shown it
announces its wiring changes (a model-change event came within ``PROOF_WINDOW`` of a call
of ours on it), and one that cannot be rewired at all (no actor of it has a Wiring
endpoint: what wired reads of it is its capabilities, which change with its program, and
a restart ends the session), is rescanned by it only every ``ANNOUNCER_RESYNC``-th time,
when no other scan saw it meanwhile; every other server at each resync. At plant scale the
resync is otherwise the daemon's whole idle cost: a thousand full browses every 30 s.
Connecting is bounded (``connect_limit`` at once), so a cold start of a thousand servers
makes steady progress instead of collapsing under its own handshakes.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Collection, Container, Iterable, Mapping
from dataclasses import dataclass

from asyncua import Client

from wired.model.cell import Server
from wired.model.interpret import interpret
from wired.model.plan import Action
from wired.model.scan import SCAN_CAUSES, ServerScan
from wired.opcua.actuator import Actuator, CallOutcome
from wired.opcua.browser import ServerBrowser
from wired.opcua.discovery import Discoverer
from wired.opcua.errors import describe
from wired.opcua.pool import SessionPool
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions


@dataclass(frozen=True, slots=True)
class Scanned:
    """What a server's new state cost: the requests of its scan, and why it was made."""

    requests: int
    cause: str
    """The strongest of ``SCAN_CAUSES`` among the reasons the scan was asked for."""


NOT_SCANNED = Scanned(requests=0, cause="")
"""Beside a server reported down without a scan (no session to scan it on)."""

OnServer = Callable[[str, Server, Scanned], None]
"""Told of each server's new state: its spec name, what it is, what its scan cost."""

CONNECT_LIMIT = 32
"""Connection attempts under way at once. A handshake costs the daemon a few milliseconds
of CPU (more with security); a thousand at once starve the event loop past every timeout."""
RESYNC_AT_ONCE = 4
"""Resync scans under way at once. The resync is the safety net, not a repair: it goes on
beside the scans that events and calls ask for, which never wait behind it."""
DEFAULT_TIMEOUT = 5.0
ANNOUNCER_RESYNC = 20
"""A server that announces its changes is rescanned by every this-many-th resync (10 min
at the default ``policy.resync`` of 30 s), unless another scan saw it in between."""
PROOF_WINDOW = 5.0
"""Seconds after a call of ours within which its model-change event proves the server
announces its changes."""
EVENT_GRACE = 0.5
"""Seconds a call of ours on a server that announces its changes waits for that
announcement before its server is scanned anyway (the scan follows the event, not both)."""


class Informer:
    """Sessions, scans and calls of the servers the spec lists; see the module."""

    def __init__(
        self,
        *,
        on_server: OnServer = lambda name, server, scanned: None,
        subscribe: bool = True,
        client_name: str = "wired",
        connect_limit: int = CONNECT_LIMIT,
        actuator: Actuator | None = None,
    ) -> None:
        self.on_server = on_server
        self._settings: dict[str, ConnectionSettings] = {}
        self._timeouts: dict[str, float] = {}
        self._endpoints: dict[str, str] = {}
        self._identities: dict[str, str] = {}
        self.pool = SessionPool(
            settings=lambda name: self._settings.get(name, ConnectionSettings()),
            timeout=lambda name: self._timeouts.get(name, DEFAULT_TIMEOUT),
            on_change=self.changed,
            subscribe=subscribe,
            client_name=client_name,
            on_event=self.announced,
        )
        self.announcers: set[str] = set()
        """Servers that have shown they announce their wiring changes (see the module)."""
        self.fixed: set[str] = set()
        """Servers that cannot be rewired (no Wiring endpoint), as last scanned."""
        self._called: dict[str, float] = {}
        """When a call of ours on each server last began (its event is awaited)."""
        self._round = 0
        """Resyncs asked for so far."""
        self._awaiting: dict[str, asyncio.TimerHandle] = {}
        """Announcers whose event for a call of ours is awaited: their scan when it is late."""
        self._seen_round: dict[str, int] = {}
        """The resync round in which each server's last scan landed."""
        self.discoverer = Discoverer()
        self.actuator = actuator or Actuator()
        self._connect_bound = asyncio.Semaphore(max(1, connect_limit))
        self._scan_bound = asyncio.Semaphore(max(1, self.discoverer.options.concurrency))
        self._dirty: set[str] = set()
        """Servers to scan now: an event, a call, a new session, a new spec."""
        self._whole: set[str] = set()
        """Dirty servers whose next scan must be whole (a reason other than a named change)."""
        self._affected: dict[str, set[str]] = {}
        """The nodes that model-change events named since each server's last scan began."""
        self._causes: dict[str, str] = {}
        """Why each dirty server is to be scanned (the strongest of ``SCAN_CAUSES`` so far)."""
        self.rescans = 0
        """Targeted rescans made (the wire lists an event named), beside the full scans."""
        self._resync: set[str] = set()
        """Servers to scan again for the resync, a few at a time, after the dirty ones."""
        self._connecting: set[str] = set()
        self._scanning: set[str] = set()
        self._calls: dict[str, int] = {}
        """Calls of ours made on each server: a scan that a call overlapped is stale."""
        self._wake = asyncio.Event()
        self._stop = asyncio.Event()

    # ------------------------------------------------------------------ following the spec

    def follow(
        self,
        endpoints: Mapping[str, str],
        *,
        settings: Mapping[str, ConnectionSettings],
        timeouts: Mapping[str, float],
        identities: Mapping[str, str] | None = None,
    ) -> None:
        """Govern these servers (spec name: endpoint), with their connection settings.

        A server whose endpoint or settings changed gets a new session; a server that is
        no longer listed loses its own. Each new or changed server is scanned afresh.
        ``identities``: the ApplicationUri a server must state (by spec name); one that
        states another is reported down with ``IdentityMismatch``, nothing of it used.
        """
        changed = {
            name
            for name in endpoints
            if self._endpoints.get(name) != endpoints[name]
            or self._settings.get(name) != settings.get(name)
            or self._timeouts.get(name) != timeouts.get(name)
            or self._identities.get(name) != (identities or {}).get(name)
        }
        self._identities = dict(identities or {})
        for name in changed & set(self._endpoints):
            self.pool.drop(name)
        self.announcers -= changed  # another server, or the same one otherwise reached
        self.fixed -= changed
        self._settings, self._timeouts = dict(settings), dict(timeouts)
        self._endpoints = dict(endpoints)
        self.pool.set_servers(self._endpoints)
        self._dirty &= set(self._endpoints)
        self._resync &= set(self._endpoints)
        self._dirty |= changed
        self._whole |= changed
        for name in changed:
            self._cause(name, "session")  # dropped above: scanned on its new session
        memory = self.discoverer.limits  # what kept sessions taught: theirs, whatever the spec
        self.discoverer = Discoverer(
            options=DiscoveryOptions(timeout=max(timeouts.values(), default=DEFAULT_TIMEOUT)),
            settings={endpoints[n]: s for n, s in settings.items() if n in endpoints},
            identities={endpoints[n]: u for n, u in self._identities.items() if n in endpoints},
        )
        self.discoverer.limits = memory
        self._wake.set()

    def changed(self, name: str, cause: str = "session") -> None:
        """Something of ``name`` may have changed (its session was lost, a call of ours
        ended: ``cause``): scan it again, whole."""
        if name in self._endpoints:
            self._cause(name, cause)
            self._dirty.add(name)
            self._whole.add(name)
            self._wake.set()

    def announced(self, name: str, affected: Collection[str] = ()) -> None:
        """``name`` sent a model-change event naming ``affected``: scan what it names (the
        whole server when it names nothing). One that follows a call of ours proves the
        server announces its changes."""
        called = self._called.pop(name, None)
        if called is not None and self.pool.clock() - called <= PROOF_WINDOW:
            self.announcers.add(name)
        late = self._awaiting.pop(name, None)
        if late is not None:
            late.cancel()  # this event scans it
        if name not in self._endpoints:
            return
        if affected:
            self._affected.setdefault(name, set()).update(affected)
        else:
            self._whole.add(name)
        self._cause(name, "event")
        self._dirty.add(name)
        self._wake.set()

    def _cause(self, name: str, cause: str) -> None:
        """Note ``cause`` among the reasons to scan ``name``; the strongest is kept."""
        held = self._causes.get(name)
        if held is None or SCAN_CAUSES.index(cause) < SCAN_CAUSES.index(held):
            self._causes[name] = cause

    def _await_event(self, name: str) -> None:
        """Scan ``name`` when its announcement of our call comes, or after ``EVENT_GRACE``."""
        late = self._awaiting.pop(name, None)
        if late is not None:
            late.cancel()

        def scan_anyway() -> None:
            self._awaiting.pop(name, None)
            self.changed(name, "call")

        self._awaiting[name] = asyncio.get_running_loop().call_later(EVENT_GRACE, scan_anyway)

    def invalidate(self, *, every: bool = False) -> None:
        """The periodic resync (the safety net): scan the servers again, a few at a time
        and after every scan an event or a call asks for; a server that announces its
        changes (or cannot be rewired) only every ``ANNOUNCER_RESYNC``-th time unless
        another scan saw it. ``every``: all of them (a resync asked for by people)."""
        self._round += 1
        relaxed = set() if every else self.announcers | self.fixed
        self._resync |= resync_due(self._endpoints, relaxed, self._seen_round, self._round)
        self._wake.set()

    def busy(self) -> int:
        """Connection attempts and scans under way."""
        return len(self._connecting) + len(self._scanning)

    # ------------------------------------------------------------------ running

    async def run(self) -> None:
        """Connect, scan and report, until ``stop``; then close every session."""
        try:
            async with asyncio.TaskGroup() as group:
                while not self._stop.is_set():
                    self._wake.clear()
                    for name in self.pool.due(busy=self._connecting):
                        self._connecting.add(name)
                        group.create_task(self._connect(name))
                    for name in sorted(self._dirty - self._scanning - self._connecting):
                        self._dirty.discard(name)
                        if name in self._resync:  # then the resync's scan, whole
                            self._resync.discard(name)
                            self._whole.add(name)
                            self._cause(name, "resync")
                        self._start_scan(group, name)
                    for name in sorted(self._resync - self._scanning - self._connecting):
                        if len(self._scanning) >= RESYNC_AT_ONCE:
                            break
                        self._resync.discard(name)
                        self._whole.add(name)
                        self._cause(name, "resync")
                        self._start_scan(group, name)
                    await self._sleep()
        finally:
            await self.pool.close()

    def _start_scan(self, group: asyncio.TaskGroup, name: str) -> None:
        affected = self._affected.pop(name, set())
        whole = name in self._whole or not affected
        self._whole.discard(name)
        cause = self._causes.pop(name, "session")
        client = self.pool.client(name)
        if client is None:
            self._report_down(name)
            return
        self._scanning.add(name)
        group.create_task(self._scan(name, client, None if whole else affected, cause))

    def stop(self) -> None:
        """End ``run``: no new connection or scan is started."""
        self._stop.set()
        self._wake.set()

    async def _sleep(self) -> None:
        """Until something asks for work, or the next server is due for a reconnect."""
        due = self.pool.next_attempt()
        timeout = None if due is None else max(0.0, due - self.pool.clock())
        try:
            async with asyncio.timeout(timeout):
                await self._wake.wait()
        except TimeoutError:
            pass

    async def _connect(self, name: str) -> None:
        try:
            async with self._connect_bound:
                connected = await self.pool.connect(name)
        finally:
            self._connecting.discard(name)
            self._wake.set()
        if connected:
            self._dirty.add(name)  # a new session: see what the server holds now, whole
            self._whole.add(name)
            self._cause(name, "session")
        elif name in self._endpoints:
            self._report_down(name)

    async def _scan(self, name: str, client: Client, affected: set[str] | None, cause: str) -> None:
        """Scan ``name`` (asked for by ``cause``): the wire lists ``affected`` names when it
        is given and they can be followed, else the whole server."""
        endpoint = self._endpoints.get(name, "")
        calls = self._calls.get(name, 0)
        scan: ServerScan | None = None
        try:
            async with self._scan_bound:
                if affected is not None:
                    scan = await self._rescan(endpoint, client, affected)
                if scan is None:
                    scan = await self.discoverer.scan(endpoint, client.uaclient)
                    affected = None
        finally:
            self._scanning.discard(name)
            self._wake.set()
        if self._endpoints.get(name) != endpoint:
            return  # the spec moved or dropped it meanwhile: this scan is of no one
        if self._calls.get(name, 0) != calls:
            # A call of ours was made while it browsed: it may show the server before the
            # call, and would undo what the controller assumes of it. The server is dirty
            # since that call: it is scanned again at once (what this scan was asked to
            # look at with it).
            if affected is not None:
                self._affected.setdefault(name, set()).update(affected)
            self._cause(name, cause)
            return
        server = interpret(scan).server
        if not server.reachable and self.pool.client(name) is client:
            self.pool.lost(name, server.error or "discovery failed")
        if server.reachable and affected is None:
            self._seen_round[name] = self._round  # a whole scan: as good as the resync's
            if any(actor.wiring is not None for actor in server.all_actors()):
                self.fixed.discard(name)
            else:
                self.fixed.add(name)
        self.on_server(name, server, Scanned(requests=scan.requests, cause=cause))

    async def _rescan(
        self, endpoint: str, client: Client, affected: Collection[str]
    ) -> ServerScan | None:
        """The last scan with the wire lists ``affected`` names read again; None when a
        whole scan is due instead. Bounded like a scan; a failure is the scan's error."""
        options = self.discoverer.options
        browser = ServerBrowser(client.uaclient, options=options, limits=self.discoverer.limits)
        try:
            async with asyncio.timeout(options.timeout):
                scan = await browser.rescan(endpoint, affected)
        except Exception as exc:  # the server's failure, as a whole scan would say it
            return ServerScan(endpoint=endpoint, error=describe(exc, timeout=options.timeout))
        if scan is not None:
            self.rescans += 1
        return scan

    def _report_down(self, name: str) -> None:
        endpoint = self._endpoints[name]
        reason = self.pool.error(name) or "not connected yet"
        self.on_server(name, Server(endpoint=endpoint, reachable=False, error=reason), NOT_SCANNED)

    # ------------------------------------------------------------------ calls

    async def execute(self, action: Action) -> CallOutcome:
        """Run ``action`` on its server's session; the server is scanned again afterwards."""
        name = action.target.server
        client = self.pool.client(name)
        method = self.actuator.method_name(action)
        if client is None:
            reason = self.pool.error(name) or "no session"
            return CallOutcome(False, method, "ServerUnreachable", reason)
        self._calls[name] = self._calls.get(name, 0) + 1
        self._called[name] = self.pool.clock()  # its event may come before its answer
        try:
            outcome = await self.actuator.execute(client, action)
        except BaseException:
            self._calls[name] = self._calls.get(name, 0) + 1
            self.changed(name, "call")
            raise
        self._calls[name] = self._calls.get(name, 0) + 1
        if outcome.ok and name in self.announcers and name in self._called:
            # Its model-change event is on its way: one scan when it comes, not two.
            self._await_event(name)
        else:
            self.changed(name, "call")  # (an event that came during the call scanned too early)
        if outcome.status in {"Timeout", "ConnectionLost"}:
            self.actuator.forget(client)
            self.pool.lost(name, outcome.message)
        return outcome


def resync_due(
    names: Iterable[str], announcers: Container[str], seen: Mapping[str, int], round_: int
) -> set[str]:
    """The servers resync ``round_`` scans again: every one that has not shown it announces
    its changes, and an announcer whose last scan landed ``ANNOUNCER_RESYNC`` or more rounds
    ago (``seen``: the round of each server's last scan)."""
    return {
        name
        for name in names
        if name not in announcers
        or round_ - seen.get(name, round_ - ANNOUNCER_RESYNC) >= ANNOUNCER_RESYNC
    }
