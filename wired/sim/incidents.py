"""The incidents a simulated cell reports: conflicts, wrong wires, unreachable neighbours.

Repeats are aggregated: one incident per (kind, machine, subject) with a count and the
first and last time it happened, so that a fault that lasts does not flood the list.
"""

from __future__ import annotations

import enum
import logging
import time
from dataclasses import dataclass

log = logging.getLogger(__name__)


class IncidentKind(enum.StrEnum):
    """What went wrong."""

    CONFLICT = "conflict"
    """Two consumers on one exclusive handover: the paper's "two robots in one machine"."""
    WRONG_WIRE = "wrong_wire"
    """A consumer asked a provider that does not physically face it."""
    UNREACHABLE = "unreachable"
    """A turntable side cannot reach (or lost) the server its wire names."""
    NO_ROUTE = "no_route"
    """A pallet arrived where its route does not go."""
    UNDRAWN = "undrawn"
    """The output station received a pallet that no plotter drew on."""
    SCRAPPED = "scrapped"
    """A pallet was taken out of the cell with the machine that held it."""
    PROTOCOL = "protocol"
    """A handover went wrong in another way (bad answer, pallet not where it should be)."""


@dataclass(slots=True)
class Incident:
    """One kind of trouble at one machine, with how often and when it happened."""

    kind: IncidentKind
    machine: str
    subject: str
    """Who or what else is involved: a consumer position, a side, a pallet."""
    message: str
    count: int
    first_seen: float
    last_seen: float

    def __str__(self) -> str:
        times = f" (x{self.count})" if self.count > 1 else ""
        return f"{self.kind.value} at {self.machine}: {self.message}{times}"


class IncidentLog:
    """Every incident of one cell, in the order they first happened."""

    def __init__(self) -> None:
        self._incidents: dict[tuple[IncidentKind, str, str], Incident] = {}
        self.total: dict[IncidentKind, int] = dict.fromkeys(IncidentKind, 0)

    def report(self, kind: IncidentKind, machine: str, subject: str, message: str) -> Incident:
        """Record one occurrence; the message of the latest occurrence is kept."""
        now = time.time()
        self.total[kind] += 1
        key = (kind, machine, subject)
        incident = self._incidents.get(key)
        if incident is None:
            incident = Incident(kind, machine, subject, message, 1, now, now)
            self._incidents[key] = incident
            log.warning("%s", incident)
        else:
            incident.count += 1
            incident.last_seen = now
            incident.message = message
        return incident

    def incidents(self, kind: IncidentKind | None = None) -> list[Incident]:
        """The incidents (of one kind), oldest first."""
        return [i for i in self._incidents.values() if kind is None or i.kind is kind]
