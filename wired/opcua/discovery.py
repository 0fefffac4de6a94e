"""Discovering a cell: scan many servers concurrently, each bounded in time, then analyse.

Every endpoint gets its own task in one TaskGroup, at most ``concurrency`` at a time. A
server that cannot be reached, times out or answers garbage becomes a scan with an
error, so the rest of the cell is still recovered. Sessions the caller keeps (the
daemon) are used as they are; for the others a session is opened and closed here.
Only the listed endpoints are ever contacted, whatever their wires name.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Collection, Mapping, Sequence

from asyncua import ua

from wired.actor.pki import uri_of_certificate
from wired.model import Cell, ServerScan, analyse
from wired.model.addressing import normalise_endpoint
from wired.model.cell import IDENTITY_MISMATCH
from wired.opcua.browser import LimitsCache, ServerBrowser
from wired.opcua.errors import describe
from wired.opcua.session import Session, open_session
from wired.opcua.settings import ConnectionSettings, DiscoveryOptions

_log = logging.getLogger(__name__)


class Discoverer:
    """Discovers cells with fixed options; keeps what it learnt of each kept session."""

    def __init__(
        self,
        *,
        options: DiscoveryOptions | None = None,
        settings: Mapping[str, ConnectionSettings] | None = None,
        default_settings: ConnectionSettings | None = None,
        identities: Mapping[str, str] | None = None,
    ) -> None:
        """``identities``: the ApplicationUri each endpoint's server must state (the spec's
        ``applicationUri``); a server that states another is not scanned."""
        self.options = options or DiscoveryOptions()
        self.settings = {normalise_endpoint(k): v for k, v in (settings or {}).items()}
        self.default_settings = default_settings or ConnectionSettings()
        self.identities = {normalise_endpoint(k): v for k, v in (identities or {}).items()}
        self.limits = LimitsCache()

    def settings_for(self, endpoint: str) -> ConnectionSettings:
        """The connection settings of ``endpoint`` (the default ones if it has none)."""
        return self.settings.get(normalise_endpoint(endpoint), self.default_settings)

    async def scan(self, endpoint: str, session: Session | None = None) -> ServerScan:
        """One server's raw scan; an error scan when it cannot be read in time."""
        timeout = self.options.timeout
        try:
            async with asyncio.timeout(timeout):
                if session is not None:
                    return await self._browse(endpoint, session)
                opened = open_session(
                    endpoint, self.settings_for(endpoint), request_timeout=timeout
                )
                async with opened as own:
                    return await self._browse(endpoint, own)
        except Exception as exc:  # any failure of one server is that server's finding
            reason = describe(exc, timeout=timeout)
            _log.info("discovery of %s failed: %s", endpoint, reason)
            return ServerScan(endpoint=endpoint, error=reason)

    async def _browse(self, endpoint: str, session: Session) -> ServerScan:
        expected = self.identities.get(normalise_endpoint(endpoint))
        if expected is not None:
            stated = await _application_uri(session)
            if stated != expected:
                return ServerScan(
                    endpoint=endpoint, error=identity_mismatch(endpoint, stated, expected)
                )
            certified = _certificate_uri(session)
            if certified is not None and certified != expected:
                says = f"presents a certificate for {certified}"
                return ServerScan(
                    endpoint=endpoint, error=identity_mismatch(endpoint, None, expected, says)
                )
        browser = ServerBrowser(session, options=self.options, limits=self.limits)
        return await browser.scan(endpoint)

    async def scan_all(
        self, endpoints: Sequence[str], *, sessions: Mapping[str, Session] | None = None
    ) -> list[ServerScan]:
        """The scans of ``endpoints`` (each once, in the given order), concurrently."""
        kept = {normalise_endpoint(k): v for k, v in (sessions or {}).items()}
        unique = list({normalise_endpoint(e): e for e in reversed(endpoints)}.values())[::-1]
        bound = asyncio.Semaphore(max(1, self.options.concurrency))

        async def one(endpoint: str) -> ServerScan:
            async with bound:
                return await self.scan(endpoint, kept.get(normalise_endpoint(endpoint)))

        async with asyncio.TaskGroup() as group:
            tasks = [group.create_task(one(endpoint)) for endpoint in unique]
        return [task.result() for task in tasks]

    async def discover(
        self,
        endpoints: Sequence[str],
        *,
        sessions: Mapping[str, Session] | None = None,
        compatible_types: Collection[tuple[str, str]] = (),
    ) -> Cell:
        """The cell behind ``endpoints``: scanned concurrently, then analysed (pure)."""
        scans = await self.scan_all(endpoints, sessions=sessions)
        return analyse(scans, compatible_types=compatible_types)


async def discover(
    endpoints: Sequence[str],
    *,
    options: DiscoveryOptions | None = None,
    settings: Mapping[str, ConnectionSettings] | None = None,
    sessions: Mapping[str, Session] | None = None,
    compatible_types: Collection[tuple[str, str]] = (),
) -> Cell:
    """Discover the cell behind ``endpoints`` once (see ``Discoverer`` to keep sessions)."""
    discoverer = Discoverer(options=options, settings=settings)
    return await discoverer.discover(
        endpoints, sessions=sessions, compatible_types=compatible_types
    )


def identity_mismatch(
    endpoint: str, stated: str | None, expected: str, says: str | None = None
) -> str:
    """The error of a scan whose server is not the one the spec names there; ``says``: what
    it says instead of its ApplicationUri (e.g. its certificate's)."""
    if says is None:
        says = f"says it is {stated}" if stated else "states no ApplicationUri"
    return f"{IDENTITY_MISMATCH}: the server at {endpoint} {says}; the spec expects {expected}"


def _certificate_uri(session: Session) -> str | None:
    """The ApplicationUri of the certificate the server presented on a secured channel
    (None without security, or when it names none)."""
    policy = getattr(session, "security_policy", None)
    certificate = getattr(policy, "peer_certificate", None)
    if not isinstance(certificate, bytes) or not certificate:
        return None
    try:
        return uri_of_certificate(certificate)
    except ValueError:
        return None  # unreadable here; the secure channel itself has checked it


async def _application_uri(session: Session) -> str | None:
    """The ApplicationUri the server states: the first entry of its ServerArray (OPC UA
    Part 5: index 0 is the server itself)."""
    node = ua.ReadValueId()
    node.NodeId = ua.NodeId(ua.ObjectIds.Server_ServerArray)
    node.AttributeId = ua.AttributeIds.Value
    parameters = ua.ReadParameters()
    parameters.NodesToRead = [node]
    [value] = await session.read(parameters)
    if not value.StatusCode.is_good() or value.Value is None:
        return None
    uris = value.Value.Value
    return str(uris[0]) if isinstance(uris, list) and uris else None
