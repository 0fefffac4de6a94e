"""Asking OPC UA discovery servers which servers they know: FindServers, FindServersOnNetwork.

An LDS answers FindServers with every server registered with it (and itself). An LDS-ME
also answers FindServersOnNetwork with what it heard announced over mDNS: those records
carry a discovery URL but no ApplicationUri, so a record the registrations do not cover
is asked FindServers itself (a server answers with its own description) when a wanted
ApplicationUri is still missing. Each discovery server is asked on its own channel
without a session, bounded in time; one that fails gives an ``Answer`` with the error,
never an exception, so the others are still heard.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Collection, Sequence

from asyncua import Client, ua

from wired.model.addressing import normalise_endpoint
from wired.model.location import Answer, Registration
from wired.opcua.errors import describe, status_name

_log = logging.getLogger(__name__)

ON_NETWORK_CONCURRENCY = 8
"""Servers heard over mDNS asked at once for their ApplicationUri."""


async def ask(url: str, *, request_timeout: float, wanted: Collection[str] = ()) -> Answer:
    """What the discovery server at ``url`` lists; ``wanted``: ApplicationUris looked for
    (those it does not register are looked for among its mDNS records, if it has any)."""
    timeout = request_timeout
    try:
        async with asyncio.timeout(timeout):
            registrations = await _find_servers(url, request_timeout=timeout)
            found = {r.application_uri for r in registrations}
            if set(wanted) - found:
                registrations += await _on_network(url, registrations, request_timeout=timeout)
    except Exception as exc:  # any failure of one discovery server is its answer
        reason = describe(exc, timeout=timeout)
        _log.info("discovery server %s did not answer: %s", url, reason)
        return Answer(source=url, error=reason)
    return Answer(source=url, registrations=tuple(registrations))


async def ask_all(
    urls: Sequence[str], *, request_timeout: float, wanted: Collection[str] = ()
) -> list[Answer]:
    """The answers of every discovery server in ``urls``, asked concurrently, in order."""
    async with asyncio.TaskGroup() as group:
        tasks = [
            group.create_task(ask(u, request_timeout=request_timeout, wanted=wanted)) for u in urls
        ]
    return [task.result() for task in tasks]


async def _find_servers(url: str, *, request_timeout: float) -> list[Registration]:
    client = Client(url, timeout=request_timeout)
    descriptions = await client.connect_and_find_servers()
    return [_registration(d) for d in descriptions if d.ApplicationUri]


async def _on_network(
    url: str, registered: Sequence[Registration], *, request_timeout: float
) -> list[Registration]:
    """The servers an LDS-ME heard over mDNS and did not register, each asked who it is."""
    client = Client(url, timeout=request_timeout)
    try:
        result = await client.connect_and_find_servers_on_network()
    except ua.UaStatusCodeError as exc:
        if status_name(exc) in {"BadServiceUnsupported", "BadNotSupported", "BadNotImplemented"}:
            return []  # a plain LDS: its registrations are all it knows
        raise
    known = {r.endpoint for r in registered}
    heard = {
        normalise_endpoint(record.DiscoveryUrl)
        for record in result.Servers or []
        if record.DiscoveryUrl
        and record.DiscoveryUrl.lower().startswith("opc.tcp://")
        and "LDS" not in (record.ServerCapabilities or [])
    }
    bound = asyncio.Semaphore(ON_NETWORK_CONCURRENCY)

    async def who(endpoint: str) -> list[Registration]:
        async with bound:
            try:
                own = await Client(endpoint, timeout=request_timeout).connect_and_find_servers()
            except Exception as exc:  # one silent announcer is not the LDS's failure
                _log.info("%s (heard through %s) did not answer: %s", endpoint, url, exc)
                return []
        # A server lists itself; keep it at the URL it was heard at, where it answered.
        return [
            Registration(r.application_uri, (endpoint,), name=r.name)
            for r in map(_registration, own)
            if r.application_uri and not r.discovery_server
        ][:1]

    async with asyncio.TaskGroup() as group:
        tasks = [group.create_task(who(e)) for e in sorted(heard - known)]
    return [r for task in tasks for r in task.result()]


def _registration(description: ua.ApplicationDescription) -> Registration:
    name = description.ApplicationName.Text if description.ApplicationName else None
    return Registration(
        application_uri=str(description.ApplicationUri),
        discovery_urls=tuple(str(u) for u in description.DiscoveryUrls or ()),
        name=str(name or ""),
        discovery_server=description.ApplicationType == ua.ApplicationType.DiscoveryServer,
    )
