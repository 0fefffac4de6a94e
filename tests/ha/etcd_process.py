"""A real single-member etcd on loopback for the HA tests: free ports, a tmp data dir, stopped
at the end. ``Etcd.freeze``/``thaw`` (SIGSTOP/SIGCONT) cut it off as a partition would: its
sockets stay open and nothing answers."""

from __future__ import annotations

import base64
import contextlib
import json
import shutil
import signal
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from tests.e2e.harness import free_port

ETCD = shutil.which("etcd")


@dataclass
class Etcd:
    """A running etcd process and its client URL."""

    process: subprocess.Popen[bytes]
    url: str

    def freeze(self) -> None:
        """Stop answering, sockets left open (SIGSTOP)."""
        self.process.send_signal(signal.SIGSTOP)

    def thaw(self) -> None:
        """Answer again (SIGCONT)."""
        self.process.send_signal(signal.SIGCONT)


def _healthy(url: str) -> bool:
    with contextlib.suppress(OSError), urllib.request.urlopen(url + "/health", timeout=1) as r:
        return b"true" in r.read()
    return False


@contextlib.contextmanager
def running_etcd(data: Path) -> Iterator[Etcd]:
    """etcd on two free loopback ports, healthy, and stopped (and thawed) however it ends."""
    assert ETCD is not None
    client, peer = free_port(), free_port()
    url, peer_url = f"http://127.0.0.1:{client}", f"http://127.0.0.1:{peer}"
    log = (data / "etcd.log").open("wb")
    process = subprocess.Popen(
        [
            ETCD,
            "--name",
            "t",
            "--data-dir",
            str(data / "etcd"),
            "--listen-client-urls",
            url,
            "--advertise-client-urls",
            url,
            "--listen-peer-urls",
            peer_url,
            "--initial-advertise-peer-urls",
            peer_url,
            "--initial-cluster",
            f"t={peer_url}",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + 15
        while not _healthy(url):
            assert process.poll() is None, (data / "etcd.log").read_text()[-2000:]
            assert time.monotonic() < deadline, "etcd not healthy within 15 s"
            time.sleep(0.05)
        yield Etcd(process, url)
    finally:
        process.send_signal(signal.SIGCONT)
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        log.close()


def read_key(url: str, key: str) -> bytes | None:
    """The value of ``key`` in the etcd at ``url`` (None: no such key, or no answer)."""
    body = json.dumps({"key": base64.b64encode(key.encode()).decode()}).encode()
    request = urllib.request.Request(url + "/v3/kv/range", data=body, method="POST")
    with contextlib.suppress(OSError), urllib.request.urlopen(request, timeout=2) as response:
        kvs = json.loads(response.read()).get("kvs", [])
        return base64.b64decode(kvs[0].get("value", "")) if kvs else None
    return None
