"""The control server on loopback: routes, probes, status JSON and refusal of bad requests."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, field

import pytest
from prometheus_client import CollectorRegistry
from prometheus_client.exposition import CONTENT_TYPE_LATEST
from prometheus_client.parser import text_string_to_metric_families

from wired.observability.http import MAX_HEAD_BYTES, ControlServer
from wired.observability.metrics import Metrics


@dataclass
class Probes:
    """What the server's callables answer; tests flip the fields."""

    healthy: bool = True
    is_ready: bool = False
    doc: dict[str, object] = field(default_factory=lambda: {"z": 1, "a": {"ready": False}})
    fail_status: bool = False

    def health(self) -> bool:
        return self.healthy

    def ready(self) -> bool:
        return self.is_ready

    def status(self) -> Mapping[str, object]:
        if self.fail_status:
            raise RuntimeError("status broke")
        return self.doc


@dataclass
class Reply:
    """A parsed HTTP response."""

    status: int
    headers: dict[str, str]
    body: bytes


@pytest.fixture
def probes() -> Probes:
    """Probe answers the test controls."""
    return Probes()


@pytest.fixture
async def server(probes: Probes) -> AsyncIterator[ControlServer]:
    """A started control server on 127.0.0.1 and a port the OS picked."""
    registry = CollectorRegistry()
    Metrics(registry=registry, servers=["press"], drift_kinds=["missing"])
    control = ControlServer(
        registry=registry,
        health=probes.health,
        ready=probes.ready,
        status=probes.status,
        host="127.0.0.1",
        port=0,
    )
    await control.start()
    yield control
    await control.stop()


async def exchange(port: int, raw: bytes, *, eof: bool = False) -> Reply:
    """Send ``raw`` on a new connection (then end it if ``eof``), read until the server closes."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    try:
        writer.write(raw)
        await writer.drain()
        if eof:
            writer.write_eof()
        data = await asyncio.wait_for(reader.read(), timeout=5)
    finally:
        writer.close()
        await writer.wait_closed()
    head, _, body = data.partition(b"\r\n\r\n")
    status_line, *lines = head.decode("latin-1").split("\r\n")
    headers = {k.lower(): v.strip() for k, _, v in (line.partition(":") for line in lines)}
    return Reply(int(status_line.split()[1]), headers, body)


async def get(port: int, path: str, method: str = "GET") -> Reply:
    """One well-formed request for ``path``."""
    return await exchange(port, f"{method} {path} HTTP/1.1\r\nHost: localhost\r\n\r\n".encode())


async def test_metrics_are_served_and_parse(server: ControlServer) -> None:
    """GET /metrics answers the registry's exposition in the Prometheus text format."""
    reply = await get(server.port, "/metrics")
    assert reply.status == 200
    assert reply.headers["content-type"] == CONTENT_TYPE_LATEST
    assert reply.headers["connection"] == "close"
    assert int(reply.headers["content-length"]) == len(reply.body)
    names = {f.name for f in text_string_to_metric_families(reply.body.decode())}
    assert {"wired_reconciles", "wired_server_up", "wired_ready"} <= names


async def test_healthz_follows_the_health_callable(server: ControlServer, probes: Probes) -> None:
    """/healthz is 200 "ok" while healthy and 503 when not."""
    reply = await get(server.port, "/healthz")
    assert (reply.status, reply.body) == (200, b"ok\n")
    probes.healthy = False
    assert (await get(server.port, "/healthz")).status == 503


async def test_readyz_follows_the_ready_callable(server: ControlServer, probes: Probes) -> None:
    """/readyz is 503 with a short reason until ready, then 200."""
    reply = await get(server.port, "/readyz")
    assert (reply.status, reply.body) == (503, b"not ready\n")
    probes.is_ready = True
    assert (await get(server.port, "/readyz")).status == 200


async def test_status_is_sorted_indented_json(server: ControlServer, probes: Probes) -> None:
    """/status is the status mapping as JSON with sorted keys and an indent of 2."""
    reply = await get(server.port, "/status")
    assert reply.status == 200
    assert reply.headers["content-type"] == "application/json"
    assert json.loads(reply.body) == probes.doc
    assert reply.body.decode() == json.dumps(probes.doc, sort_keys=True, indent=2) + "\n"


async def test_query_strings_are_ignored(server: ControlServer) -> None:
    """A query string does not change the route."""
    assert (await get(server.port, "/healthz?verbose=1")).status == 200


async def test_head_answers_headers_without_body(server: ControlServer) -> None:
    """HEAD gets the status and Content-Length of GET, and no body."""
    full = await get(server.port, "/status")
    head = await get(server.port, "/status", method="HEAD")
    assert head.status == 200
    assert head.body == b""
    assert head.headers["content-length"] == full.headers["content-length"]


async def test_unknown_path_is_404(server: ControlServer) -> None:
    """A path that is not a route is answered 404."""
    assert (await get(server.port, "/admin")).status == 404


async def test_other_methods_are_405_with_allow(server: ControlServer) -> None:
    """POST (and any method but GET and HEAD) is 405 naming the allowed methods."""
    reply = await exchange(server.port, b"POST /metrics HTTP/1.1\r\nContent-Length: 2\r\n\r\nhi")
    assert reply.status == 405
    assert reply.headers["allow"] == "GET, HEAD"


@pytest.mark.parametrize(
    "raw",
    [
        b"garbage\r\n\r\n",
        b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03\r\n\r\n",
        b"GET /metrics\r\n\r\n",
        b"GET /metrics HTTP/2.0\r\n\r\n",
        b"GET metrics HTTP/1.1\r\n\r\n",
        b"GET /metrics HTTP/1.1\r\nno colon here\r\n\r\n",
        b"GET /metrics HTTP/1.1\r\n folded: header\r\n\r\n",
        b"GET /metr",
    ],
    ids=["words", "tls", "no-version", "http2", "no-slash", "bad-header", "fold", "truncated"],
)
async def test_malformed_request_is_400_and_serving_goes_on(
    server: ControlServer, raw: bytes
) -> None:
    """Garbage gets 400, and the server answers the next request normally."""
    assert (await exchange(server.port, raw, eof=True)).status == 400
    assert (await get(server.port, "/healthz")).status == 200


async def test_a_stalled_request_times_out_with_408(
    server: ControlServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A client that sends part of a head and waits is answered 408 after the read timeout."""
    monkeypatch.setattr("wired.observability.http.READ_TIMEOUT_SECONDS", 0.2)
    assert (await exchange(server.port, b"GET /metr")).status == 408
    assert (await get(server.port, "/healthz")).status == 200


async def test_oversized_request_head_is_refused(server: ControlServer) -> None:
    """A request head beyond the size bound is answered 431 and serving goes on."""
    huge = b"GET /metrics HTTP/1.1\r\nX-Pad: " + b"a" * (MAX_HEAD_BYTES * 2) + b"\r\n\r\n"
    assert (await exchange(server.port, huge)).status == 431
    assert (await get(server.port, "/healthz")).status == 200


async def test_connection_closed_without_request_harms_nothing(server: ControlServer) -> None:
    """A client that connects and leaves at once does not stop the server."""
    _, writer = await asyncio.open_connection("127.0.0.1", server.port)
    writer.close()
    await writer.wait_closed()
    assert (await get(server.port, "/healthz")).status == 200


async def test_a_failing_callable_is_500_and_serving_goes_on(
    server: ControlServer, probes: Probes
) -> None:
    """An exception in status() is answered 500; the other routes still work."""
    probes.fail_status = True
    assert (await get(server.port, "/status")).status == 500
    assert (await get(server.port, "/healthz")).status == 200


async def test_stop_closes_the_port_and_idle_connections(probes: Probes) -> None:
    """After stop(), a connection that sent nothing is closed and new ones are refused."""
    control = ControlServer(
        registry=CollectorRegistry(),
        health=probes.health,
        ready=probes.ready,
        status=probes.status,
        port=0,
    )
    with pytest.raises(RuntimeError, match="not started"):
        _ = control.port
    await control.start()
    port = control.port
    assert port > 0
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    await asyncio.sleep(0.05)  # let the server accept it
    await asyncio.wait_for(control.stop(), timeout=2)
    assert await asyncio.wait_for(reader.read(), timeout=2) == b""
    writer.close()
    with pytest.raises(ConnectionRefusedError):
        await asyncio.open_connection("127.0.0.1", port)
