"""The page's data: ``/api/cell``, the cell as the daemon holds it, in one JSON document.

Built from what the daemon has already (its status document, the last pass's Actual and
Plan, the loaded spec, the recent events): nothing here asks a server anything. Every wire
and every required capability carries a ``state`` the page colours by:

* ``ok``: as the spec says; ``applying``: a call succeeded, not yet seen in the cell;
* ``drift``: differs, with its ``reason`` (the drift kind: MissingWire, WrongWire, ...);
* ``held``: a call is held back (PermanentFailure, BackingOff, WaitingForRoom, ...);
* ``waiting``: a server it needs does not answer; ``suspended``: the spec suspends it;
* ``unwired``: a required capability no spec wire names and that lists no wire;
* ``notinspec``: a wire the spec does not name (removed by prune, or left alone).

The cost is one pass over the capabilities: a cell of 2,000 servers is a few milliseconds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from wired.controller.reconciler import PassReport
from wired.model.actual import Actual
from wired.model.addressing import normalise_endpoint
from wired.model.cell import Actor, Cell
from wired.model.desired import Desired, Ref
from wired.observability.console import sentence_of
from wired.spec import LoadedSpec
from wired.spec.schema import ServerEntry
from wired.web.recent import LatestPlan, RecentEvents

HOLDS = frozenset(
    {
        "PermanentFailure",
        "BackingOff",
        "WaitingForRoom",
        "WaitingForEarlierCall",
        "RateLimited",
        "DryRun",
    }
)
CALL_EVENTS = frozenset({"wire.applied", "wire.failed"})


@dataclass(frozen=True, slots=True)
class CellSource:
    """What the daemon lends the page: callables read at each request, never stored."""

    status: Callable[[], Mapping[str, Any]]
    report: Callable[[], PassReport | None]
    desired: Callable[[], Desired | None]
    loaded: Callable[[], LoadedSpec | None]
    generation: Callable[[], int]
    recent: RecentEvents
    latest: LatestPlan | None = None


def state_of(condition: Mapping[str, Any] | None) -> tuple[str, str, str]:
    """A wire's Wired condition as (state, reason, message) for the page."""
    if condition is None:
        return "unwired", "", "no wire in the spec"
    reason = str(condition.get("reason", ""))
    message = str(condition.get("message", ""))
    if condition.get("status") == "True":
        state = "ok"
    elif reason == "Applying":
        state = "applying"
    elif reason == "Suspended":
        state = "suspended"
    elif reason == "ServerUnreachable":
        state = "waiting"
    elif reason in HOLDS:
        state = "held"
    elif reason == "NotInSpec":
        state = "notinspec"
    else:
        state = "drift"
    return state, reason, message


def short_type(uri: str) -> str:
    """A type URI as a short label: its last path part, or a URN's last two parts
    (``.../SyncServerType`` -> ``SyncServerType``, ``urn:x:pallet-sync:1`` -> ``pallet-sync:1``)."""
    tail = uri.rstrip("/#").rsplit("/", 1)[-1].rsplit("#", 1)[-1] or uri
    if tail.startswith("urn:"):
        tail = ":".join(tail.split(":")[-2:])
    return tail


def _iso(moment: float) -> str:
    return (
        datetime.fromtimestamp(moment, UTC)
        .isoformat(timespec="milliseconds")
        .replace("+00:00", "Z")
    )


def cell_document(source: CellSource, *, edit: Mapping[str, object]) -> dict[str, Any]:
    """The document of ``/api/cell``."""
    status = source.status()
    report = source.report()
    desired = source.desired()
    loaded = source.loaded()
    actual = (report.after or report.actual) if report is not None else Actual()
    in_flight: dict[str, str] = {}
    latest = source.latest
    if (
        latest is not None
        and latest.plan is not None
        and (report is None or latest.reconcile_id != report.reconcile_id)
    ):
        in_flight = {str(d.ref): str(d.kind) for d in latest.plan.drift}
    conditions = {
        str(w["required"]): (w, next((c for c in w.get("conditions", [])), None))
        for w in status.get("wires", [])
    }
    servers_status: Mapping[str, Mapping[str, Any]] = status.get("servers", {})
    suspended = desired.suspended_servers if desired is not None else frozenset()
    by_server: dict[str, list[dict[str, Any]]] = {}
    wires: list[dict[str, Any]] = []
    for ref, facts in sorted(actual.capabilities.items()):
        entry: dict[str, Any] = {
            "ref": str(ref),
            "id": ref.capability,
            "type": facts.type,
            "typeName": short_type(facts.type),
            "provided": facts.provided,
            "maxWirings": facts.max_wirings,
            "actor": facts.actor,
        }
        if facts.provided:
            entry["consumers"] = len(actual.consumers(ref))
        else:
            wire, condition = conditions.get(str(ref), (None, None))
            state, reason, message = state_of(condition)
            uses = [_name(actual, remote) for remote in actual.listed(ref)]
            if state == "unwired" and uses:
                state, reason, message = "notinspec", "NotInSpec", "wired, but not in the spec"
            if str(ref) in in_flight and state not in ("waiting", "suspended"):
                state, reason = "drift", in_flight[str(ref)]
                message = "found by the pass in progress; its calls are under way"
            entry.update(
                state=state,
                reason=reason,
                message=message,
                desired=wire.get("provider") if wire else None,
                uses=uses,
                rewirable=facts.rewire is not None,
            )
            for provider in uses:
                wires.append(
                    {
                        "required": str(ref),
                        "provider": provider,
                        "state": state,
                        "reason": reason,
                        "desired": provider == entry["desired"],
                    }
                )
            wanted = entry["desired"]
            if wanted and wanted not in uses:
                wires.append(
                    {
                        "required": str(ref),
                        "provider": wanted,
                        "state": state,
                        "reason": reason,
                        "desired": True,
                        "missing": True,
                    }
                )
        by_server.setdefault(ref.server, []).append(entry)
    names = list(desired.endpoints) if desired is not None else sorted(servers_status)
    spec_servers = loaded.spec.servers if loaded is not None else {}
    actors = _actors(report.cell, desired) if report is not None and desired is not None else {}
    servers = [
        {
            "name": name,
            "group": spec_servers[name].group if name in spec_servers else None,
            "position": _position(spec_servers.get(name)),
            "endpoint": servers_status.get(name, {}).get("endpoint", ""),
            "up": bool(servers_status.get(name, {}).get("up", False)),
            "suspended": name in suspended,
            "remembered": name in actual.remembered,
            "capabilities": by_server.get(name, []),
            "actors": actors.get(name, []),
        }
        for name in names
    ]
    plan = report.plan if report is not None else None
    events = [{**e, "text": sentence_of(e)} for e in source.recent.newest_first()]
    ready = next((c for c in status.get("conditions", []) if c.get("type") == "Ready"), None)
    return {
        "spec": {
            "name": loaded.spec.metadata.name if loaded else status.get("metadata", {}).get("name"),
            "generation": source.generation(),
            "digest": loaded.digest if loaded else None,
            "source": loaded.source if loaded else None,
            "error": status.get("specError"),
        },
        "ready": ready,
        "lastPass": None
        if report is None
        else {
            "time": _iso(report.started),
            "id": report.reconcile_id,
            "duration": round(report.duration, 4),
        },
        "leadership": status.get("leadership"),
        "cellSpec": status.get("cellSpec"),
        "lastSuccessTime": status.get("lastSuccessTime"),
        "lastError": status.get("lastError"),
        "edit": dict(edit),
        "servers": servers,
        "wires": wires,
        "drift": [
            {"ref": str(d.ref), "kind": str(d.kind), "message": d.message}
            for d in (plan.drift if plan else ())
        ],
        "plan": [a.describe() for a in (plan.actions if plan else ())],
        "calls": [e for e in events if e.get("event") in CALL_EVENTS][:20],
        "events": events,
    }


def _position(entry: ServerEntry | None) -> dict[str, int] | None:
    """The spec's position hint of a server, as the page reads it."""
    if entry is None or entry.position is None:
        return None
    return {"row": entry.position.row, "column": entry.position.column}


def _name(actual: Actual, remote: Any) -> str:
    ref: Ref | None = actual.resolve(remote)
    return str(ref) if ref else f"{remote.capability_id} at {remote.endpoint}"


def _actors(cell: Cell, desired: Desired) -> dict[str, list[dict[str, Any]]]:
    """Each server's actors as discovery nests them, parents first: (id, name, parent)."""
    found: dict[str, list[dict[str, Any]]] = {}
    for server in cell.servers:
        name = desired.server_of(normalise_endpoint(server.endpoint))
        if name is None:
            continue
        rows: list[dict[str, Any]] = []

        def walk(actor: Actor, parent: str | None, rows: list[dict[str, Any]] = rows) -> None:
            rows.append({"id": actor.node_id, "name": actor.display_name, "parent": parent})
            for child in actor.children:
                walk(child, actor.node_id)

        for root in server.actors:
            walk(root, None)
        found[name] = rows
    return found
