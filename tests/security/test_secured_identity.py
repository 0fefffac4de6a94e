"""With security, a pinned server is also checked by the ApplicationUri of the certificate
it presents: a server that states the pinned URI but holds another machine's certificate
is refused, and the right one is scanned."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

from asyncua import Server, ua
from cryptography import x509
from cryptography.hazmat.primitives import serialization

from tests.integration.sdk_cell import gripper_server
from tests.security.support import make_pki
from wired.actor import new_server
from wired.actor.pki import Pki
from wired.model.scan import ServerScan
from wired.opcua.discovery import Discoverer
from wired.opcua.settings import ConnectionSettings

POLICY = "Basic256Sha256,SignAndEncrypt"


def client_settings(pki: Pki) -> ConnectionSettings:
    daemon = pki.identity("daemon")
    return ConnectionSettings(
        security=POLICY,
        certificate=daemon.certificate,
        private_key=daemon.private_key,
        trust_list=pki.trust_dir,
    )


async def secured_as(pki: Pki, name: str, *, certificate_of: str) -> Server:
    """A server that says it is ``name`` (its ServerArray) but presents
    ``certificate_of``'s certificate."""
    identity = pki.identity(certificate_of)
    server = await new_server(
        name=name,
        certificate=identity.certificate,
        private_key=identity.private_key,
        trust=[pki.trust_dir],
    )
    await server.set_application_uri(f"urn:wired:{name}")  # what it states, whatever it holds
    return server


class CertifiedSession:
    """A session whose secure channel presented ``certificate`` (DER) and whose server
    states ``uri`` in its ServerArray: what a server on another stack may do, for asyncua's
    own server refuses a certificate whose URI is not its ApplicationUri."""

    def __init__(self, certificate: bytes, uri: str) -> None:
        self.security_policy = SimpleNamespace(peer_certificate=certificate)
        self.uri = uri

    async def read(self, parameters: Any) -> list[ua.DataValue]:
        return [ua.DataValue(ua.Variant([self.uri], ua.VariantType.String))]

    async def browse(self, parameters: Any) -> list[Any]:
        raise AssertionError("a server that is not the one pinned is never browsed")

    async def browse_next(self, parameters: Any) -> list[Any]:
        raise AssertionError("a server that is not the one pinned is never browsed")


def der(path: Path) -> bytes:
    return x509.load_pem_x509_certificate(path.read_bytes()).public_bytes(
        serialization.Encoding.DER
    )


async def test_a_server_presenting_another_machines_certificate_is_refused(
    tmp_path: Path,
) -> None:
    """The spec pins urn:wired:gripper; a server states that URI but its secure channel
    presented robot's certificate: the scan is an IdentityMismatch naming the certificate's
    URI, and nothing of the server is browsed."""
    pki = make_pki(tmp_path / "pki")
    url = "opc.tcp://127.0.0.1:4840"
    discoverer = Discoverer(identities={url: "urn:wired:gripper"})
    session = CertifiedSession(der(pki.identity("robot").certificate), "urn:wired:gripper")
    scan = await discoverer.scan(url, session)
    assert scan.error == (
        f"IdentityMismatch: the server at {url} presents a certificate for urn:wired:robot;"
        " the spec expects urn:wired:gripper"
    )


async def scan_pinned_gripper(pki: Pki, *, certificate_of: str) -> ServerScan:
    """The scan of a secured gripper pinned to urn:wired:gripper, holding ``certificate_of``'s
    certificate, through a secured session of the daemon."""
    server = await secured_as(pki, "gripper", certificate_of=certificate_of)
    async with gripper_server(server=server) as gripper:
        discoverer = Discoverer(
            settings={gripper.url: client_settings(pki)},
            identities={gripper.url: "urn:wired:gripper"},
        )
        return await discoverer.scan(gripper.url)


async def test_a_secured_server_with_its_own_certificate_is_scanned(tmp_path: Path) -> None:
    """A secured gripper pinned to its ApplicationUri, with its own certificate, is scanned
    (and one holding robot's certificate cannot even open a session with asyncua)."""
    pki = make_pki(tmp_path / "pki")
    scan = await scan_pinned_gripper(pki, certificate_of="gripper")
    assert scan.error is None, scan.error
    assert scan.application_uri == "urn:wired:gripper"
    scan = await scan_pinned_gripper(pki, certificate_of="robot")
    assert scan.error is not None
    assert scan.actors == ()
