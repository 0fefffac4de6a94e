"""Saying what the daemon does: each pass and spec change as events, metrics and status.

The loop calls one method per happening; this module decides what that means for the
event log (named events, only on change), the metrics (counters now, current-state
gauges as a snapshot for the next scrape) and the status book (conditions).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from urllib.parse import urlsplit

from wired.controller.locator import Asked
from wired.controller.reconciler import PassReport, Step
from wired.controller.status import StatusBook
from wired.model.actual import Actual, Remote
from wired.model.cell import Cell, Server
from wired.model.desired import Desired, Ref
from wired.model.plan import DriftKind, Plan, capacity
from wired.model.verdict import Verdict, judge
from wired.observability.events import EventLog
from wired.observability.metrics import Metrics, StateSnapshot
from wired.spec import LoadedSpec, SpecRejected
from wired.spec.placement import Placement


@dataclass(frozen=True, slots=True)
class JudgedReport(PassReport):
    """A view of the cell whose verdict is made already (the status publisher folds it
    from its components' verdicts): ``pass_done`` takes it instead of judging the cell."""

    verdict: Verdict | None = None
    changed: frozenset[Ref] | None = None
    """The capabilities whose share of the view may differ from that of the view made of
    ``since`` (those of the components made again); None: any."""
    since: Actual | None = None
    """The wiring of the view that ``changed`` is counted from."""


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
        self._state = _StateMemo()
        self._servers_seen: tuple[Desired, Cell] | None = None
        """The spec and the cell whose servers' events were last said."""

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
                self.scanned(server, requests, cause="pass")
            for batch in report.batches:
                self.metrics.queue_adds.inc()
                self.metrics.queue_duration.observe(batch.queued)
                self.metrics.work_duration.observe(batch.took)
        if not failed:
            self.metrics.last_success.set(self.wall())
        self._server_events(report, desired)
        verdict = (
            report.verdict
            if isinstance(report, JudgedReport) and report.verdict is not None
            else judge(desired, report.actual, report.plan)
        )
        self._unresolved_events(report)
        judged = report if isinstance(report, JudgedReport) else None
        self.status.record(
            report,
            desired,
            now=self.wall(),
            verdict=verdict,
            working=working or 0,
            changed=judged.changed if judged is not None else None,
            since=judged.since if judged is not None else None,
        )
        self.metrics.holds.set(self._queue_depth(report))
        self.metrics.observe_state(self._snapshot(report, desired))
        self.metrics.ready.set(1)

    def server_changed(self, name: str, server: Server, desired: Desired | None) -> None:
        """The cache took ``server`` as ``name``'s new state: server.up or server.down now.

        Said as it happens, not at the next view: views are a debounce apart (up to a
        second), and a server that comes up and goes down again in between (one the first
        view said was not connected yet, wired, and lost) would otherwise never be said up,
        nor then down again. The views still say the servers not seen yet and a new spec's.
        """
        endpoint = desired.endpoints.get(name) if desired is not None else None
        if endpoint is None:
            return
        self._say_server(name, endpoint, server if server.endpoint == endpoint else None)

    def scanned(self, server: str, requests: int, *, cause: str) -> None:
        """One server was browsed, with ``requests`` requests, for ``cause`` (one of
        ``SCAN_CAUSES``; ``pass`` for a whole-cell pass of its own, the one-pass
        reconciler's, which the daemon does not run)."""
        self.metrics.discovery_scans.labels(server, cause).inc()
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
        seen = self._servers_seen
        names = list(desired.endpoints.items())
        if seen is not None and seen[0] is desired and len(seen[1].servers) == len(names):
            # The same spec: only the servers whose state is another object can have changed.
            before = seen[1].servers
            if seen[1] is report.cell:
                return
            servers = report.cell.servers
            changed = {s.endpoint for i, s in enumerate(servers) if s is not before[i]}
        else:
            changed = None
        self._servers_seen = (desired, report.cell)
        reachable = {s.endpoint: s for s in report.cell.servers}
        for name, endpoint in sorted(names):
            server = reachable.get(endpoint)
            if changed is not None and (server is None or server.endpoint not in changed):
                continue
            self._say_server(name, endpoint, server, reconcile_id=report.reconcile_id)

    def _say_server(
        self, name: str, endpoint: str, server: Server | None, *, reconcile_id: str | None = None
    ) -> None:
        """server.up or server.down for ``name`` when that changed (``server``: its state at
        the spec's ``endpoint``; None: none seen there)."""
        up = bool(server and server.reachable)
        self.events.state(
            "server.up" if up else "server.down",
            f"server:{name}",
            "up" if up else "down",
            server=name,
            endpoint=endpoint,
            reason=(server.error if server and not up else None),
            reconcile_id=reconcile_id,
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
        cell = self._state.cell(report.cell, desired)
        drift_counts: dict[str, int] = {}
        for drift in report.plan.drift:
            drift_counts[str(drift.kind)] = drift_counts.get(str(drift.kind), 0) + 1
        kinds_by_ref: dict[Ref, set[DriftKind]] = {}
        for drift in report.plan.drift:
            kinds_by_ref.setdefault(drift.ref, set()).add(drift.kind)
        wanted = self._state.wanted(desired)  # consumer: its wires the spec does not suspend
        missing = sum(
            wanted.get(ref, 0)
            for ref, kinds in kinds_by_ref.items()
            if DriftKind.MISSING_WIRE in kinds
        )
        wrong = sum(
            wanted.get(ref, 0)
            for ref, kinds in kinds_by_ref.items()
            if kinds & {DriftKind.WRONG_WIRE, DriftKind.DANGLING_ENDPOINT}
        )
        extra = drift_counts.get(str(DriftKind.EXTRA_WIRE), 0)
        desired_wires = sum(wanted.values())
        actual_wires = desired_wires - sum(wanted.get(ref, 0) for ref in kinds_by_ref)
        changed = report.changed if isinstance(report, JudgedReport) else None
        since = report.since if isinstance(report, JudgedReport) else None
        consumers, capacities = self._state.providers(desired, observed, changed, since)
        return StateSnapshot(
            servers_up=cell[0],
            servers_misidentified=cell[1],
            drift=drift_counts,
            wires={
                "desired": desired_wires,
                "actual": actual_wires,
                "missing": missing,
                "wrong": wrong,
                "extra": extra,
            },
            provider_consumers=consumers,
            provider_capacity=capacities,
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


class _StateMemo:
    """What the state gauges keep from one view to the next: what the spec and the
    servers give (made again when they change) and each provider's consumers and
    capacity (made again for the capabilities of a view's ``changed``)."""

    def __init__(self) -> None:
        self._cell: tuple[Desired, Cell, dict[str, bool], dict[str, bool]] | None = None
        self._wanted: tuple[Desired, dict[Ref, int]] | None = None
        self._desired: Desired | None = None
        self._actual: Actual | None = None
        self._providers: dict[Ref, tuple[int, int | None]] = {}
        """Each provider the gauges name: its consumers now and its capacity."""
        self._named: set[Ref] = set()
        """The providers of the spec's wires."""
        self._output: tuple[dict[str, int], dict[str, int | None]] = ({}, {})

    def cell(self, cell: Cell, desired: Desired) -> tuple[dict[str, bool], dict[str, bool]]:
        """Whether each server of the spec is up, and misidentified."""
        kept = self._cell
        if kept is not None and kept[0] is desired and kept[1] is cell:
            return kept[2], kept[3]
        up: dict[str, bool] = {}
        for server in cell.servers:  # indexed once: not a scan per server
            up[server.endpoint] = up.get(server.endpoint, False) or server.reachable
        misidentified = {s.endpoint for s in cell.servers if s.misidentified}
        servers_up = {name: up.get(ep, False) for name, ep in desired.endpoints.items()}
        wrong = {name: ep in misidentified for name, ep in desired.endpoints.items()}
        self._cell = (desired, cell, servers_up, wrong)
        return servers_up, wrong

    def wanted(self, desired: Desired) -> dict[Ref, int]:
        """Each consumer of the spec's wires that are not suspended, with how many."""
        kept = self._wanted
        if kept is not None and kept[0] is desired:
            return kept[1]
        wanted: dict[Ref, int] = {}
        for wire in desired.wires:
            if not wire.suspended:
                wanted[wire.consumer] = wanted.get(wire.consumer, 0) + 1
        self._wanted = (desired, wanted)
        return wanted

    def providers(
        self,
        desired: Desired,
        actual: Actual,
        changed: frozenset[Ref] | None,
        since: Actual | None,
    ) -> tuple[dict[str, int], dict[str, int | None]]:
        """The consumers and capacity of every provider of the spec and every provider
        that has consumers, in the order of their names; made again only for ``changed``
        when the rest is the same as for ``since`` (whole components: a provider and its
        consumers are in one)."""
        found = self._providers
        whole = changed is None or desired is not self._desired or since is not self._actual
        changed = frozenset() if whole or changed is None else changed
        if whole:
            self._desired = desired
            self._named = {w.provider for w in desired.wires}
            found.clear()
            refs: Iterable[Ref] = actual.capabilities
            part = actual
            had: set[Ref] | None = None
        else:
            refs = changed
            part = actual.within(changed)  # a provider's consumers are in its component
            had = {ref for ref in changed if found.pop(ref, None) is not None}
        self._actual = actual
        named = self._named
        for ref in refs:
            facts = actual.capabilities.get(ref)
            if ref in named or (facts is not None and facts.provided):
                users = len(part.consumers(ref))
                if users or ref in named:
                    found[ref] = (users, capacity(desired, actual, ref))
        for ref in named if had is None else named & changed:
            if ref not in found:  # not in the cell: no consumers
                found[ref] = (len(part.consumers(ref)), capacity(desired, actual, ref))
        if had is None or had != {ref for ref in changed if ref in found}:
            order = tuple(sorted(found, key=lambda r: (r.server, r.capability)))
            self._output = (
                {str(p): found[p][0] for p in order},
                {str(p): found[p][1] for p in order},
            )
        else:
            consumers, capacities = self._output
            for ref in had:
                consumers[str(ref)], capacities[str(ref)] = found[ref]
        return self._output
