"""A spec's servers as the OPC UA client reaches them: session settings, identities, discovery.

Shared by the commands that talk to the cell (plan, apply, run, discover, export); defined
once, here. Secrets stay references (``file:``, ``env:``): the session reads them.
"""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Callable, Mapping
from pathlib import Path

from wired.model.location import locate
from wired.opcua.discovery import Discoverer
from wired.opcua.lds import ask_all
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions
from wired.spec import load_spec, parse_duration
from wired.spec.placement import Placement, by_identity, is_placeholder, place
from wired.spec.schema import ServerEntry, WiringSpec

ASYNCUA_POLICY = {
    "Basic256Sha256": "Basic256Sha256",
    "Aes128_Sha256_RsaOaep": "Aes128Sha256RsaOaep",
    "Aes256_Sha256_RsaPss": "Aes256Sha256RsaPss",
}
"""The spec's policy names (the OPC UA specification's) to asyncua's security-string names."""

SpecSettings = Callable[[str], Mapping[str, ConnectionSettings]]
"""A ``--spec SPEC`` hook (discover, export): each listed endpoint's security and user
settings; ``spec_settings`` is the one the commands use."""


def connection_settings(server: ServerEntry) -> ConnectionSettings:
    """The session settings of one spec server (secrets stay references)."""
    security = server.security
    credentials = server.credentials
    password_ref = None
    if credentials is not None:
        if credentials.password_file is not None:
            password_ref = f"file:{credentials.password_file}"
        elif credentials.password_env is not None:
            password_ref = f"env:{credentials.password_env}"
    return ConnectionSettings(
        security=None
        if security.policy == "None"
        else f"{ASYNCUA_POLICY[security.policy]},{security.mode}",
        certificate=Path(security.certificate) if security.certificate else None,
        private_key=Path(security.private_key) if security.private_key else None,
        server_certificate=Path(security.server_certificate)
        if security.server_certificate
        else None,
        trust_list=Path(security.trust_list) if security.trust_list else None,
        username=credentials.username if credentials else None,
        password_ref=password_ref,
    )


def settings_by_endpoint(spec: WiringSpec) -> dict[str, ConnectionSettings]:
    """Connection settings keyed by endpoint, for discovery."""
    return {s.located: connection_settings(s) for s in spec.servers.values()}


def spec_settings(path: str) -> dict[str, ConnectionSettings]:
    """Each listed endpoint's session settings (for ``wired discover --spec``)."""
    return settings_by_endpoint(placed_spec(path))


async def placed(spec: WiringSpec) -> Placement:
    """``spec`` with its servers named by ``applicationUri`` only placed where its
    discovery servers, asked once now, say they are."""
    wanted = by_identity(spec)
    if not wanted or spec.discovery is None:
        return place(spec, None)
    uris = set(wanted.values())
    timeout = parse_duration(spec.discovery.timeout)
    answers = await ask_all(spec.discovery.servers, request_timeout=timeout, wanted=uris)
    return place(spec, locate(uris, answers))


@functools.cache
def placed_spec(path: str) -> WiringSpec:
    """The spec at ``path``, placed (for ``--spec`` of discover and export: each of
    their hooks reads it, the discovery servers are asked once); SpecRejected if invalid."""
    return asyncio.run(placed(load_spec(Path(path)).spec)).spec


def reachable_endpoints(spec: WiringSpec) -> list[str]:
    """The endpoints of a placed spec's servers that are at one (not placed nowhere)."""
    return [s.located for s in spec.servers.values() if not is_placeholder(s.located)]


def identities_of(spec: WiringSpec) -> dict[str, str]:
    """The ApplicationUri each server of the spec must state, where the spec pins one."""
    return {name: s.application_uri for name, s in spec.servers.items() if s.application_uri}


def discoverer(spec: WiringSpec) -> Discoverer:
    """Discovery of the spec's servers, with their settings, identities and longest timeout."""
    timeout = max(parse_duration(s.timeout) for s in spec.servers.values())
    identities = identities_of(spec)
    return Discoverer(
        options=DiscoveryOptions(timeout=timeout),
        settings=settings_by_endpoint(spec),
        identities={spec.servers[name].located: uri for name, uri in identities.items()},
    )


class DiscoveryServerSilent(Exception):
    """A discovery server named on the command line (``--lds``) did not answer."""


def registered_endpoints(urls: list[str], *, timeout: float) -> dict[str, str]:
    """The endpoint of every server registered with the discovery servers ``urls``
    (``--lds`` of discover and export), in the order they list them, with the name it
    registered (its ApplicationName); the discovery servers themselves left out.
    DiscoveryServerSilent naming the first that did not answer."""
    answers = asyncio.run(ask_all(urls, request_timeout=timeout))
    endpoints: dict[str, str] = {}
    for answer in answers:
        if answer.error is not None:
            raise DiscoveryServerSilent(
                f"the discovery server {answer.source} did not answer: {answer.error}"
            )
        for registration in answer.registrations:
            endpoint = registration.endpoint
            if not registration.discovery_server and endpoint:
                endpoints.setdefault(endpoint, registration.name)
    return endpoints
