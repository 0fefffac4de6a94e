"""A test PKI for OPC UA: a CA, application instance certificates, a client, a trust list.

    pki = create_pki(Path("pki"), ["plotter1", "turntable1"], client="daemon")
    pki.identity("plotter1").certificate   # pki/plotter1/cert.pem, signed by pki/ca/ca.pem
    pki.trust_dir                          # pki/trusted/: the CA certificate, nothing else

Every certificate carries what asyncua's validator checks: the application URI
(``urn:wired:NAME``) as a SubjectAltName URI, DNS ``localhost`` and IP ``127.0.0.1``,
the four key usages OPC UA requires, and both TLS extended key usages (an actor's server
and its internal wiring client are one application with one certificate). Files are PEM;
private keys are readable by their owner only. A CA already in ``root`` is reused, so
names added later are trusted by servers already running. This is for tests and labs: a
plant has its own CA and a GDS.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import rsa
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

KEY_BITS = 2048
"""Basic256Sha256 and the Aes policies accept 2048- to 4096-bit RSA keys."""

ASYNCUA_CLIENT_URI = "urn:example.org:FreeOpcUa:opcua-asyncio"
"""The ApplicationUri an asyncua Client sends unless told otherwise. The daemon's client
(wired.opcua) does not set its own yet, so the client certificate names this URI too:
servers validating the URI would refuse it otherwise."""


def application_uri(name: str) -> str:
    """The ApplicationUri of the application called ``name`` in this PKI."""
    return f"urn:wired:{name}"


@dataclass(frozen=True, slots=True)
class Identity:
    """One application's certificate and private key (PEM files) and its URI."""

    name: str
    uri: str
    certificate: Path
    private_key: Path


@dataclass(frozen=True, slots=True)
class Pki:
    """Where a PKI made by ``create_pki`` keeps its files."""

    root: Path

    @property
    def ca_certificate(self) -> Path:
        """The CA certificate (public)."""
        return self.root / "ca" / "ca.pem"

    @property
    def ca_key(self) -> Path:
        """The CA's private key: keep it away from the cell."""
        return self.root / "ca" / "ca.key.pem"

    @property
    def ca_crl(self) -> Path:
        """The CA's certificate revocation list (DER; empty until someone revokes): stacks
        such as node-opcua refuse a certificate whose issuer's revocation they cannot check."""
        return self.root / "ca" / "ca.crl"

    @property
    def trust_dir(self) -> Path:
        """The trust list every application of the cell loads (the CA certificate)."""
        return self.root / "trusted"

    def identity(self, name: str) -> Identity:
        """The files of one application (they exist once ``create_pki`` named it)."""
        folder = self.root / name
        return Identity(name, application_uri(name), folder / "cert.pem", folder / "key.pem")


def create_pki(
    root: Path,
    names: Iterable[str],
    *,
    client: str | None = "daemon",
    hosts: Sequence[str] = ("localhost",),
    addresses: Sequence[str] = ("127.0.0.1",),
    days: int = 365,
) -> Pki:
    """Write a CA (reused if present), a certificate per name and one for ``client``."""
    pki = Pki(root)
    ca_key, ca_cert = _ca(pki, days)
    pki.trust_dir.mkdir(parents=True, exist_ok=True)
    (pki.trust_dir / "ca.pem").write_bytes(ca_cert.public_bytes(serialization.Encoding.PEM))
    if not pki.ca_crl.is_file():
        pki.ca_crl.write_bytes(_empty_crl(ca_key, ca_cert, days))
    wanted = [*names, *([client] if client else [])]
    for name in wanted:
        extra = [ASYNCUA_CLIENT_URI] if name == client else []
        _issue(pki.identity(name), ca_key, ca_cert, hosts, addresses, days, extra)
    return pki


def _empty_crl(key: rsa.RSAPrivateKey, ca: x509.Certificate, days: int) -> bytes:
    """A CRL of ``ca`` that revokes nothing, valid for ``days`` (DER)."""
    start = _now()
    crl = (
        x509.CertificateRevocationListBuilder()
        .issuer_name(ca.subject)
        .last_update(start)
        .next_update(start + datetime.timedelta(days=days))
        .sign(key, hashes.SHA256())
    )
    return crl.public_bytes(serialization.Encoding.DER)


def _ca(pki: Pki, days: int) -> tuple[rsa.RSAPrivateKey, x509.Certificate]:
    if pki.ca_key.is_file() and pki.ca_certificate.is_file():
        key = serialization.load_pem_private_key(pki.ca_key.read_bytes(), password=None)
        assert isinstance(key, rsa.RSAPrivateKey), "the CA key is not RSA"
        return key, x509.load_pem_x509_certificate(pki.ca_certificate.read_bytes())
    key = rsa.generate_private_key(public_exponent=65537, key_size=KEY_BITS)
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "wired test CA")])
    start = _now()
    certificate = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(start + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    _write_key(pki.ca_key, key)
    pki.ca_certificate.write_bytes(certificate.public_bytes(serialization.Encoding.PEM))
    return key, certificate


def _issue(
    identity: Identity,
    ca_key: rsa.RSAPrivateKey,
    ca_cert: x509.Certificate,
    hosts: Sequence[str],
    addresses: Sequence[str],
    days: int,
    extra_uris: Sequence[str],
) -> None:
    key = rsa.generate_private_key(public_exponent=65537, key_size=KEY_BITS)
    start = _now()
    alt_names: list[x509.GeneralName] = [
        x509.UniformResourceIdentifier(uri) for uri in (identity.uri, *extra_uris)
    ]
    alt_names += [x509.DNSName(host) for host in hosts]
    alt_names += [x509.IPAddress(ipaddress.ip_address(address)) for address in addresses]
    certificate = (
        x509.CertificateBuilder()
        .subject_name(
            x509.Name(
                [
                    x509.NameAttribute(NameOID.COMMON_NAME, identity.name),
                    x509.NameAttribute(NameOID.ORGANIZATION_NAME, "wired"),
                ]
            )
        )
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(start + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=True,
                key_encipherment=True,
                data_encipherment=True,
                key_agreement=False,
                key_cert_sign=False,
                crl_sign=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .add_extension(x509.SubjectAlternativeName(alt_names), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    identity.certificate.parent.mkdir(parents=True, exist_ok=True)
    _write_key(identity.private_key, key)
    identity.certificate.write_bytes(certificate.public_bytes(serialization.Encoding.PEM))


def _write_key(path: Path, key: rsa.RSAPrivateKey) -> None:
    """Write a private key (PEM, unencrypted) that only its owner can read."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.TraditionalOpenSSL,
        serialization.NoEncryption(),
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as handle:
        handle.write(data)
    os.chmod(path, 0o600)  # an existing file keeps its mode through O_CREAT


def _now() -> datetime.datetime:
    # A little in the past: clocks of the machines in a cell differ by seconds.
    return datetime.datetime.now(datetime.UTC) - datetime.timedelta(minutes=5)


def certificate_uri(certificate: Path) -> str:
    """The (first) ApplicationUri a certificate names in its SubjectAltName."""
    uri = uri_of_certificate(certificate.read_bytes())
    if uri is None:
        raise ValueError(f"{certificate} names no ApplicationUri (a SubjectAltName URI)")
    return uri


def uri_of_certificate(data: bytes) -> str | None:
    """The (first) ApplicationUri a certificate (PEM or DER) names in its SubjectAltName;
    None when it names none."""
    cert = (
        x509.load_pem_x509_certificate(data)
        if data.lstrip().startswith(b"-----")
        else x509.load_der_x509_certificate(data)
    )
    try:
        names = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return None
    uris = names.get_values_for_type(x509.UniformResourceIdentifier)
    return str(uris[0]) if uris else None
