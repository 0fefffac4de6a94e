"""node-opcua's Local Discovery Server (``lds.js`` beside this file), started for tests.

A real LDS from npm (``.ci/run`` installs it with ``npm ci``), on 127.0.0.1 at a free port
(node-opcua's LDS takes 4840 for port 0, so the port is picked here). It is synchronous
so that a module-scoped fixture can share one LDS between tests (it takes seconds to
start); each test registers machines of its own and reads what the LDS lists.
"""

from __future__ import annotations

import contextlib
import json
import select
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from wired.actor.pki import Pki

PACKAGE = Path(__file__).resolve().parent
START_WAIT = 60.0
"""Seconds node-opcua may take to start (it makes its certificate on the first start)."""

needs_node = pytest.mark.skipif(
    shutil.which("node") is None,
    reason="Node.js is not installed: node-opcua's discovery server cannot run"
    " (.ci/run installs it)",
)


def free_port() -> int:
    """A port nothing listens on now (bound and closed at once; loopback)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def running_lds(
    pki: Path, *, unsecured_registration: bool = True, accept_unknown: bool = True
) -> Iterator[str]:
    """A running LDS; its URL. ``unsecured_registration``: accept RegisterServer over
    security None (the unsecured simulator); ``accept_unknown``: trust any registrant's
    certificate (else a certificate must be in ``pki``/PKI/trusted/certs)."""
    if not (PACKAGE / "node_modules/node-opcua-server-discovery").is_dir():
        pytest.fail(f"node-opcua-server-discovery is not installed: npm ci in {PACKAGE}")
    command = ["node", str(PACKAGE / "lds.js"), "--port", str(free_port()), "--pki", str(pki)]
    command += ["--unsecured-registration"] if unsecured_registration else []
    command += ["--accept-unknown"] if accept_unknown else []
    process = subprocess.Popen(
        command, cwd=PACKAGE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    )
    try:
        yield _url(process)
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=20)


def _url(process: subprocess.Popen[str]) -> str:
    """The URL the LDS prints once it listens (its other output is dropped)."""
    assert process.stdout is not None
    deadline = time.monotonic() + START_WAIT
    while time.monotonic() < deadline:
        ready, _, _ = select.select([process.stdout], [], [], deadline - time.monotonic())
        if not ready:
            break
        line = process.stdout.readline()
        if not line:
            pytest.fail(f"the discovery server exited ({process.wait()}) before it listened")
        if line.startswith("{"):
            return str(json.loads(line)["url"])
    pytest.fail(f"the discovery server did not listen within {START_WAIT:g} s")


def trust_ca(lds_pki: Path, pki: Pki) -> None:
    """What a plant's administrator does before the LDS starts: trust the plant's CA, in
    ``trusted`` and ``issuers``, with its CRL (node-opcua refuses a certificate whose
    issuer's revocation it cannot check: BadCertificateRevocationUnknown)."""
    for folder in ("trusted", "issuers"):
        (lds_pki / "PKI" / folder / "certs").mkdir(parents=True, exist_ok=True)
        (lds_pki / "PKI" / folder / "crl").mkdir(parents=True, exist_ok=True)
        shutil.copy(pki.ca_certificate, lds_pki / "PKI" / folder / "certs" / "plant-ca.pem")
        shutil.copy(pki.ca_crl, lds_pki / "PKI" / folder / "crl" / "plant-ca.crl")
