"""The run loop of ``wired run``: triggers, reconcile passes, spec reloads, shutdown.

Level-triggered: any trigger (spec changed, SIGHUP, a model-change event from a server,
the end of a backoff, the periodic resync with jitter) only sets one wake event, so a
burst of triggers costs one pass. A spec that does not validate, or a spec file that
vanished, is rejected with an event and a metric and the daemon goes on with the last
good one. Stopping is graceful: no new calls, the call in flight finishes or times out,
sessions are closed.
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

from wired.controller.reconciler import Effector, Observer, PassReport, Reconciler
from wired.controller.report import Reporter
from wired.model.desired import Desired
from wired.spec import LoadedSpec, SpecRejected, load_spec, parse_duration
from wired.spec.desired import desired_from_loaded


class Edges(Observer, Effector, Protocol):
    """What the daemon needs of the network."""

    def next_attempt(self) -> float | None:
        """When a server without a session is due for a reconnect (monotonic time)."""
        ...

    def invalidate(self) -> None:
        """Browse every server again on the next pass (the resync)."""
        ...

    async def close(self) -> None:
        """Close every session."""
        ...


class Notifier(Protocol):
    """sd_notify."""

    def notify(self, *states: str) -> None:
        """Send states such as READY=1."""
        ...

    def watchdog_interval(self) -> float | None:
        """How often to send WATCHDOG=1 (None: not asked)."""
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
    coalesce: float = 0.01
    """Pause after a wake before the pass, so that a burst of triggers is one pass."""
    resync_jitter: float = 0.1
    """Each resync interval varies by this fraction, so many daemons do not beat together."""
    lag_interval: float = 0.1
    """How often the event loop's lag is sampled (a sleep of this length, timed)."""
    lag_window: float = 10.0
    """The lag gauge shows the worst sample of this many seconds."""


class Daemon:
    """Holds the desired state and runs passes until told to stop."""

    def __init__(
        self,
        *,
        settings: DaemonSettings,
        edges: Edges,
        reconciler: Reconciler,
        reporter: Reporter,
        notifier: Notifier,
        clock: Callable[[], float] = time.monotonic,
        rng: random.Random | None = None,
    ) -> None:
        self.settings = settings
        self.edges = edges
        self.reconciler = reconciler
        self.reporter = reporter
        self.notifier = notifier
        self.clock = clock
        self.rng = rng or random.Random()
        self.loaded: LoadedSpec | None = None
        self.desired: Desired | None = None
        self.generation = 0
        self.passes = 0
        self.last_report: PassReport | None = None
        self.last_loop = clock()
        self._wake = asyncio.Event()
        self._stop = asyncio.Event()
        self._reload = asyncio.Event()
        self._changed = asyncio.Event()
        self._spec_stamp: Any = None
        self._ready_sent = False
        self.woken_by: str = "start"

    # ------------------------------------------------------------------ control

    def wake(self, why: str) -> None:
        """Ask for a pass as soon as possible (collapses with other requests)."""
        if not self._wake.is_set():
            self.woken_by = why
        self._wake.set()

    def request_reload(self) -> None:
        """SIGHUP: read the spec file now."""
        self._reload.set()

    def request_stop(self) -> None:
        """SIGTERM/SIGINT: finish the call in flight, close, return."""
        self._stop.set()
        self._wake.set()
        self._reload.set()

    @property
    def stopping(self) -> bool:
        """Whether a stop was requested."""
        return self._stop.is_set()

    def healthy(self, *, stale_after: float = 60.0) -> bool:
        """The loop is alive: it went round recently."""
        return self.clock() - self.last_loop < stale_after + self._resync_interval()

    def ready(self) -> bool:
        """A valid spec is held and a first discovery has been done."""
        return self.desired is not None and self.passes > 0

    # ------------------------------------------------------------------ running

    async def run(self) -> None:
        """Run until ``request_stop``; then close the sessions."""
        await self._read_spec()
        try:
            async with asyncio.TaskGroup() as group:
                group.create_task(self._watch_spec())
                group.create_task(self._watchdog())
                group.create_task(self._probe_lag())
                group.create_task(self._loop())
        finally:
            self.notifier.notify("STOPPING=1")
            self.reporter.stopping()
            await self.edges.close()

    async def _loop(self) -> None:
        next_resync = self.clock()
        while not self.stopping:
            self.last_loop = self.clock()
            # Wake for the resync, a backoff's end, a call token, or a server's reconnect:
            # each lost server has its own jittered time, so recovery is spread out.
            due = [self.reconciler.next_wakeup(), self.edges.next_attempt()]
            deadline = min([next_resync, *(t for t in due if t is not None)])
            timeout = max(0.0, deadline - self.clock())
            try:
                async with asyncio.timeout(timeout):
                    await self._wake.wait()
            except TimeoutError:
                self.woken_by = "resync" if self.clock() >= next_resync else "retry"
            if self._stop.is_set():
                return
            if self.woken_by == "resync":
                self.edges.invalidate()
            await asyncio.sleep(self.settings.coalesce)
            self._wake.clear()
            why = self.woken_by
            if await self._pass(why):
                next_resync = self.clock() + self._resync_interval() * (
                    1 + self.settings.resync_jitter * (2 * self.rng.random() - 1)
                )

    async def _pass(self, why: str) -> bool:
        """One reconcile pass; False when there is no valid spec to work on."""
        desired = self.desired
        if desired is None:
            return False
        try:
            report = await self.reconciler.reconcile(
                desired, generation=self.generation, dry_run=self.settings.dry_run
            )
        except Exception as exc:  # a bug in one pass must not end the daemon; it is reported
            self.reporter.pass_failed(exc)
            return True
        self.passes += 1
        self.last_report = report
        self.reporter.pass_done(report, desired, generation=self.generation, trigger=why)
        if report.applied:
            self.wake("confirm")  # see the calls' effect in the cell, and go on with the plan
        if not self._ready_sent:
            self._ready_sent = True
            self.notifier.notify("READY=1", "STATUS=first reconcile done")
        return True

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
        if self.loaded is not None and loaded.digest == self.loaded.digest:
            self.reporter.spec_unchanged()
            return
        self.loaded = loaded
        self.desired = desired_from_loaded(loaded)
        self.generation += 1
        self.reporter.spec_loaded(loaded, self.desired, generation=self.generation)
        self.wake("spec")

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
            now = self.clock()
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
