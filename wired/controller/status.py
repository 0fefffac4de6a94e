"""The daemon's status, like a Kubernetes object's: conditions per wire and a summary Ready.

A condition has ``type``, ``status`` (True/False/Unknown), ``reason`` (CamelCase),
``message``, ``lastTransitionTime`` (which changes only when status or reason change)
and ``observedGeneration``. ``StatusBook`` keeps the previous conditions so transitions
are dated correctly; ``document()`` is what ``/status`` serves.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from wired.controller.reconciler import PassReport, Step
from wired.model.actual import Actual
from wired.model.cell import IDENTITY_MISMATCH, Cell, Server
from wired.model.desired import Desired, DesiredWire, Ref
from wired.model.plan import REPAIRABLE, DriftKind, name_of
from wired.model.verdict import Reason, Verdict, judge


@dataclass(frozen=True, slots=True)
class Condition:
    """One condition of one object."""

    type: str
    status: str
    reason: str
    message: str
    last_transition: float
    observed_generation: int

    def as_json(self) -> dict[str, object]:
        """The Kubernetes-style JSON form."""
        return {
            "type": self.type,
            "status": self.status,
            "reason": self.reason,
            "message": self.message,
            "lastTransitionTime": _iso(self.last_transition),
            "observedGeneration": self.observed_generation,
        }


# Reasons ranked: the most telling one wins when a wire has several.
_RANK = [
    DriftKind.SERVER_UNREACHABLE,
    DriftKind.SUSPENDED,
    DriftKind.TYPE_MISMATCH,
    DriftKind.WRONG_DIRECTION,
    DriftKind.CAPABILITY_MISSING,
    DriftKind.SPEC_UNRESOLVED,
    DriftKind.SPEC_EXCEEDS_CAPACITY,
    DriftKind.NOT_REWIRABLE,
    DriftKind.PROVIDER_OVERLOADED,
    DriftKind.DANGLING_ENDPOINT,
    DriftKind.WRONG_WIRE,
    DriftKind.MISSING_WIRE,
]


@dataclass(slots=True)
class StatusBook:
    """The latest status, and the memory needed to date its transitions."""

    name: str
    generation: int = 0
    conditions: dict[str, Condition] = field(default_factory=dict)
    wires: dict[Ref, dict[str, Condition]] = field(default_factory=dict)
    providers: dict[Ref, dict[str, object]] = field(default_factory=dict)
    """Per required capability: the provider the spec names and the ones it uses now."""
    servers: dict[str, dict[str, object]] = field(default_factory=dict)
    last_error: str | None = None
    last_error_time: float | None = None
    last_success_time: float | None = None
    spec_error: str | None = None
    _records: int = 0
    _cached: tuple[object, dict[str, Any]] | None = None
    _kept: _Kept | None = None
    """What the last record was made of, for the next to make again only what changed."""

    def set(
        self,
        target: dict[str, Condition],
        kind: str,
        status: str,
        reason: str,
        message: str,
        now: float,
    ) -> None:
        """Set a condition, keeping its transition time unless status or reason changed."""
        old = target.get(kind)
        since = old.last_transition if old and (old.status, old.reason) == (status, reason) else now
        target[kind] = Condition(kind, status, reason, message, since, self.generation)

    def record(
        self,
        report: PassReport,
        desired: Desired,
        *,
        now: float,
        verdict: Verdict | None = None,
        working: int = 0,
        changed: frozenset[Ref] | None = None,
        since: Actual | None = None,
    ) -> None:
        """Fold one view of the cell into the status (``verdict``: the plan's, else judged
        here; ``working``: keys queued or worked on, which keep ``Ready`` False;
        ``changed``: the capabilities whose part of the view may differ from that of the
        view of ``since``, when the last record was of it: only their rows, and those
        whose step changed, are made again)."""
        verdict = verdict or judge(desired, report.actual, report.plan)
        self._records += 1
        by_ref: dict[Ref, list[tuple[DriftKind, str]]] = {}
        for drift in report.plan.drift:
            by_ref.setdefault(drift.ref, []).append((drift.kind, drift.message))
        steps = {s.action.target: s for s in report.steps}
        applied = {s.action.target for s in report.applied}
        actual = report.after or report.actual
        kept = self._kept
        rows = _rows(kept, changed, since, desired, self.generation, steps, applied)
        if rows is None:  # every wire's condition, and every server's line, made again
            wires: Iterable[DesiredWire] = desired.wires
            present = {wire.consumer for wire in desired.wires}
            gone: Iterable[Ref] = set(self.wires) - present
        else:
            present = kept.present if kept is not None else set()
            wires = [
                w for ref in sorted(rows) for w in desired.wires_naming(ref) if w.consumer == ref
            ]
            gone = [ref for ref in sorted(rows) if ref in self.wires and ref not in present]
        for wire in wires:
            conditions = self.wires.setdefault(wire.consumer, {})
            status, reason, message = _wired(wire.consumer, by_ref, steps, applied)
            self.set(conditions, "Wired", status, reason, message, now)
            self.providers[wire.consumer] = {
                "desired": str(wire.provider),
                "actual": _uses(actual, wire.consumer),
            }
        for gone_ref in gone:
            # Taken out of the spec: shown while it is still wired (its capability exists
            # and uses a provider), gone once unwired: nothing of it is left to say.
            uses = _uses(actual, gone_ref) if gone_ref in report.actual.capabilities else []
            if not uses:
                del self.wires[gone_ref]
                self.providers.pop(gone_ref, None)
                continue
            message = f"not in the spec; still wired to {', '.join(uses)}" + (
                "" if desired.prune else " (prune is off: left alone)"
            )
            self.set(self.wires[gone_ref], "Wired", "False", "NotInSpec", message, now)
            self.providers[gone_ref] = {"desired": None, "actual": uses}
        if rows is None or kept is None or kept.cell is not report.cell:
            up = {s.endpoint: s for s in report.cell.servers}
            self.servers = {
                name: _server_status(endpoint, up.get(endpoint))
                for name, endpoint in desired.endpoints.items()
            }
        if rows is None or kept is None:
            pending_refs = {ref for ref in present if self.wires[ref]["Wired"].status != "True"}
        else:
            pending_refs = kept.pending - rows
            pending_refs |= {r for r in rows & present if self.wires[r]["Wired"].status != "True"}
        self._kept = _Kept(
            desired, self.generation, report.actual, report.cell, present, steps, pending_refs
        )
        failed = report.failed
        if failed:
            last = failed[-1]
            assert last.outcome is not None
            outcome = last.outcome
            self.last_error = (
                f"{last.action.target}: {outcome.method} {outcome.status} {outcome.message}".strip()
            )
            self.last_error_time = now
        ready = verdict.matches and not pending_refs and not working
        if not failed:
            self.last_success_time = now
        pending = len(pending_refs)
        misidentified = [s for s in report.cell.servers if s.misidentified]
        if misidentified:
            # Before any other reason: the cell may be wired to the wrong machines.
            self.set(
                self.conditions,
                "Ready",
                "False",
                IDENTITY_MISMATCH,
                "; ".join(
                    (s.error or "").removeprefix(f"{IDENTITY_MISMATCH}: ") for s in misidentified
                ),
                now,
            )
        elif not ready and verdict.reason not in {Reason.CONVERGED, Reason.CHANGES}:
            self.set(
                self.conditions,
                "Ready",
                "False",
                str(verdict.reason),
                verdict.summary(),
                now,
            )
        elif verdict.matches and not pending and working:
            self.set(
                self.conditions,
                "Ready",
                "False",
                "Reconciling",
                f"{working} key(s) of work queued or being worked on",
                now,
            )
        elif ready:
            self.set(
                self.conditions,
                "Ready",
                "True",
                "Converged",
                "every wire of the spec is in place",
                now,
            )
        else:
            self.set(
                self.conditions,
                "Ready",
                "False",
                "Drift",
                f"{pending} wire(s) not as the spec says",
                now,
            )
        unresolved = report.plan.unresolved
        if unresolved:
            self.set(
                self.conditions,
                "SpecResolved",
                "False",
                str(Reason.UNKNOWN_CAPABILITY),
                "; ".join(u.message() for u in unresolved),
                now,
            )
        else:
            self.set(
                self.conditions,
                "SpecResolved",
                "True",
                "Resolved",
                "every name of the spec is a capability of its server",
                now,
            )

    def document(self) -> dict[str, Any]:
        """The status as JSON (what ``/status`` and ``wired status`` show).

        Built once per change, not once per request: a page or a poller asking every few
        hundred milliseconds must not cost the daemon a walk over a thousand wires each time.
        """
        key = (
            self._records,
            self.generation,
            self.spec_error,
            self.last_error,
            self.last_success_time,
        )
        if self._cached is None or self._cached[0] != key:
            self._cached = (key, self._document())
        return self._cached[1]

    def _document(self) -> dict[str, Any]:
        return {
            "apiVersion": "wired/v1",
            "kind": "WiringStatus",
            "metadata": {"name": self.name},
            "observedGeneration": self.generation,
            "conditions": [c.as_json() for c in self.conditions.values()],
            "wires": [
                {
                    "required": str(ref),
                    "provider": self.providers.get(ref, {}).get("desired"),
                    "uses": self.providers.get(ref, {}).get("actual", []),
                    "conditions": [c.as_json() for c in conditions.values()],
                }
                for ref, conditions in sorted(self.wires.items())
            ],
            "servers": self.servers,
            "lastError": self.last_error,
            "lastErrorTime": _iso(self.last_error_time) if self.last_error_time else None,
            "lastSuccessTime": _iso(self.last_success_time) if self.last_success_time else None,
            "specError": self.spec_error,
        }


def _wired(
    ref: Ref,
    drift: Mapping[Ref, list[tuple[DriftKind, str]]],
    steps: Mapping[Ref, Step],
    applied: set[Ref],
) -> tuple[str, str, str]:
    """The Wired condition of one desired wire after a pass."""
    step = steps.get(ref)
    found = drift.get(ref, [])
    if not found:
        return "True", "Wired", "wired as the spec says"
    if ref in applied and all(kind in REPAIRABLE for kind, _ in found):
        return "Unknown", "Applying", "a wiring call succeeded; waiting to see it in the cell"
    if step is not None and step.hold is not None:
        return "False", step.hold.reason, step.hold.message
    if step is not None and step.outcome is not None and not step.outcome.ok:
        return (
            "False",
            step.outcome.reason,
            f"{step.outcome.method}: {step.outcome.message or step.outcome.status}",
        )
    kind, message = min(
        found, key=lambda item: _RANK.index(item[0]) if item[0] in _RANK else len(_RANK)
    )
    return "False", str(kind), message


def _uses(actual: Actual, consumer: Ref) -> list[str]:
    """The providers ``consumer`` lists now, as people name them."""
    return [name_of(actual, remote) for remote in actual.listed(consumer)]


def _iso(moment: float) -> str:
    return (
        datetime.fromtimestamp(moment, UTC)
        .isoformat(timespec="milliseconds")
        .replace("+00:00", "Z")
    )


def _server_status(endpoint: str, server: Server | None) -> dict[str, Any]:
    """One server's line of the status: where it is, whether it answers, and if not why."""
    line: dict[str, Any] = {"endpoint": endpoint, "up": bool(server and server.reachable)}
    if server is not None and not server.reachable and server.error:
        line["error"] = server.error
    return line


@dataclass(frozen=True, slots=True)
class _Kept:
    """What one record of a view was made of."""

    desired: Desired
    generation: int
    actual: Actual
    cell: Cell
    present: set[Ref]
    """The consumers of the spec's wires."""
    steps: dict[Ref, Step]
    pending: set[Ref]
    """The consumers whose Wired condition is not True."""


def _rows(
    kept: _Kept | None,
    changed: frozenset[Ref] | None,
    since: Actual | None,
    desired: Desired,
    generation: int,
    steps: dict[Ref, Step],
    applied: set[Ref],
) -> set[Ref] | None:
    """The capabilities whose rows may differ from the last record's: those of the view's
    ``changed`` and those whose step changed; None: every row (a new spec or generation,
    a view that does not say what changed, or one not counted from the last record's)."""
    if (
        kept is None
        or changed is None
        or kept.desired is not desired
        or kept.generation != generation
        or since is not kept.actual
    ):
        return None
    rows = set(changed) | applied
    for ref in steps.keys() | kept.steps.keys():
        if steps.get(ref) is not kept.steps.get(ref):
            rows.add(ref)
    return rows
