"""The daemon's Prometheus metrics: counters and timings it records, current state at scrape.

Names follow the Prometheus naming guide: one ``wired_`` prefix, base units, ``_total`` on
counters, bounded label sets, and every series that is known in advance exported at 0 from
the start, so a rate() or an alert has a series to work on before the first event.

Counters and histograms are updated by the controller as things happen. What is true *now*
(servers up, drift, wires, provider use) is not pushed gauge by gauge: the controller hands
over a whole :class:`StateSnapshot` after each discovery, and a custom collector turns the
latest one into gauges when Prometheus scrapes, so a scrape never sees half an update.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram
from prometheus_client.metrics_core import GaugeMetricFamily, Metric
from prometheus_client.registry import Collector

from wired.model.scan import SCAN_CAUSES

RECONCILE_RESULTS = ("success", "error", "partial")
WIRING_METHODS = ("SetWiring", "ClearWiring", "SET_WIRING")
WIRING_RESULTS = ("ok", "retryable", "permanent")
WIRE_STATES = ("desired", "actual", "missing", "wrong", "extra")

# From 1 ms (a local method call) to 30 s (a full discovery of a slow cell); beyond that the
# +Inf bucket says enough.
DURATION_BUCKETS = (0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30)


def _frozen(mapping: Mapping[str, object]) -> Mapping[str, object]:
    """A read-only copy, so a snapshot cannot change after the controller handed it over."""
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True, slots=True)
class StateSnapshot:
    """What the cell looks like now, as the metrics report it.

    Providers are named "server/CapabilityId"; a capacity of None means unlimited.
    """

    servers_up: Mapping[str, bool] = field(default_factory=dict)
    servers_misidentified: Mapping[str, bool] = field(default_factory=dict)
    """Servers whose endpoint answers as another server than the spec pins there."""
    drift: Mapping[str, int] = field(default_factory=dict)
    wires: Mapping[str, int] = field(default_factory=dict)
    provider_consumers: Mapping[str, int] = field(default_factory=dict)
    provider_capacity: Mapping[str, int | None] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in (
            "servers_up",
            "servers_misidentified",
            "drift",
            "wires",
            "provider_consumers",
            "provider_capacity",
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def only_servers(self, servers: Iterable[str]) -> StateSnapshot:
        """This snapshot without the servers (and their providers) not in ``servers``."""
        keep = frozenset(servers)

        def ours(provider: str) -> bool:
            return provider.split("/", 1)[0] in keep

        return StateSnapshot(
            servers_up={s: up for s, up in self.servers_up.items() if s in keep},
            servers_misidentified={
                s: bad for s, bad in self.servers_misidentified.items() if s in keep
            },
            drift=self.drift,
            wires=self.wires,
            provider_consumers={p: n for p, n in self.provider_consumers.items() if ours(p)},
            provider_capacity={p: n for p, n in self.provider_capacity.items() if ours(p)},
        )


class _StateCollector(Collector):
    """Current-state gauges computed from the latest snapshot when the registry is scraped."""

    def __init__(self, *, servers: Iterable[str], drift_kinds: Iterable[str]) -> None:
        self.servers: tuple[str, ...] = tuple(servers)
        self.drift_kinds = tuple(drift_kinds)
        self.snapshot = StateSnapshot()

    def describe(self) -> list[Metric]:
        """The families this collector exports, without samples (for name clash checks)."""
        return list(self._families())

    def collect(self) -> Iterator[Metric]:
        """The families with one sample per known label value, from the latest snapshot."""
        snapshot = self.snapshot  # one read: a snapshot swapped mid-scrape is not mixed in
        families = self._families()
        server_up, misidentified, drift, wires, consumers, capacity = families
        for server in _union(self.servers, snapshot.servers_up):
            server_up.add_metric([server], 1.0 if snapshot.servers_up.get(server) else 0.0)
        for server in _union(self.servers, snapshot.servers_misidentified):
            bad = snapshot.servers_misidentified.get(server)
            misidentified.add_metric([server], 1.0 if bad else 0.0)
        for kind in _union(self.drift_kinds, snapshot.drift):
            drift.add_metric([kind], snapshot.drift.get(kind, 0))
        for state in _union(WIRE_STATES, snapshot.wires):
            wires.add_metric([state], snapshot.wires.get(state, 0))
        for provider in sorted(snapshot.provider_consumers):
            consumers.add_metric([provider], snapshot.provider_consumers[provider])
        for provider in sorted(snapshot.provider_capacity):
            limit = snapshot.provider_capacity[provider]
            if limit is not None:  # unlimited: no series rather than +Inf or a sentinel
                capacity.add_metric([provider], limit)
        yield from families

    @staticmethod
    def _families() -> tuple[GaugeMetricFamily, ...]:
        """Empty families with their names, help texts and label names."""
        return (
            GaugeMetricFamily(
                "wired_server_up",
                "Whether the OPC UA server answers (1) or not (0).",
                labels=["server"],
            ),
            GaugeMetricFamily(
                "wired_server_identity_mismatch",
                "Whether the server at the spec's endpoint says it is another server than the"
                " applicationUri the spec pins (1): nothing of it is called.",
                labels=["server"],
            ),
            GaugeMetricFamily(
                "wired_drift", "Findings of the last diff, by kind.", labels=["kind"]
            ),
            GaugeMetricFamily(
                "wired_wires",
                "Wires by state: desired, actual, and missing, wrong or extra ones.",
                labels=["state"],
            ),
            GaugeMetricFamily(
                "wired_provider_consumers",
                "Consumers currently wired to a provider (server/CapabilityId).",
                labels=["provider"],
            ),
            GaugeMetricFamily(
                "wired_provider_capacity",
                "How many consumers a provider accepts; absent when unlimited.",
                labels=["provider"],
            ),
        )


def _union(known: Iterable[str], seen: Mapping[str, object]) -> list[str]:
    """The known label values and those the snapshot adds, sorted for a stable exposition."""
    return sorted({*known, *seen})


DISCOVERY_ONLY = frozenset({"wired_discovery_server_up", "wired_server_located"})
"""Families with series only where the spec finds servers through discovery servers
(``discovery:``): one per discovery server, one per server named by identity."""


class Metrics:
    """Every metric the daemon exports, registered on ``registry`` and initialised to 0."""

    def __init__(
        self,
        *,
        registry: CollectorRegistry,
        servers: Iterable[str] = (),
        drift_kinds: Iterable[str] = (),
        version: str = "0",
    ) -> None:
        self.reconciles = Counter(
            "wired_reconciles_total",
            "Reconciles of a key (one component of the cell), by result.",
            ["result"],
            registry=registry,
        )
        self.reconcile_duration = Histogram(
            "wired_reconcile_duration_seconds",
            "Time of one reconcile of a key (plan of its component, its calls).",
            buckets=DURATION_BUCKETS,
            registry=registry,
        )
        self.discovery_duration = Histogram(
            "wired_discovery_duration_seconds",
            "Time to discover the actual state of the cell (wired plan, wired apply).",
            buckets=DURATION_BUCKETS,
            registry=registry,
        )
        self.wiring_calls = Counter(
            "wired_wiring_calls_total",
            "OPC UA wiring method calls, by method and result.",
            ["method", "result"],
            registry=registry,
        )
        self.wiring_call_duration = Histogram(
            "wired_wiring_call_duration_seconds",
            "Time of one wiring method call, by method.",
            ["method"],
            buckets=DURATION_BUCKETS,
            registry=registry,
        )
        self.queue_depth = Gauge(
            "wired_workqueue_depth",
            "Keys waiting in the work queue for a worker.",
            registry=registry,
        )
        self.holds = Gauge(
            "wired_holds",
            "Calls of the cell's plan held now (backing off, failed permanently, no room,"
            " rate-limited, not leading).",
            registry=registry,
        )
        self.queue_delayed = Gauge(
            "wired_workqueue_delayed_keys",
            "Keys waiting for their backoff or hold to end before they are queued again.",
            registry=registry,
        )
        self.unfinished_work = Gauge(
            "wired_workqueue_unfinished_work_seconds",
            "Seconds of work in progress, summed over the keys being worked on.",
            registry=registry,
        )
        self.queue_adds = Counter(
            "wired_workqueue_adds_total",
            "Keys added to the work queue (an add of a key already waiting counts too).",
            registry=registry,
        )
        self.queue_duration = Histogram(
            "wired_workqueue_queue_duration_seconds",
            "Time a key waited in the work queue before a worker took it.",
            buckets=DURATION_BUCKETS,
            registry=registry,
        )
        self.work_duration = Histogram(
            "wired_workqueue_work_duration_seconds",
            "Time a worker spent on one key.",
            buckets=DURATION_BUCKETS,
            registry=registry,
        )
        self.longest_running = Gauge(
            "wired_workqueue_longest_running_processor_seconds",
            "Seconds the longest-running key has been worked on (0 when idle).",
            registry=registry,
        )
        self.discovery_scans = Counter(
            "wired_discovery_scans_total",
            "Servers browsed, by server and cause: session, call, event or resync (a repair"
            " browses the changed server only).",
            ["server", "cause"],
            registry=registry,
        )
        self.discovery_requests = Counter(
            "wired_discovery_requests_total",
            "OPC UA Browse, BrowseNext and Read requests of discovery, by server.",
            ["server"],
            registry=registry,
        )
        self.loop_lag = Gauge(
            "wired_event_loop_lag_seconds",
            "The largest delay of the event loop over the last 10 s (a blocking step shows here).",
            registry=registry,
        )
        self.queue_retries = Counter(
            "wired_workqueue_retries_total",
            "Keys put back on the work queue after a failure, to be retried after a backoff.",
            registry=registry,
        )
        self.resyncs = Counter(
            "wired_resyncs_total",
            "Periodic resyncs (policy.resync): every key queued again, servers rescanned.",
            registry=registry,
        )
        self.spec_generation = Gauge(
            "wired_spec_generation", "Generation of the spec in force.", registry=registry
        )
        self.spec_rejections = Counter(
            "wired_spec_rejections_total",
            "Spec files that failed to load; the previous spec stays in force.",
            registry=registry,
        )
        self.spec_rejected = Gauge(
            "wired_spec_rejected",
            "1 while the spec file on disk does not load (the last good spec stays in force).",
            registry=registry,
        )
        self.spec_loaded_timestamp = Gauge(
            "wired_spec_last_loaded_timestamp_seconds",
            "Unix time the spec in force was loaded.",
            registry=registry,
        )
        self.last_success = Gauge(
            "wired_last_successful_reconcile_timestamp_seconds",
            "Unix time of the last reconcile pass that succeeded; 0 before the first.",
            registry=registry,
        )
        self.server_suspended = Gauge(
            "wired_server_suspended",
            "1 for a server the spec suspends (left alone on purpose), else 0.",
            ["server"],
            registry=registry,
        )
        self.discovery_server_up = Gauge(
            "wired_discovery_server_up",
            "Whether the OPC UA discovery server (LDS) answered its last FindServers (1) or"
            " not (0); only discovery servers the spec lists.",
            ["url"],
            registry=registry,
        )
        self.server_located = Gauge(
            "wired_server_located",
            "For a server the spec names by applicationUri only: 1 while the discovery"
            " servers place it at one endpoint, 0 while they place it nowhere.",
            ["server"],
            registry=registry,
        )
        self.ready = Gauge(
            "wired_ready", "Whether the daemon is ready (1) or not (0).", registry=registry
        )
        self.spec_info = Gauge(
            "wired_spec_info",
            "Always 1; the name in the spec's metadata of the spec in force is in the label.",
            ["name"],
            registry=registry,
        )
        self.build_info = Gauge(
            "wired_build_info",
            "Always 1; the version is in the label.",
            ["version"],
            registry=registry,
        )
        for result in RECONCILE_RESULTS:
            self.reconciles.labels(result)
        for method in WIRING_METHODS:
            self.wiring_call_duration.labels(method)
            for result in WIRING_RESULTS:
                self.wiring_calls.labels(method, result)
        self.build_info.labels(version).set(1)
        self._state = _StateCollector(servers=servers, drift_kinds=drift_kinds)
        registry.register(self._state)

    def set_spec_name(self, name: str) -> None:
        """Export ``wired_spec_info{name}`` for the spec now in force (one series)."""
        self.spec_info.clear()
        self.spec_info.labels(name).set(1)

    def observe_state(self, snapshot: StateSnapshot) -> None:
        """Make ``snapshot`` what the current-state gauges report from the next scrape on."""
        self._state.snapshot = snapshot

    def set_suspended(self, servers: Iterable[str], suspended: Iterable[str]) -> None:
        """Which of the spec's servers are suspended (replaces the previous spec's)."""
        held = set(suspended)
        self.server_suspended.clear()
        for name in servers:
            self.server_suspended.labels(name).set(1 if name in held else 0)

    def set_servers(self, names: Iterable[str]) -> None:
        """Replace the known servers (on a spec reload); servers no longer named disappear."""
        servers = tuple(names)
        for name in servers:  # known series start at 0
            for cause in SCAN_CAUSES:
                self.discovery_scans.labels(name, cause)
            self.discovery_requests.labels(name)
        self._state.servers = servers
        self._state.snapshot = self._state.snapshot.only_servers(servers)
