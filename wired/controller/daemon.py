"""The run loop of ``wired run``: the spec, the informer, the keyed workers, the view, shutdown.

The daemon holds the desired state (the spec file, watched) and runs its parts side by
side: the informer keeps each server's state fresh on its own (``wired.opcua.informer``),
the controller turns changes into keys and reconciles them (``wired.controller.workers``),
and the publisher makes the whole-cell view beside the work
(``wired.controller.publisher``). A spec that does not validate, or a spec file that
vanished, is rejected with an event and a metric and the daemon goes on with the last good
one. The periodic resync (jittered) rescans every server and queues every key. Stopping is
graceful: no new key is taken, the calls in flight finish or time out, then the sessions
are closed.
"""

from __future__ import annotations

import asyncio
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import watchfiles

from wired.controller.locator import Asked, Locator
from wired.controller.publisher import StatusPublisher
from wired.controller.reconciler import Memory, PassReport
from wired.controller.report import Reporter
from wired.controller.workers import Controller
from wired.model.cell import Server
from wired.model.desired import Desired
from wired.spec import LoadedSpec, SpecRejected, load_spec, parse_duration
from wired.spec.desired import desired_from_spec
from wired.spec.placement import Placement, place

KEYS_RESYNC = 20
"""The periodic resync queues every key only every this-many-th time (10 min at the
default 30 s): the keys of servers it rescans are queued by their scans, and a key held
back puts itself back when its hold ends; queueing every key is the net under that."""


class Informer(Protocol):
    """What the daemon needs of the network side: scans kept fresh, run until stopped."""

    def invalidate(self, *, every: bool = False) -> None:
        """Scan the servers again (the resync); ``every``: all of them, trusted or not."""
        ...

    async def run(self) -> None:
        """Connect and scan until ``stop``; then close every session."""
        ...

    def stop(self) -> None:
        """End ``run``."""
        ...


class Notifier(Protocol):
    """sd_notify."""

    def notify(self, *states: str) -> None:
        """Send states such as READY=1."""
        ...

    def watchdog_interval(self) -> float | None:
        """How often to send WATCHDOG=1 (None: not asked)."""
        ...


class SpecShare(Protocol):
    """The cell's spec, shared by the members of an active/standby set (``wired.ha.spec``):
    the daemon follows it, and proposes its file's spec when the file is edited."""

    async def file_read(self, loaded: LoadedSpec, raw: bytes, *, edited: bool) -> None:
        """The file now says ``loaded``; ``edited``: it changed since the last read."""
        ...

    async def refresh(self) -> object:
        """Read the cell's spec again (and retry a proposal that waits)."""
        ...

    def current(self) -> tuple[LoadedSpec, int] | None:
        """The cell's spec as last read, with its generation (None: not read yet)."""
        ...


@dataclass(frozen=True, slots=True)
class DaemonSettings:
    """How the loop behaves. Times are in seconds."""

    spec_path: Path
    dry_run: bool = False
    spec_poll_interval: float = 0.5
    """How often the spec file's stat is looked at, besides inotify (the fallback)."""
    debounce: float = 0.2
    """Wait after a polled change of the file before reading it: editors write in steps
    (an inotify change is debounced by watchfiles, 50 ms)."""
    resync_jitter: float = 0.1
    """Each resync interval varies by this fraction, so many daemons do not beat together."""
    lag_interval: float = 0.1
    """How often the event loop's lag is sampled (a sleep of this length, timed)."""
    lag_window: float = 10.0
    """The lag gauge shows the worst sample of this many seconds."""
    share_interval: float = 1.0
    """How often the cell's shared spec is read again (with ``--ha-etcd``)."""


class Daemon:
    """Holds the desired state and runs the parts of the daemon until told to stop."""

    def __init__(
        self,
        *,
        settings: DaemonSettings,
        informer: Informer,
        controller: Controller,
        publisher: StatusPublisher,
        reporter: Reporter,
        notifier: Notifier,
        follow: Callable[[Placement], None] = lambda placement: None,
        memory: Memory | None = None,
        share: SpecShare | None = None,
        locator: Locator | None = None,
        clock: Callable[[], float] = time.monotonic,
        rng: random.Random | None = None,
    ) -> None:
        """``follow``: told of each spec taken into force, placed, before its keys are
        queued (the informer follows its servers and their connection settings); again
        when a server found by identity moves. ``share``: the cell's spec shared in etcd,
        followed instead of the file (None: the file is it). ``locator``: where the
        servers named by ``applicationUri`` only are (None: the spec names none)."""
        self.settings = settings
        self.informer = informer
        self.controller = controller
        self.publisher = publisher
        self.reporter = reporter
        self.notifier = notifier
        self.follow = follow
        self.memory = memory
        self.share = share
        self.locator = locator
        self.clock = clock
        self.rng = rng or random.Random()
        self.loaded: LoadedSpec | None = None
        self.desired: Desired | None = None
        self.placement: Placement | None = None
        """The spec in force with every server at an endpoint (``wired.spec.placement``)."""
        self.generation = 0
        self.last_loop = clock()
        self._stop = asyncio.Event()
        self._reload = asyncio.Event()
        self._changed = asyncio.Event()
        self._lead = asyncio.Event()
        self._resync_now = asyncio.Event()
        self._spec_stamp: Any = None
        self._file_digest: str | None = None
        """The digest of the file as last read (with a share: it may differ from the cell's)."""

    # ------------------------------------------------------------------ control

    def resync(self) -> None:
        """Rescan every server and queue every key now (as the periodic resync does)."""
        self._resync_now.set()

    def take_lead(self) -> None:
        """This member became the leader: take the memory the previous one saved, then
        look at every key."""
        self._lead.set()

    def request_reload(self) -> None:
        """SIGHUP: read the spec file now."""
        self._reload.set()

    def request_stop(self) -> None:
        """SIGTERM/SIGINT: take no new key, let the calls in flight end, close, return."""
        self._stop.set()
        self._reload.set()
        self._resync_now.set()
        self._lead.set()

    @property
    def stopping(self) -> bool:
        """Whether a stop was requested."""
        return self._stop.is_set()

    @property
    def last_report(self) -> PassReport | None:
        """The latest whole-cell view (the page and the status read it)."""
        view = self.publisher.last
        return view.report if view is not None else None

    def healthy(self, *, stale_after: float = 60.0) -> bool:
        """The loop is alive: its lag probe went round recently."""
        return self.clock() - self.last_loop < stale_after

    def ready(self) -> bool:
        """A valid spec is held and every server of it has been seen once (a first view)."""
        return self.desired is not None and self.publisher.views > 0

    # ------------------------------------------------------------------ running

    async def run(self) -> None:
        """Run until ``request_stop``; then close the sessions."""
        if self.memory is not None:
            self.controller.cache.recall(await self.memory.load())
        await self._read_spec()
        try:
            async with asyncio.TaskGroup() as group:
                group.create_task(self._watch_spec())
                group.create_task(self._watchdog())
                group.create_task(self._probe_lag())
                group.create_task(self._resync_loop())
                group.create_task(self._leadership())
                group.create_task(self._announce_ready())
                if self.share is not None:
                    group.create_task(self._follow_share())
                if self.locator is not None:
                    group.create_task(self.locator.run())
                group.create_task(self.publisher.run())
                informer = group.create_task(self.informer.run())
                workers = group.create_task(self.controller.run())
                await self._stop.wait()
                self.controller.stop()
                await asyncio.wait({workers})  # the calls in flight end or time out
                self.publisher.stop()
                if self.locator is not None:
                    self.locator.stop()
                self.informer.stop()
                await asyncio.wait({informer})
        finally:
            self.notifier.notify("STOPPING=1")
            self.reporter.stopping()

    async def _resync_loop(self) -> None:
        """Every ``policy.resync`` (jittered): rescan the servers the informer does not
        trust to announce their changes, and the others now and then; every
        ``KEYS_RESYNC``-th time, queue every key too (a scan queues its server's keys, so
        the keys of servers that changed are queued in any case). A resync asked for
        (``resync``) rescans every server and queues every key at once."""
        rounds = 0
        while not self.stopping:
            interval = self._resync_interval() * (
                1 + self.settings.resync_jitter * (2 * self.rng.random() - 1)
            )
            asked = False
            try:
                async with asyncio.timeout(interval):
                    await self._resync_now.wait()
                asked = True
            except TimeoutError:
                pass
            if self._stop.is_set():
                return
            self._resync_now.clear()
            rounds += 1
            self.informer.invalidate(every=asked)
            if asked and self.locator is not None:
                self.locator.ask_soon()  # where the machines found by identity are, too
            if asked or (rounds - 1) % KEYS_RESYNC == 0:
                self.controller.resync()
            self.reporter.resynced()

    async def _leadership(self) -> None:
        while not self.stopping:
            await self._lead.wait()
            self._lead.clear()
            if self._stop.is_set():
                return
            if self.share is not None:  # a new leader plans on the cell's spec, never its file's
                await self.share.refresh()
                self._follow_cell()
            saved = await self.memory.load() if self.memory is not None else None
            self.controller.recall(saved)

    async def _follow_share(self) -> None:
        """Read the cell's spec every ``share_interval``; take it when it changed."""
        assert self.share is not None
        while not self.stopping:
            try:
                async with asyncio.timeout(self.settings.share_interval):
                    await self._stop.wait()
            except TimeoutError:
                pass
            if self._stop.is_set():
                return
            await self.share.refresh()
            self._follow_cell()

    def _follow_cell(self) -> None:
        """Put the cell's shared spec in force if it is not already."""
        assert self.share is not None
        current = self.share.current()
        if current is None:
            return
        loaded, generation = current
        if self.loaded is not None and (loaded.digest, generation) == (
            self.loaded.digest,
            self.generation,
        ):
            return
        self._adopt(loaded, generation=generation)

    async def _announce_ready(self) -> None:
        while not self.stopping and not self.ready():
            try:
                async with asyncio.timeout(0.05):
                    await self._stop.wait()
            except TimeoutError:
                pass
        if not self.stopping:
            self.notifier.notify("READY=1", "STATUS=every server seen, keys at work")

    def _resync_interval(self) -> float:
        if self.loaded is None:
            return 30.0
        return parse_duration(self.loaded.spec.policy.resync)

    # ------------------------------------------------------------------ the spec file

    def _stamp(self) -> Any:
        try:
            info = self.settings.spec_path.stat()
        except OSError:
            return None
        return (info.st_mtime_ns, info.st_size, info.st_ino)

    async def _watch_spec(self) -> None:
        """Read the spec again when it changes: told by inotify, or seen by polling its stat.

        The folder is watched, not the file: editors replace files and a Kubernetes
        ConfigMap swaps a symlink, both of which a watch on the file itself would lose.
        Polling goes on as the fallback (a file system without inotify, a watch that died).
        """
        self._spec_stamp = self._stamp()
        async with asyncio.TaskGroup() as group:
            group.create_task(self._notify_on_change())
            await self._poll_spec()
            self._stop.set()

    async def _notify_on_change(self) -> None:
        folder = self.settings.spec_path.absolute().parent  # not resolved: a symlink swaps
        stop = asyncio.Event()

        async def stopped() -> None:
            await self._stop.wait()
            stop.set()

        async with asyncio.TaskGroup() as group:
            group.create_task(stopped())
            try:
                async for _ in watchfiles.awatch(
                    folder, stop_event=stop, debounce=50, step=20, recursive=False
                ):
                    self._changed.set()
            except Exception as exc:  # no inotify, or the watch died: polling carries on
                self.reporter.watch_unavailable(str(folder), f"{type(exc).__name__}: {exc}")
            stop.set()

    async def _poll_spec(self) -> None:
        while not self.stopping:
            try:
                async with asyncio.timeout(self.settings.spec_poll_interval):
                    await self._next_reason()
            except TimeoutError:
                pass
            if self._stop.is_set():
                return
            hup = self._reload.is_set()
            notified = self._changed.is_set()
            self._reload.clear()
            self._changed.clear()
            stamp = self._stamp()
            if not hup and stamp == self._spec_stamp:
                continue
            if not hup and not notified:
                await asyncio.sleep(self.settings.debounce)  # watchfiles debounced already
                stamp = self._stamp()
            self._spec_stamp = stamp
            if hup:
                self.notifier.notify("RELOADING=1", f"MONOTONIC_USEC={time.monotonic_ns() // 1000}")
            await self._read_spec()
            if hup:
                self.notifier.notify("READY=1")

    async def _next_reason(self) -> None:
        """Until SIGHUP, a stop, or a change in the spec's folder."""
        waits = [asyncio.ensure_future(e.wait()) for e in (self._reload, self._changed)]
        try:
            await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for wait in waits:
                wait.cancel()

    async def _read_spec(self) -> None:
        """Load the spec file; keep the last good one if it does not validate.

        Parsing runs in a worker thread: a spec of a megabyte takes seconds of pure-Python
        YAML, during which /healthz, /metrics and the watchdog must still answer.
        """
        try:
            loaded = await asyncio.to_thread(load_spec, self.settings.spec_path)
        except SpecRejected as rejection:
            self.reporter.spec_rejected(rejection, generation=self.generation)
            return
        if self.share is not None:
            edited = self._file_digest is not None and loaded.digest != self._file_digest
            if loaded.digest == self._file_digest:
                self.reporter.spec_unchanged()
                return
            self._file_digest = loaded.digest
            self.reporter.spec_unchanged()  # a former rejection of the file is over
            await self.share.file_read(loaded, loaded.raw, edited=edited)
            self._follow_cell()
            return
        if self.loaded is not None and loaded.digest == self.loaded.digest:
            self.reporter.spec_unchanged()
            return
        self._adopt(loaded, generation=self.generation + 1)

    def _adopt(self, loaded: LoadedSpec, *, generation: int) -> None:
        """Put ``loaded`` in force as ``generation``: its servers followed, its keys queued."""
        self.loaded = loaded
        self.generation = generation
        if self.locator is not None:
            self.locator.follow(loaded.spec)
        self._place(loaded=True)

    def relocated(self, asked: Asked) -> None:
        """The discovery servers place a server found by identity elsewhere (or nowhere):
        the spec in force is placed again, and the keys of what moved are queued."""
        self.reporter.located(asked)
        if self.loaded is not None:
            self._place(loaded=False)

    def _place(self, *, loaded: bool) -> None:
        """The spec in force, placed where its servers are now, becomes the desired state."""
        assert self.loaded is not None
        located = self.locator.locations if self.locator is not None else None
        placement = self.placement = place(self.loaded.spec, located)
        origins = [self.loaded.wire_origin(i) for i in range(len(self.loaded.spec.wires))]
        self.desired = desired_from_spec(placement.spec, origins=origins)
        if loaded:
            self.reporter.spec_loaded(self.loaded, self.desired, generation=self.generation)
        self.reporter.placed(placement)
        self.follow(placement)
        self.controller.set_desired(self.desired, generation=self.generation)
        for name, cause in placement.unplaced.items():  # down, saying why: nothing connects
            endpoint = self.desired.endpoints[name]
            unplaced = Server(endpoint=endpoint, name=name, reachable=False, error=cause)
            self.controller.server_changed(name, unplaced)

    async def _probe_lag(self) -> None:
        """Measure how late the event loop wakes a short sleep; report the worst of a window.

        A CPU-bound step on the loop (a big plan, a large spec) shows here before it starves
        /healthz or the watchdog.
        """
        interval, window = self.settings.lag_interval, self.settings.lag_window
        worst, since = 0.0, self.clock()
        while not self.stopping:
            before = self.clock()
            try:
                async with asyncio.timeout(interval):
                    await self._stop.wait()
            except TimeoutError:
                pass
            now = self.last_loop = self.clock()
            worst = max(worst, now - before - interval)
            if now - since >= window:
                self.reporter.loop_lag(worst)
                worst, since = 0.0, now

    async def _watchdog(self) -> None:
        interval = self.notifier.watchdog_interval()
        if interval is None:
            return
        while not self.stopping:
            if self.healthy():
                self.notifier.notify("WATCHDOG=1")
            try:
                async with asyncio.timeout(interval):
                    await self._stop.wait()
            except TimeoutError:
                pass
