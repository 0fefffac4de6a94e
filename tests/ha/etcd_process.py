"""Real etcd on loopback for the HA tests, one member or a three-member cluster: free ports,
a tmp data dir, stopped at the end. ``freeze``/``thaw`` (SIGSTOP/SIGCONT) cut it off as a
partition would: its sockets stay open and nothing answers."""

from __future__ import annotations

import base64
import contextlib
import ctypes
import json
import shutil
import signal
import ssl
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from tests.e2e.harness import free_port
from tests.ha.etcd_tls import EtcdPki

ETCD = shutil.which("etcd")

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child before exec: SIGKILL when the test process dies, even by SIGKILL (a
    killed test run must not leave etcd members running and taking the CPU)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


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


def _member(name: str, data_dir: Path, url: str, peer_url: str, initial: str) -> list[str]:
    """The command line of one etcd member: its name, data, client and peer URLs, cluster."""
    assert ETCD is not None
    return [
        ETCD,
        "--name",
        name,
        "--data-dir",
        str(data_dir),
        "--listen-client-urls",
        url,
        "--advertise-client-urls",
        url,
        "--listen-peer-urls",
        peer_url,
        "--initial-advertise-peer-urls",
        peer_url,
        "--initial-cluster",
        initial,
    ]


def _healthy(url: str, context: ssl.SSLContext | None = None) -> bool:
    with (
        contextlib.suppress(OSError),
        urllib.request.urlopen(url + "/health", timeout=1, context=context) as r,
    ):
        return b"true" in r.read()
    return False


@contextlib.contextmanager
def running_etcd(data: Path, *, tls: EtcdPki | None = None) -> Iterator[Etcd]:
    """etcd on two free loopback ports, healthy, and stopped (and thawed) however it ends.
    With ``tls``: its client port on https, with client certificates required
    (``--client-cert-auth``, trusting ``tls.ca``)."""
    assert ETCD is not None
    client, peer = free_port(), free_port()
    scheme = "https" if tls is not None else "http"
    url, peer_url = f"{scheme}://127.0.0.1:{client}", f"http://127.0.0.1:{peer}"
    secured: list[str] = []
    context = None
    if tls is not None:
        secured = [
            "--cert-file",
            str(tls.server_cert),
            "--key-file",
            str(tls.server_key),
            "--trusted-ca-file",
            str(tls.ca),
            "--client-cert-auth",
        ]
        context = ssl.create_default_context(cafile=str(tls.ca))
        context.load_cert_chain(str(tls.client_cert), str(tls.client_key))
    log = (data / "etcd.log").open("wb")
    process = subprocess.Popen(
        [*_member("t", data / "etcd", url, peer_url, f"t={peer_url}"), *secured],
        stdout=log,
        stderr=subprocess.STDOUT,
        preexec_fn=_die_with_parent,
    )
    try:
        deadline = time.monotonic() + 15
        while not _healthy(url, context):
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


@dataclass
class Cluster:
    """Three (or ``size``) etcd members on loopback, each on its own free client and peer port."""

    members: list[Etcd]

    @property
    def url(self) -> str:
        """The first member's client URL (for ``read_key``)."""
        return self.members[0].url

    @property
    def endpoints(self) -> str:
        """Every member's client URL, comma-separated, as ``--ha-etcd`` takes them."""
        return ",".join(m.url for m in self.members)

    def freeze(self) -> None:
        """Every member stops answering (SIGSTOP), sockets left open."""
        for member in self.members:
            member.freeze()

    def thaw(self) -> None:
        """Every member answers again."""
        for member in self.members:
            member.thaw()

    def stop(self, member: Etcd) -> None:
        """Stop ``member`` for good (SIGTERM, then SIGKILL)."""
        member.process.terminate()
        try:
            member.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            member.process.kill()
            member.process.wait()

    def raft_leader(self) -> Etcd | None:
        """The member that leads the raft group now (None: no answer, or no leader)."""
        ids = {}
        leader = None
        for member in self.members:
            if member.process.poll() is not None:
                continue
            request = urllib.request.Request(
                member.url + "/v3/maintenance/status", data=b"{}", method="POST"
            )
            with (
                contextlib.suppress(OSError, ValueError),
                urllib.request.urlopen(request, timeout=2) as response,
            ):
                answer = json.loads(response.read())
                ids[answer["header"]["member_id"]] = member
                leader = answer.get("leader", leader)
        return ids.get(leader) if leader else None


@contextlib.contextmanager
def running_cluster(data: Path, size: int = 3) -> Iterator[Cluster]:
    """``size`` etcd members forming one cluster (``--initial-cluster``), all healthy; every
    member stopped (and thawed) however it ends."""
    assert ETCD is not None
    names = [f"m{i}" for i in range(size)]
    ports = {name: (free_port(), free_port()) for name in names}
    initial = ",".join(f"{n}=http://127.0.0.1:{ports[n][1]}" for n in names)
    logs, processes = [], []
    try:
        for name in names:
            url, peer_url = (f"http://127.0.0.1:{p}" for p in ports[name])
            log = (data / f"etcd-{name}.log").open("wb")
            logs.append(log)
            processes.append(
                subprocess.Popen(
                    [
                        *_member(name, data / f"etcd-{name}", url, peer_url, initial),
                        "--initial-cluster-state",
                        "new",
                        "--initial-cluster-token",
                        f"wired-test-{ports[names[0]][0]}",
                        # Quick elections on loopback: a member lost is replaced in ~0.5 s.
                        "--heartbeat-interval",
                        "50",
                        "--election-timeout",
                        "500",
                    ],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    preexec_fn=_die_with_parent,
                )
            )
        cluster = Cluster(
            [
                Etcd(p, f"http://127.0.0.1:{ports[n][0]}")
                for p, n in zip(processes, names, strict=True)
            ]
        )
        deadline = time.monotonic() + 20
        for member, name in zip(cluster.members, names, strict=True):
            while not _healthy(member.url):
                assert member.process.poll() is None, (data / f"etcd-{name}.log").read_text()[
                    -2000:
                ]
                assert time.monotonic() < deadline, "etcd cluster not healthy within 20 s"
                time.sleep(0.05)
        yield cluster
    finally:
        for process in processes:
            process.send_signal(signal.SIGCONT)
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for log in logs:
            log.close()
