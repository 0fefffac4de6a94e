"""etcd over TLS with client certificates: the client verifies etcd and is verified by it."""

from __future__ import annotations

import asyncio
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.e2e.harness import WIRED, running_daemon, spec_text, wires_of
from tests.ha.etcd_process import ETCD, Etcd, running_etcd
from tests.ha.etcd_tls import EtcdPki, create_etcd_pki
from wired.ha.etcd import EtcdClient, EtcdUnavailable, tls_context
from wired.sim.cell import SimulatedCell

pytestmark = pytest.mark.skipif(ETCD is None, reason="no etcd binary (Debian: etcd-server)")


@pytest.fixture
def pki(tmp_path: Path) -> EtcdPki:
    """A CA, etcd's server certificate and two client certificates (one from a stranger)."""
    return create_etcd_pki(tmp_path / "pki")


@pytest.fixture
def etcd(tmp_path: Path, pki: EtcdPki) -> Iterator[Etcd]:
    """One etcd member whose client port is https and requires a client certificate."""
    with running_etcd(tmp_path, tls=pki) as running:
        yield running


async def round_trip(etcd: Etcd, **files: Path | None) -> bytes | None:
    """Put a key on a lease and read it back through a client with these TLS files."""
    settings = {"ca_file": None, "cert_file": None, "key_file": None} | files
    client = EtcdClient([etcd.url], timeout=2.0, tls=tls_context(**settings))
    try:
        lease = await client.grant(5)
        await client.put("/wired/tls/probe", "hello", lease=lease)
        found = await client.get("/wired/tls/probe")
        return found.value if found else None
    finally:
        await client.close()


async def test_a_client_with_the_ca_and_its_certificate_talks_to_etcd(
    etcd: Etcd, pki: EtcdPki
) -> None:
    """CA and client certificate given: grant, put and get work over https."""
    assert etcd.url.startswith("https://")
    value = await round_trip(
        etcd, ca_file=pki.ca, cert_file=pki.client_cert, key_file=pki.client_key
    )
    assert value == b"hello"


@pytest.mark.parametrize(
    "files",
    [
        pytest.param({"ca": True, "cert": None}, id="no-client-certificate"),
        pytest.param({"ca": True, "cert": "stranger"}, id="certificate-of-another-ca"),
        pytest.param({"ca": False, "cert": "client"}, id="etcd-not-verifiable-without-the-ca"),
    ],
)
async def test_etcd_and_the_client_refuse_each_other_without_the_right_files(
    etcd: Etcd, pki: EtcdPki, files: dict[str, object]
) -> None:
    """No client certificate, one from another CA, or no CA to verify etcd: no request
    succeeds, and the failure says it is TLS."""
    cert = {
        "client": (pki.client_cert, pki.client_key),
        "stranger": (pki.stranger_cert, pki.stranger_key),
    }
    chosen = cert.get(str(files["cert"]), (None, None))
    with pytest.raises(EtcdUnavailable, match=r"(?i)ssl|certificate"):
        await round_trip(
            etcd,
            ca_file=pki.ca if files["ca"] else None,
            cert_file=chosen[0],
            key_file=chosen[1],
        )


async def test_a_member_given_the_tls_files_leads_and_wires_the_cell(
    cell: SimulatedCell, etcd: Etcd, pki: EtcdPki, tmp_path: Path
) -> None:
    """``wired run --ha-etcd https://... --ha-etcd-ca/-cert/-key`` leads and wires the cell."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    tls = ("--ha-etcd-ca", str(pki.ca), "--ha-etcd-cert", str(pki.client_cert))
    args = ("--ha-etcd", etcd.url, "--ha-id", "box-a", "--ha-lease", "2s", *tls)
    async with running_daemon(spec, *args, "--ha-etcd-key", str(pki.client_key)) as daemon:
        await daemon.wait_for_event(
            "ha.leadership", within=10, where=lambda e: e.get("leading") is True
        )
        assert await cell.wait_until(
            lambda: cell.side("turntable1", "NORTH").wire is not None, within=30
        )
        assert (await daemon.status())["leadership"]["coordinationUp"] is True
    assert any(r.caller.startswith("wired box-a ") for _, r in cell.calls())


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (("--ha-etcd-cert", "{pki}/client.crt"), "--ha-etcd-cert needs --ha-etcd-key"),
        (("--ha-etcd-ca", "{pki}/missing.crt"), "TLS to etcd (--ha-etcd-ca {pki}/missing.crt)"),
        (
            ("--ha-etcd-cert", "{pki}/client.crt", "--ha-etcd-key", "{pki}/server.key"),
            "TLS to etcd (--ha-etcd-cert",
        ),
    ],
    ids=["cert-without-key", "missing-ca", "key-of-another-certificate"],
)
async def test_wrong_tls_files_stop_the_daemon_at_once_naming_them(
    pki: EtcdPki, tmp_path: Path, extra: tuple[str, ...], says: str
) -> None:
    """A certificate without its key, a missing file, or a key that is not the
    certificate's: exit 1 before anything starts, one line naming the option and file."""
    spec = tmp_path / "spec.yaml"
    spec.write_text("apiVersion: wired/v1\nkind: WiringSpec\nmetadata: {name: x}\n")
    folder = str(pki.ca.parent)
    args = [a.replace("{pki}", folder) for a in extra]
    done = await asyncio.to_thread(
        subprocess.run,
        [WIRED, "run", str(spec), "--port", "0", "--ha-etcd", "https://127.0.0.1:2379", *args],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 1, done.stderr
    assert says.replace("{pki}", folder) in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
