"""What ``wired run --ha-etcd`` adds to the daemon: the gate before each call, metrics, status.

``Coordinator`` owns the elector and hands the rest of the daemon three small things:

* ``gate()``: awaited by the reconciler before every Wiring call; a ``Hold`` (reason
  ``NotLeader``) when this member may not call now (``Elector.confirm``), else None;
* ``describe()``: the leadership for ``/status`` (this member, the leader, whether etcd answers);
* metrics on the daemon's registry (``HA_METRICS``, documented in docs/operations.md,
  "High availability"), and one event per change of leadership through ``on_change``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Gauge
from structlog.typing import FilteringBoundLogger

from wired.controller.retries import Hold
from wired.controller.status import Condition
from wired.ha.elector import Elector, HaSettings, Leadership
from wired.ha.etcd import EtcdClient, tls_context
from wired.ha.spec import SharedSpec

HA_METRICS = (
    "wired_leader",
    "wired_leader_changes_total",
    "wired_coordination_up",
    "wired_ha_fenced_calls_total",
    "wired_spec_in_sync",
)


class HaMetrics:
    """The metrics of coordination, on ``registry``."""

    def __init__(self, *, registry: CollectorRegistry) -> None:
        self.leader = Gauge(
            "wired_leader", "1 while this member leads (only the leader calls)", registry=registry
        )
        self.changes = Counter(
            "wired_leader_changes_total",
            "Changes of the leader this member saw (itself or another)",
            registry=registry,
        )
        self.coordination_up = Gauge(
            "wired_coordination_up", "1 while etcd answers this member", registry=registry
        )
        self.fenced = Counter(
            "wired_ha_fenced_calls_total",
            "Wiring calls not made because this member does not lead",
            ["reason"],
            registry=registry,
        )
        for reason in (
            "Standby",
            "EtcdUnreachable",
            "LeaseLost",
            "LeaseRunningOut",
            "Starting",
            "SpecNotShared",
        ):
            self.fenced.labels(reason=reason)
        self.spec_in_sync = Gauge(
            "wired_spec_in_sync",
            "1 while this member's spec file says what the cell's spec in etcd says",
            registry=registry,
        )


class Coordinator:
    """The elector of one daemon, with its gate, metrics and status."""

    def __init__(
        self,
        *,
        settings: HaSettings,
        spec: Callable[[], str],
        registry: CollectorRegistry,
        log: FilteringBoundLogger,
        on_change: Callable[[Leadership], None] = lambda leadership: None,
    ) -> None:
        self.metrics = HaMetrics(registry=registry)
        self.on_change = on_change
        """Told of each change of leadership."""
        self._leader: str | None = None
        self.condition = Condition(
            "Leader", "Unknown", "Starting", "not campaigned yet", time.time(), 0
        )
        # A request must end well within the half lease the leader may call for.
        tls = None
        if settings.tls:  # checked by the command line already: readable, matching
            tls = tls_context(
                ca_file=settings.ca_file, cert_file=settings.cert_file, key_file=settings.key_file
            )
        client = EtcdClient(settings.endpoints, timeout=max(0.2, settings.lease / 5), tls=tls)
        self.elector = Elector(
            client=client, settings=settings, spec=spec, log=log, on_change=self._changed
        )
        self.shared: SharedSpec | None = None
        """The cell's spec in etcd (``wired.ha.spec``): nothing is called before it is read."""
        self.spec_condition = Condition(
            "SpecInSync", "Unknown", "NotRead", "the cell's spec is not read yet", time.time(), 0
        )

    def _changed(self, leadership: Leadership) -> None:
        self.metrics.leader.set(1 if leadership.leading else 0)
        self.metrics.coordination_up.set(1 if leadership.coordination_up else 0)
        if leadership.leader != self._leader and leadership.leader is not None:
            self.metrics.changes.inc()
        if leadership.leader is not None or not leadership.coordination_up:
            self._leader = leadership.leader
        status = "True" if leadership.leading else "False"
        if (status, leadership.reason) != (self.condition.status, self.condition.reason):
            self.condition = Condition(
                "Leader", status, leadership.reason, _message(leadership), time.time(), 0
            )
        self.on_change(leadership)

    def fence(self) -> str | None:
        """The last look before a call's bytes leave (``Actuator.fence``): None while this
        member leads and its lease is surely alive by its own clock, else why not. Local,
        no I/O: ``gate`` asked etcd just before."""
        if self.elector.leads():
            return None
        self.metrics.fenced.labels(reason="LeaseRunningOut").inc()
        return "this member's lease may have run out since the gate (LeaseRunningOut)"

    async def gate(self) -> Hold | None:
        """Why this member may not call now (a ``Hold``), or None: it leads, etcd says so."""
        if self.shared is not None and not self.shared.ready():
            self.metrics.fenced.labels(reason="SpecNotShared").inc()
            return Hold("NotLeader", "the cell's spec in etcd is not read yet")
        reason = await self.elector.confirm()
        if reason is None:
            return None
        self.metrics.fenced.labels(reason=reason).inc()
        leader = self.elector.state.leader
        told = f"; {leader} leads" if leader and leader != self.elector.settings.member else ""
        return Hold("NotLeader", f"this member does not lead ({reason}{told})")

    def status(self, document: dict[str, Any]) -> dict[str, Any]:
        """``document`` (the daemon's ``/status``) with the Leader condition and the
        leadership (who leads, this member, whether etcd answers)."""
        ours = {"Leader", "SpecInSync"}
        conditions = [c for c in document.get("conditions", []) if c.get("type") not in ours]
        generation = document.get("observedGeneration", 0)
        added = [{**self.condition.as_json(), "observedGeneration": generation}]
        extra: dict[str, Any] = {}
        if self.shared is not None:
            self._spec_sync()
            added.append({**self.spec_condition.as_json(), "observedGeneration": generation})
            sync = self.shared.sync()
            extra["cellSpec"] = {
                "digest": sync.cell_digest,
                "generation": sync.cell_generation,
                "fileDigest": sync.file_digest,
                "inSync": sync.in_sync,
                "outOfSync": list(sync.out_of_sync),
            }
        return {
            **document,
            "conditions": [*conditions, *added],
            "leadership": self.describe(),
            **extra,
        }

    def share(self, shared: SharedSpec) -> None:
        """Follow the cell's spec in etcd: no call before it is read, SpecInSync said."""
        self.shared = shared
        shared.on_sync = self._spec_sync

    def _spec_sync(self) -> None:
        """The SpecInSync condition and gauge from the shared spec, now."""
        assert self.shared is not None
        sync = self.shared.sync()
        others = [m for m in sync.out_of_sync if m != self.elector.settings.member]
        if sync.cell_digest is None:
            status, reason, message = "Unknown", "NotRead", "the cell's spec is not read yet"
        elif sync.in_sync:
            status, reason = "True", "InSync"
            message = f"this member's file is the cell's spec (generation {sync.cell_generation})"
        else:
            status, reason = "False", "Refused" if sync.refused else "FileDiffers"
            message = sync.refused or (
                f"this member's file ({sync.file_digest[:12]}) differs from the cell's spec in "
                f"etcd ({sync.cell_digest[:12]}, generation {sync.cell_generation}); the cell "
                "follows etcd: edit the file (or Apply on the page) to propose it"
            )
        if others:
            message += f"; out of sync: {', '.join(others)}"
        self.metrics.spec_in_sync.set(1 if status == "True" else 0)
        if (status, reason, message) != (
            self.spec_condition.status,
            self.spec_condition.reason,
            self.spec_condition.message,
        ):
            since = (
                self.spec_condition.last_transition
                if status == self.spec_condition.status
                else time.time()
            )
            self.spec_condition = Condition("SpecInSync", status, reason, message, since, 0)

    def describe(self) -> dict[str, object]:
        """The leadership as ``/status`` shows it."""
        state = self.elector.state
        return {
            "member": self.elector.settings.member,
            "leading": state.leading,
            "leader": state.leader,
            "standby": [m for m in self.elector.members if m != state.leader],
            "coordinationUp": state.coordination_up,
            "reason": state.reason,
            "lease": self.elector.ttl,
            "endpoints": list(self.elector.settings.endpoints),
        }

    async def run(self) -> None:
        """Campaign and renew until ``stop``."""
        try:
            await self.elector.run()
        finally:
            await self.elector.client.close()

    def stop(self) -> None:
        """Resign and end ``run``."""
        self.elector.stop()


def _message(leadership: Leadership) -> str:
    """The Leader condition's message, for people."""
    if leadership.leading:
        return "this member leads: it alone calls Wiring endpoints"
    if not leadership.coordination_up:
        return "etcd does not answer: no member calls until it does (the cell keeps its wires)"
    if leadership.leader:
        return f"standby: {leadership.leader} leads; this member observes and calls nothing"
    return f"not leading ({leadership.reason}); campaigning"
