"""A spec's servers as the OPC UA client reaches them: session settings, identities, discovery.

Shared by the commands that talk to the cell (plan, apply, run, discover, export); defined
once, here. Secrets stay references (``file:``, ``env:``): the session reads them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from wired.opcua.discovery import Discoverer
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions
from wired.spec import load_spec, parse_duration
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
    return {s.endpoint: connection_settings(s) for s in spec.servers.values()}


def spec_settings(path: str) -> dict[str, ConnectionSettings]:
    """Each listed endpoint's session settings (for ``wired discover --spec``)."""
    return settings_by_endpoint(load_spec(Path(path)).spec)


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
        identities={spec.servers[name].endpoint: uri for name, uri in identities.items()},
    )
