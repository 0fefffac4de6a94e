"""Registering a simulated machine with OPC UA discovery servers (RegisterServer), renewed.

A machine registers its ApplicationUri and the endpoint clients use (its proxy's, not
the server's own port: asyncua's ``register_to_discovery`` would give the latter) when it
starts, again every ``period`` (a discovery server forgets registrations that are not
renewed), and as offline when it stops, so that the discovery server stops listing it.
OPC UA Part 4 wants RegisterServer on a secured channel: a machine with a certificate
(``wired sim --pki``) registers over SignAndEncrypt with it (its certificate names the
same ApplicationUri); one without registers over None, which only a discovery server
configured to allow it accepts. A discovery server that does not answer is logged and
tried again at the next renewal: the machine runs on regardless.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Sequence
from dataclasses import dataclass

from asyncua import Client, ua
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256

from wired.sim.security import MachineSecurity

log = logging.getLogger(__name__)

PERIOD = 30.0
"""Seconds between renewals (node-opcua's LDS forgets a server after about 10 minutes)."""
TIMEOUT = 5.0
"""Seconds one registration may take."""
RETRY = 1.0
"""Seconds before the first retry of a refused registration (then doubling, up to PERIOD)."""


@dataclass(frozen=True, slots=True)
class Registration:
    """Who a machine is and where clients reach it."""

    application_uri: str
    name: str
    endpoint: str
    product_uri: str = "urn:wired:sim"


async def register(
    url: str,
    machine: Registration,
    *,
    online: bool = True,
    security: MachineSecurity | None = None,
) -> None:
    """Register ``machine`` with the discovery server at ``url`` (``online`` False:
    unregister it); exceptions of the discovery server are the caller's."""
    client = Client(url, timeout=TIMEOUT)
    if security is not None:
        await client.set_security(
            SecurityPolicyBasic256Sha256,
            certificate=str(security.certificate),
            private_key=str(security.private_key),
            mode=ua.MessageSecurityMode.SignAndEncrypt,
        )
    server = ua.RegisteredServer()
    server.ServerUri = machine.application_uri
    server.ProductUri = machine.product_uri
    server.ServerNames = [ua.LocalizedText(machine.name)]
    server.ServerType = ua.ApplicationType.Server
    server.DiscoveryUrls = [machine.endpoint]
    server.IsOnline = online
    await client.connect_sessionless()
    try:
        await client.uaclient.register_server(server)
    finally:
        await client.disconnect_sessionless()


class Registrar:
    """Keeps one machine registered with every discovery server of ``urls``."""

    def __init__(
        self,
        urls: Sequence[str],
        *,
        security: MachineSecurity | None = None,
        period: float = PERIOD,
    ) -> None:
        self.urls = tuple(urls)
        self.security = security
        self.period = period
        self.registered = 0
        """Registrations the discovery servers accepted (renewals included)."""

    async def once(self, machine: Registration, *, online: bool = True) -> bool:
        """Register (or unregister) ``machine`` with each discovery server now; one that
        refuses or does not answer is logged, never raised. Whether every one accepted."""
        accepted = True
        for url in self.urls:
            try:
                async with asyncio.timeout(TIMEOUT):
                    await register(url, machine, online=online, security=self.security)
                self.registered += online
            except Exception as exc:  # a discovery server's trouble is not the machine's
                verb = "register" if online else "unregister"
                reason = f"{type(exc).__name__}: {exc}".rstrip(": ")
                log.warning("%s could not %s with %s: %s", machine.name, verb, url, reason)
                accepted = False
        return accepted

    async def keep(self, machine: Registration, *, accepted: bool | None = None) -> None:
        """Keep ``machine`` registered until cancelled, then unregister it: renewed every
        ``period``, and after a refusal sooner (1 s, doubling up to ``period``).
        ``accepted``: how its registration just went (None: register it first, now)."""
        retry = RETRY
        try:
            if accepted is None:
                accepted = await self.once(machine)
            while True:
                await asyncio.sleep(self.period if accepted else retry)
                retry = RETRY if accepted else min(retry * 2, self.period)
                accepted = await self.once(machine)
        except asyncio.CancelledError:
            await asyncio.shield(self.once(machine, online=False))
            raise
