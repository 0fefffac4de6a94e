"""The pure core: the discovered cell and its findings, computed without any I/O.

``analyse(scans)`` turns what the browser read from each server (``ServerScan``) into a
``Cell``: actor trees, capabilities, wires resolved across servers, and findings.
"""

from wired.model.analysis import analyse
from wired.model.cell import (
    SCHEMA,
    Actor,
    Capability,
    Cell,
    Finding,
    FindingKind,
    ListedWire,
    ReportedBy,
    Server,
    Summary,
    Wire,
    WireEnd,
    WiringEndpoint,
)
from wired.model.scan import ScannedActor, ScannedCapability, ScannedWire, ServerScan, Value

__all__ = [
    "SCHEMA",
    "Actor",
    "Capability",
    "Cell",
    "Finding",
    "FindingKind",
    "ListedWire",
    "ReportedBy",
    "ScannedActor",
    "ScannedCapability",
    "ScannedWire",
    "Server",
    "ServerScan",
    "Summary",
    "Value",
    "Wire",
    "WireEnd",
    "WiringEndpoint",
    "analyse",
]
