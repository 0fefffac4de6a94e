"""Saying what the daemon does: each pass and spec change as events, metrics and status.

The loop calls one method per happening; this module decides what that means for the
event log (named events, only on change), the metrics (counters now, current-state
gauges as a snapshot for the next scrape) and the status book (conditions).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from urllib.parse import urlsplit

from wired.controller.locator import Asked
from wired.controller.reconciler import PassReport, Step
from wired.controller.status import StatusBook
from wired.model.actual import Remote
from wired.model.desired import Desired, Ref
from wired.model.plan import DriftKind, Plan, capacity
from wired.model.verdict import judge
from wired.observability.events import EventLog
from wired.observability.metrics import Metrics, StateSnapshot
from wired.spec import LoadedSpec, SpecRejected
from wired.spec.placement import Placement


class Reporter:
    """Events, metrics and status of one daemon."""

    def __init__(
        self,
        *,
        metrics: Metrics,
        events: EventLog,
        status: StatusBook,
        wall: Callable[[], float] = time.time,
    ) -> None:
        self.metrics = metrics
        self.events = events
        self.status = status
        self.wall = wall
        self._drift_keys: set[str] = set()
        self._unresolved_keys: set[str] = set()
        self._desired: Desired | None = None
        """The spec in force: its server names name the far end of a call in events."""

    # ------------------------------------------------------------------ spec

    def spec_loaded(self, loaded: LoadedSpec, desired: Desired, *, generation: int) -> None:
        """A new valid spec is in force."""
        self.metrics.spec_generation.set(generation)
        self.metrics.spec_rejected.set(0)
        self.metrics.set_spec_name(loaded.spec.metadata.name)
        self.metrics.spec_loaded_timestamp.set(self.wall())
        self.metrics.set_servers(sorted(desired.endpoints))
        self.metrics.set_suspended(sorted(desired.endpoints), desired.suspended_servers)
        self.status.generation = generation
        self.status.spec_error = None
        self._desired = desired
        self.events.emit(
            "spec.loaded",
            key="spec",
            generation=generation,
            source=loaded.source,
            digest=loaded.digest[:12],
            servers=len(desired.endpoints),
            wires=len(desired.wires),
        )

    def spec_unchanged(self) -> None:
        """The file was touched but says the same: a former rejection is over."""
        self.metrics.spec_rejected.set(0)
        self.status.spec_error = None
        self.events.forget("spec-rejected")

    def spec_rejected(self, rejection: SpecRejected, *, generation: int) -> None:
        """The file does not validate: keep the last good spec."""
        self.metrics.spec_rejections.inc()
        self.metrics.spec_rejected.set(1)
        errors = [str(error) for error in rejection.errors]
        self.status.spec_error = "; ".join(errors)
        self.events.emit(
            "spec.rejected",
            key="spec-rejected",
            source=rejection.source,
            errors=errors,
            kept_generation=generation,
        )

    # ------------------------------------------------------------------ discovery servers

    def located(self, asked: Asked) -> None:
        """The discovery servers were asked: which answered (a metric, an event on change)."""
        for answer in asked.answers:
            self.metrics.discovery_server_up.labels(answer.source).set(answer.error is None)
            if answer.error is None:
                self.events.emit(
                    "discovery.available", key=f"lds:{answer.source}", url=answer.source
                )
            else:
                self.events.emit(
                    "discovery.unavailable",
                    key=f"lds:{answer.source}",
                    url=answer.source,
                    error=answer.error,
                )

    def placed(self, placement: Placement) -> None:
        """Where the servers named by identity are placed now (an event when one moves)."""
        for name, location in placement.located.items():
            self.metrics.server_located.labels(name).set(1)
            self.events.emit(
                "server.located",
                key=f"located:{name}",
                server=name,
                application_uri=placement.spec.servers[name].application_uri,
                endpoint=location.endpoint,
                by=list(location.sources),
                stale=location.stale or None,
            )
        for name, cause in placement.unplaced.items():
            self.metrics.server_located.labels(name).set(0)
            self.events.emit(
                "server.unlocated",
                key=f"located:{name}",
                server=name,
                application_uri=placement.spec.servers[name].application_uri,
                cause=cause,
            )
        for name in placement.pending:
            self.metrics.server_located.labels(name).set(0)

    # ------------------------------------------------------------------ passes

    def pass_done(
        self,
        report: PassReport,
        desired: Desired,
        *,
        generation: int,
        trigger: str,
        working: int | None = None,
    ) -> None:
        """Fold one pass (or one view of the cell, ``working`` keys of work queued or
        worked on: the keyed daemon's) into events, metrics and status."""
        failed = report.failed
        if working is None:  # a pass of its own: count it as a reconcile
            result = "success" if not failed else ("partial" if report.applied else "error")
            self.metrics.reconciles.labels(result=result).inc()
            self.metrics.reconcile_duration.observe(report.duration)
            self.metrics.discovery_duration.observe(report.discovery_duration)
            for server, requests in report.scanned.items():
                self.scanned(server, requests)
            for batch in report.batches:
                self.metrics.queue_adds.inc()
                self.metrics.queue_duration.observe(batch.queued)
                self.metrics.work_duration.observe(batch.took)
        if not failed:
            self.metrics.last_success.set(self.wall())
        self._server_events(report, desired)
        verdict = judge(desired, report.actual, report.plan)
        self._unresolved_events(report)
        self.status.record(report, desired, now=self.wall(), verdict=verdict, working=working or 0)
        self.metrics.holds.set(self._queue_depth(report))
        self.metrics.observe_state(self._snapshot(report, desired))
        self.metrics.ready.set(1)

    def scanned(self, server: str, requests: int) -> None:
        """One server was browsed, with ``requests`` requests."""
        self.metrics.discovery_scans.labels(server).inc()
        self.metrics.discovery_requests.labels(server).inc(requests)

    # ------------------------------------------------------------------ the work queue

    def added(self) -> None:
        """A key was added to the work queue."""
        self.metrics.queue_adds.inc()

    def waited(self, seconds: float) -> None:
        """A key waited this long for a worker."""
        self.metrics.queue_duration.observe(seconds)

    def worked(self, seconds: float) -> None:
        """A worker spent this long on a key."""
        self.metrics.work_duration.observe(seconds)

    def retried(self) -> None:
        """A key was put back to be retried after a backoff."""
        self.metrics.queue_retries.inc()

    def key_done(self, *, result: str, duration: float, failed: bool) -> None:
        """One key was reconciled (``result``: success, partial or error)."""
        self.metrics.reconciles.labels(result=result).inc()
        self.metrics.reconcile_duration.observe(duration)
        if not failed:
            self.metrics.last_success.set(self.wall())

    def planned(
        self, reconcile_id: str, plan: Plan, *, within: frozenset[Ref] | None = None
    ) -> None:
        """A pass (or, ``within`` a component, a key) has planned: report drift as found
        and drift that is gone, before the calls that repair it."""
        keys = set()
        for drift in plan.drift:
            key = f"drift:{drift.ref}:{drift.kind}"
            keys.add(key)
            self.events.emit(
                "drift.detected",
                key=key,
                server=drift.ref.server,
                capability=drift.ref.capability,
                reconcile_id=reconcile_id,
                kind=str(drift.kind),
                message=drift.message,
            )
        before = self._drift_keys
        if within is not None:
            before = {k for k in before if Ref.parse(k.split(":", 2)[1]) in within}
        for gone in sorted(before - keys):
            _, ref_text, kind = gone.split(":", 2)
            ref = Ref.parse(ref_text)
            self.events.forget(gone)
            self.events.emit(
                "drift.resolved",
                key=f"resolved:{ref}:{kind}",
                server=ref.server,
                capability=ref.capability,
                reconcile_id=reconcile_id,
                kind=kind,
            )
            self.events.forget(f"resolved:{ref}:{kind}")
        self._drift_keys = (self._drift_keys - before) | keys

    def step(self, step: Step) -> None:
        """One call of a pass, as it happens: its metrics and its event."""
        if step.outcome is None:
            return
        outcome = step.outcome
        kind = "ok" if outcome.ok else ("permanent" if outcome.permanent else "retryable")
        self.metrics.wiring_calls.labels(method=outcome.method, result=kind).inc()
        self.metrics.wiring_call_duration.labels(method=outcome.method).observe(step.duration)
        target, remote = step.action.target, self._name_of(step.action.remote)
        key = f"call:{target}:{step.action.op}:{remote or '*'}"
        self.events.emit(
            "wire.applied" if outcome.ok else "wire.failed",
            key=key,
            server=target.server,
            capability=target.capability,
            reconcile_id=step.reconcile_id,
            op=str(step.action.op),
            remote=remote,
            action=step.action.describe(),
            status=outcome.status,
            reason=outcome.reason,
            message=outcome.message,
            permanent=outcome.permanent,
        )
        if outcome.ok:
            # A call that worked is a happening of its own: the next repair of the same wire
            # is logged again (repeated failures stay aggregated, see EventLog).
            self.events.forget(key)

    def _unresolved_events(self, report: PassReport) -> None:
        """A name of the spec that the cell does not resolve: once when it appears."""
        keys = set()
        for name in report.plan.unresolved:
            key = f"unresolved:{name.ref}"
            keys.add(key)
            self.events.emit(
                "spec.unresolved",
                key=key,
                server=name.ref.server,
                capability=name.ref.capability,
                reconcile_id=report.reconcile_id,
                origin=name.origin,
                suggestions=list(name.suggestions),
                message=name.message(),
            )
        for gone in sorted(self._unresolved_keys - keys):
            self.events.forget(gone)
            ref = Ref.parse(gone.removeprefix("unresolved:"))
            self.events.emit(
                "spec.resolved",
                key=gone,
                server=ref.server,
                capability=ref.capability,
                reconcile_id=report.reconcile_id,
            )
            self.events.forget(gone)
        self._unresolved_keys = keys

    def _server_events(self, report: PassReport, desired: Desired) -> None:
        reachable = {s.endpoint: s for s in report.cell.servers}
        for name, endpoint in sorted(desired.endpoints.items()):
            server = reachable.get(endpoint)
            up = bool(server and server.reachable)
            self.events.state(
                "server.up" if up else "server.down",
                f"server:{name}",
                "up" if up else "down",
                server=name,
                endpoint=endpoint,
                reason=(server.error if server and not up else None),
                reconcile_id=report.reconcile_id,
            )

    def _name_of(self, remote: Remote | None) -> str | None:
        """``server/CapabilityId`` of a call's far end: the spec's name of its server, else
        its host:port."""
        if remote is None:
            return None
        server = self._desired.server_of(remote.address[0]) if self._desired else None
        where = server or urlsplit(remote.endpoint).netloc or remote.endpoint
        return f"{where}/{remote.capability_id}"

    def _queue_depth(self, report: PassReport) -> int:
        return sum(1 for step in report.steps if step.hold is not None)

    def _snapshot(self, report: PassReport, desired: Desired) -> StateSnapshot:
        observed = report.actual
        up: dict[str, bool] = {}
        for server in report.cell.servers:  # indexed once: not a scan per server
            up[server.endpoint] = up.get(server.endpoint, False) or server.reachable
        drift_counts: dict[str, int] = {}
        for drift in report.plan.drift:
            drift_counts[str(drift.kind)] = drift_counts.get(str(drift.kind), 0) + 1
        kinds_by_ref: dict[Ref, set[DriftKind]] = {}
        for drift in report.plan.drift:
            kinds_by_ref.setdefault(drift.ref, set()).add(drift.kind)
        wanted = [w for w in desired.wires if not w.suspended]
        missing = sum(
            1 for w in wanted if DriftKind.MISSING_WIRE in kinds_by_ref.get(w.consumer, set())
        )
        wrong = sum(
            1
            for w in wanted
            if kinds_by_ref.get(w.consumer, set())
            & {DriftKind.WRONG_WIRE, DriftKind.DANGLING_ENDPOINT}
        )
        extra = drift_counts.get(str(DriftKind.EXTRA_WIRE), 0)
        actual_wires = sum(1 for w in wanted if not kinds_by_ref.get(w.consumer))
        providers = sorted(
            {w.provider for w in desired.wires}
            | {
                ref
                for ref, facts in observed.capabilities.items()
                if facts.provided and observed.consumers(ref)
            }
        )
        misidentified = {s.endpoint for s in report.cell.servers if s.misidentified}
        return StateSnapshot(
            servers_up={name: up.get(ep, False) for name, ep in desired.endpoints.items()},
            servers_misidentified={
                name: ep in misidentified for name, ep in desired.endpoints.items()
            },
            drift=drift_counts,
            wires={
                "desired": len(wanted),
                "actual": actual_wires,
                "missing": missing,
                "wrong": wrong,
                "extra": extra,
            },
            provider_consumers={str(p): len(observed.consumers(p)) for p in providers},
            provider_capacity={str(p): capacity(desired, observed, p) for p in providers},
        )

    def watch_unavailable(self, folder: str, reason: str) -> None:
        """The spec's folder cannot be watched: changes are seen by polling only."""
        self.events.emit("spec.watch_unavailable", key="spec-watch", folder=folder, reason=reason)

    def resynced(self) -> None:
        """A periodic resync was made."""
        self.metrics.resyncs.inc()

    def loop_lag(self, seconds: float) -> None:
        """The worst event-loop delay of the last window."""
        self.metrics.loop_lag.set(max(0.0, seconds))

    def pass_failed(self, exc: BaseException) -> None:
        """A pass raised: a bug or an unforeseen answer. Reported; the loop goes on."""
        self.metrics.reconciles.labels(result="error").inc()
        self.status.last_error = f"{type(exc).__name__}: {exc}"
        self.status.last_error_time = self.wall()
        self.events.emit("reconcile.failed", key="reconcile-failed", error=self.status.last_error)

    def stopping(self) -> None:
        """The daemon is shutting down."""
        self.events.emit("daemon.stopping", key="daemon")
