"""A small etcd v3 client over etcd's own JSON gateway (grpc-gateway), on aiohttp.

Why this and not a client package: etcd (3.4 in Debian, and every release since 3.3) serves
its v3 API as JSON over HTTP at ``/v3/...`` on the client port, generated from the same
protobuf definitions as its gRPC API. The Python etcd v3 packages are either unmaintained
(``etcd3``, last release 2020, synchronous, pins an old protobuf) or young and tied to a
grpcio build (``aetcd``), and gRPC would be a second, heavy network stack beside aiohttp.
Here each request is one documented JSON document (keys and values in base64), so nothing of
a protocol is written by hand: the gateway does the encoding. We use four calls: ``kv/range``,
``kv/txn``, ``lease/grant``, ``lease/keepalive`` (one request, one answer), and
``lease/revoke`` on a clean stop.

Several endpoints may be given (the members of the cluster): a request that fails on one
(refused, timed out, a 5xx) is tried on the next, once round, then ``EtcdUnavailable`` is
raised. Nothing is retried beyond that: the elector's own loop is the retry.

``https://`` endpoints are verified against the system's CA store, or against ``ca_file``
alone when one is given; with ``cert_file`` and ``key_file`` the client presents its own
certificate (etcd's ``--client-cert-auth``). See ``tls_context``.
"""

from __future__ import annotations

import base64
import ssl
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import aiohttp


class EtcdUnavailable(Exception):
    """No member of the cluster answered the request."""


def b64(text: str | bytes) -> str:
    """``text`` as etcd's JSON gateway wants a key or a value."""
    data = text.encode("utf-8") if isinstance(text, str) else text
    return base64.b64encode(data).decode("ascii")


def unb64(text: str) -> bytes:
    """A key or value as the gateway returns it."""
    return base64.b64decode(text)


def prefix_end(prefix: str) -> str:
    """The ``range_end`` that selects every key starting with ``prefix``."""
    data = bytearray(prefix.encode("utf-8"))
    data[-1] += 1
    return b64(bytes(data))


@dataclass(frozen=True, slots=True)
class KeyValue:
    """One key as etcd holds it."""

    key: str
    value: bytes
    create_revision: int
    mod_revision: int
    lease: int


def _kv(raw: dict[str, Any]) -> KeyValue:
    return KeyValue(
        key=unb64(raw["key"]).decode("utf-8"),
        value=unb64(raw.get("value", "")),
        create_revision=int(raw.get("create_revision", 0)),
        mod_revision=int(raw.get("mod_revision", 0)),
        lease=int(raw.get("lease", 0)),
    )


class EtcdClient:
    """JSON requests to the members at ``endpoints`` (``http://host:2379``)."""

    def __init__(
        self, endpoints: Sequence[str], *, timeout: float, tls: ssl.SSLContext | None = None
    ) -> None:
        """``timeout``: seconds for one request on one member (a fraction of the lease).
        ``tls``: for ``https://`` endpoints (None: the system's CA store, no client
        certificate)."""
        if not endpoints:
            raise ValueError("at least one etcd endpoint is needed")
        self.endpoints = [e.rstrip("/") for e in endpoints]
        self.timeout = timeout
        self.tls = tls
        self._session: aiohttp.ClientSession | None = None
        self._first = 0
        """The member that answered last: asked first next time."""

    async def close(self) -> None:
        """Close the HTTP session."""
        if self._session is not None:
            await self._session.close()
            self._session = None

    async def request(self, path: str, body: dict[str, Any]) -> dict[str, Any]:
        """POST ``body`` to ``/v3/<path>`` on the first member that answers."""
        if self._session is None:
            self._session = aiohttp.ClientSession(
                timeout=aiohttp.ClientTimeout(total=self.timeout),
                connector=aiohttp.TCPConnector(ssl=self.tls if self.tls is not None else True),
            )
        errors = []
        count = len(self.endpoints)
        for turn in range(count):
            index = (self._first + turn) % count
            url = f"{self.endpoints[index]}/v3/{path}"
            try:
                async with self._session.post(url, json=body) as response:
                    document: dict[str, Any] = await response.json(content_type=None)
                    if response.status >= 500:
                        errors.append(f"{url}: {response.status} {document.get('message', '')}")
                        continue
                    if response.status >= 400:
                        raise EtcdUnavailable(f"{url}: {response.status} {document}")
            except (aiohttp.ClientError, TimeoutError, ValueError) as exc:
                errors.append(f"{url}: {type(exc).__name__}: {exc}".rstrip(": "))
                continue
            self._first = index
            return document
        raise EtcdUnavailable("; ".join(errors))

    async def grant(self, ttl: int) -> int:
        """A new lease of ``ttl`` seconds; its ID."""
        answer = await self.request("lease/grant", {"TTL": ttl})
        return int(answer["ID"])

    async def keepalive(self, lease: int) -> int:
        """Renew ``lease``; its TTL now (0: it had expired, it is gone)."""
        answer = await self.request("lease/keepalive", {"ID": str(lease)})
        result = answer.get("result", answer)
        return int(result.get("TTL", 0))

    async def revoke(self, lease: int) -> None:
        """End ``lease`` now (its keys go with it)."""
        await self.request("lease/revoke", {"ID": str(lease)})

    async def get(self, key: str) -> KeyValue | None:
        """The key, or None."""
        answer = await self.request("kv/range", {"key": b64(key)})
        kvs = answer.get("kvs", [])
        return _kv(kvs[0]) if kvs else None

    async def prefixed(self, prefix: str) -> list[KeyValue]:
        """Every key starting with ``prefix``."""
        answer = await self.request(
            "kv/range", {"key": b64(prefix), "range_end": prefix_end(prefix)}
        )
        return [_kv(raw) for raw in answer.get("kvs", [])]

    async def put(self, key: str, value: str, *, lease: int = 0) -> None:
        """Set ``key`` (on ``lease``: it goes when the lease ends)."""
        await self.request("kv/put", put(key, value, lease=lease)["request_put"])

    async def txn(
        self,
        compare: list[dict[str, Any]],
        success: list[dict[str, Any]],
        failure: list[dict[str, Any]] | None = None,
    ) -> tuple[bool, list[dict[str, Any]]]:
        """An etcd transaction: whether ``compare`` held, and the responses of its branch."""
        body: dict[str, Any] = {"compare": compare, "success": success}
        if failure:
            body["failure"] = failure
        answer = await self.request("kv/txn", body)
        return bool(answer.get("succeeded", False)), list(answer.get("responses", []))


def tls_context(
    *, ca_file: Path | None, cert_file: Path | None, key_file: Path | None
) -> ssl.SSLContext:
    """The TLS settings of a client of etcd: the server verified (against ``ca_file`` alone
    when given, else the system's CA store), and this client's certificate presented when
    ``cert_file`` and ``key_file`` are given. OSError or ssl.SSLError when a file cannot be
    read or does not hold what it should; ValueError when only one of cert and key is given."""
    if (cert_file is None) != (key_file is None):
        raise ValueError("a client certificate needs both its certificate and its key file")
    context = ssl.create_default_context(cafile=str(ca_file) if ca_file is not None else None)
    if cert_file is not None and key_file is not None:
        context.load_cert_chain(certfile=str(cert_file), keyfile=str(key_file))
    return context


def created_at(key: str, revision: int) -> dict[str, Any]:
    """A comparison: ``key`` has this create revision (0: it does not exist)."""
    return {"target": "CREATE", "key": b64(key), "create_revision": str(revision)}


def put(key: str, value: str | bytes, *, lease: int = 0) -> dict[str, Any]:
    """A put operation of a transaction."""
    request: dict[str, Any] = {"key": b64(key), "value": b64(value)}
    if lease:
        request["lease"] = str(lease)
    return {"request_put": request}


def range_of(key: str) -> dict[str, Any]:
    """A range (read) operation of a transaction, for one key."""
    return {"request_range": {"key": b64(key)}}


def kvs_of(response: dict[str, Any]) -> list[KeyValue]:
    """The keys of a range response inside a transaction's answer."""
    return [_kv(raw) for raw in response.get("response_range", {}).get("kvs", [])]
