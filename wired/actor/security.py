"""Securing actors: SignAndEncrypt endpoints, trust lists, and a secured wiring client.

``secure_server`` offers only the SignAndEncrypt policies asyncua supports (Basic256Sha256
and both Aes policies), takes its ApplicationUri from its certificate, and validates
client certificates against a trust list; ``wiring_client_setup`` gives the actor's
internal wiring client the same. ``wired.actor.pki`` makes a test PKI for them.
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence
from pathlib import Path

from asyncua import Client, Server, ua
from asyncua.crypto import security_policies
from asyncua.crypto.truststore import TrustStore
from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions

from wired.actor.pki import certificate_uri
from wired.actor.remote import ClientSetup
from wired.actor.wire import Refused
from wired.contract import Refusal

SECURE_POLICIES = (
    ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt,
    ua.SecurityPolicyType.Aes128Sha256RsaOaep_SignAndEncrypt,
    ua.SecurityPolicyType.Aes256Sha256RsaPss_SignAndEncrypt,
)
"""The policies a secured server offers: every one asyncua 2.1 supports, encrypted."""

CLIENT_POLICIES = {
    "Basic256Sha256": security_policies.SecurityPolicyBasic256Sha256,
    "Aes128Sha256RsaOaep": security_policies.SecurityPolicyAes128Sha256RsaOaep,
    "Aes256Sha256RsaPss": security_policies.SecurityPolicyAes256Sha256RsaPss,
}


async def secure_server(
    server: Server,
    *,
    certificate: Path,
    private_key: Path,
    trust: Sequence[Path],
    policies: Sequence[ua.SecurityPolicyType] = SECURE_POLICIES,
) -> None:
    """Offer only ``policies`` (never NoSecurity) and only to clients the trust list admits.

    Call before ``ActorHost.attach`` and before the server starts. The server takes the
    ApplicationUri of its certificate. A client certificate must be valid now, name the
    client's ApplicationUri, carry the OPC UA key usages and be signed by (or be) a
    certificate in one of the ``trust`` folders; otherwise the session is refused with
    BadCertificateUntrusted (or the specific Bad status).
    """
    if ua.SecurityPolicyType.NoSecurity in policies or not policies:
        raise ValueError("a secured server offers no NoSecurity endpoint")
    if not trust:
        raise ValueError("a secured server needs a trust list (folders of trusted certificates)")
    await server.load_certificate(str(certificate))
    await server.load_private_key(str(private_key))
    await server.set_application_uri(certificate_uri(certificate))
    server.set_security_policy(list(policies))
    server.set_certificate_validator(await trust_validator(trust, peer="client"))
    _close_the_open_channel(server)


class _DiscoveryOnly:
    """A permission ruleset refusing every request that needs a session."""

    def check_validity(self, user: object, action_type_id: ua.NodeId, body: object) -> bool:
        """asyncua's hook: False answers BadUserAccessDenied."""
        return False


def _close_the_open_channel(server: Server) -> None:
    """Refuse every session service on unsecured channels of a secured server.

    asyncua 2.1 always accepts a NoSecurity secure channel (clients need one for
    GetEndpoints) and, when no NoSecurity endpoint is configured, leaves that channel
    without any permission ruleset: a client that skips the endpoint check can create
    and activate a session there and read, write and call anything, the wiring role
    notwithstanding (tests/security/test_secured_actor.py proves the hole is closed). A
    NoSecurity policy with a refuse-all ruleset, added after the endpoints are built (so
    none is advertised), makes such a channel good for discovery only.
    """
    setup = server._setup_server_nodes

    async def setup_then_close() -> None:
        await setup()
        server._policies.append(
            security_policies.SecurityPolicyFactory(
                security_policies.SecurityPolicyNone,
                ua.MessageSecurityMode.None_,
                permission_ruleset=_DiscoveryOnly(),
            )
        )

    server._setup_server_nodes = setup_then_close  # asyncua is untyped: no ignore needed


async def trust_validator(trust: Sequence[Path], *, peer: str) -> CertificateValidator:
    """asyncua's full validation (time, URI, key usages, trust, revocation) of a peer."""
    store = TrustStore(list(trust), [])
    await store.load()
    options = CertificateValidatorOptions.TRUSTED_VALIDATION | (
        CertificateValidatorOptions.PEER_CLIENT
        if peer == "client"
        else CertificateValidatorOptions.PEER_SERVER
    )
    return CertificateValidator(options, store)


def wiring_client_setup(
    *,
    certificate: Path,
    private_key: Path,
    trust: Sequence[Path] = (),
    policy: str = "Basic256Sha256",
    timeout: float = 2.0,
) -> ClientSetup:
    """A ``client_setup`` for ``ActorHost.attach``: the internal wiring client, secured.

    Each check opens a SignAndEncrypt session with the actor's own certificate (and its
    ApplicationUri); with ``trust`` the remote server's certificate must pass the same
    validation as clients do. Fetching the remote's certificate needs a round trip, bounded
    by ``timeout``; failing it refuses the wire as a communication error.
    """
    policy_class = CLIENT_POLICIES[policy]
    uri = certificate_uri(certificate)

    async def setup(client: Client) -> None:
        client.application_uri = uri
        if trust:
            client.certificate_validator = await trust_validator(trust, peer="server")
        try:
            async with asyncio.timeout(timeout):
                await client.set_security(
                    policy_class,
                    str(certificate),
                    str(private_key),
                    mode=ua.MessageSecurityMode.SignAndEncrypt,
                )
        except Exception as exc:  # unreachable or no such endpoint: one refusal
            raise Refused(
                Refusal.COMMUNICATION_ERROR,
                f"cannot open a {policy} session to {client.server_url.geturl()}: "
                f"{type(exc).__name__}",
                2,
            ) from None

    return setup
