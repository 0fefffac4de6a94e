"""The memory of down servers as a JSON document (schema ``wired.memory/v1``). Pure.

What a server had when last seen (``actual.remember``) keeps its exclusive providers taken
while it is down. ``down_part`` picks that part of an ``Actual``; ``encode`` and ``decode``
turn it into a plain JSON-ready dict and back, so that ``wired.controller.memory`` can keep
it across a restart of the daemon. Nothing here reads or writes a file.

The document, one entry per down server (by spec name), with the endpoint it was reached at::

    {"schema": "wired.memory/v1", "spec": "factory-in-a-box",
     "servers": {"turntable1": {"endpoint": "opc.tcp://10.0.0.7:4846",
                                "capabilities": {"NORTH_CLIENT": {"node_id": ..., "type": ...,
                                    "provided": false, "max_wirings": null, "role": "Default",
                                    "rewire": {...} | null, "actor": "ns=2;s=...",
                                    "wires": [{...}]}}}}}

Each capability's endpoint is its server's (``actual_from_cell`` gives all capabilities of a
server the endpoint it was discovered at), so a memory whose server has moved in the spec
is not used: ``remember`` compares that endpoint with the spec's. A document of another
schema, another spec or another shape is refused as a whole (``UnusableMemory``): a memory
is a safety aid, and half of one could free a provider that is taken.
"""

from __future__ import annotations

from typing import Any, Final

from pydantic import BaseModel, ConfigDict, ValidationError

from wired.contract import Dialect
from wired.model.actual import Actual, Facts, Remote, Rewire
from wired.model.desired import Ref

SCHEMA: Final = "wired.memory/v1"


class UnusableMemory(ValueError):
    """A document that is not a memory this version of wired can use, and why."""


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class _Remote(_Model):
    endpoint: str
    node_id: str
    capability_id: str
    role: str = ""


class _Rewire(_Model):
    object_node_id: str
    dialect: Dialect
    methods: tuple[str, ...]


class _Capability(_Model):
    node_id: str
    type: str
    provided: bool
    max_wirings: int | None = None
    role: str | None = None
    rewire: _Rewire | None = None
    actor: str = ""
    wires: tuple[_Remote, ...] = ()


class _Server(_Model):
    endpoint: str
    capabilities: dict[str, _Capability]


class _Document(_Model):
    """The document without its ``schema`` key (checked first, for a clear message)."""

    spec: str
    servers: dict[str, _Server]


def down_part(actual: Actual) -> Actual:
    """The capabilities and wires of ``actual``'s down servers: what is worth keeping."""
    if not actual.down:
        return Actual()
    capabilities = {r: f for r, f in actual.capabilities.items() if r.server in actual.down}
    servers = frozenset(ref.server for ref in capabilities)
    return Actual(
        capabilities=capabilities,
        wires={ref: actual.listed(ref) for ref in capabilities},
        down=servers,
        remembered=servers,
    )


def encode(memory: Actual, *, spec: str) -> dict[str, Any]:
    """``memory`` (capabilities grouped by server) as a JSON-ready document of ``spec``."""
    servers: dict[str, dict[str, Any]] = {}
    for ref in sorted(memory.capabilities):
        facts = memory.capabilities[ref]
        server = servers.setdefault(ref.server, {"endpoint": facts.endpoint, "capabilities": {}})
        server["capabilities"][ref.capability] = {
            "node_id": facts.node_id,
            "type": facts.type,
            "provided": facts.provided,
            "max_wirings": facts.max_wirings,
            "role": facts.role,
            "rewire": _rewire(facts.rewire),
            "actor": facts.actor,
            "wires": [
                {
                    "endpoint": r.endpoint,
                    "node_id": r.node_id,
                    "capability_id": r.capability_id,
                    "role": r.role,
                }
                for r in memory.listed(ref)
            ],
        }
    return {"schema": SCHEMA, "spec": spec, "servers": servers}


def _rewire(rewire: Rewire | None) -> dict[str, Any] | None:
    if rewire is None:
        return None
    return {
        "object_node_id": rewire.object_node_id,
        "dialect": str(rewire.dialect),
        "methods": sorted(rewire.methods),
    }


def decode(document: object, *, spec: str) -> Actual:
    """The memory a parsed JSON ``document`` holds; ``UnusableMemory`` if it is not one of
    schema ``wired.memory/v1`` for the spec named ``spec``."""
    if not isinstance(document, dict):
        raise UnusableMemory(f"not a JSON object but {type(document).__name__}")
    schema = document.get("schema")
    if schema != SCHEMA:
        raise UnusableMemory(f"schema is {schema!r}, this wired reads {SCHEMA!r}")
    if document.get("spec") != spec:
        raise UnusableMemory(f"it is the memory of spec {document.get('spec')!r}, not {spec!r}")
    try:
        parsed = _Document.model_validate({k: v for k, v in document.items() if k != "schema"})
    except ValidationError as invalid:
        first = invalid.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        raise UnusableMemory(
            f"{where}: {first['msg']} ({invalid.error_count()} error(s))"
        ) from None
    capabilities: dict[Ref, Facts] = {}
    wires: dict[Ref, tuple[Remote, ...]] = {}
    for name, server in parsed.servers.items():
        for capability_id, entry in server.capabilities.items():
            ref = Ref(name, capability_id)
            rewire = entry.rewire
            capabilities[ref] = Facts(
                ref=ref,
                endpoint=server.endpoint,
                node_id=entry.node_id,
                type=entry.type,
                provided=entry.provided,
                max_wirings=entry.max_wirings,
                role=entry.role,
                rewire=None
                if rewire is None
                else Rewire(rewire.object_node_id, rewire.dialect, frozenset(rewire.methods)),
                actor=entry.actor,
            )
            wires[ref] = tuple(
                Remote(w.endpoint, w.node_id, w.capability_id, w.role) for w in entry.wires
            )
    servers = frozenset(ref.server for ref in capabilities)
    return Actual(capabilities=capabilities, wires=wires, down=servers, remembered=servers)
