"""The control server (aiohttp) on loopback: routes, probes, status JSON, refusals."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, field

import pytest
from aiohttp import web
from prometheus_client import CollectorRegistry
from prometheus_client.exposition import CONTENT_TYPE_LATEST
from prometheus_client.parser import text_string_to_metric_families

from wired.observability.http import MAX_BODY_BYTES, MAX_LINE_BYTES, ControlServer, Route, text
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
    head = f"{method} {path} HTTP/1.1\r\nHost: localhost:{port}\r\nConnection: close\r\n\r\n"
    return await exchange(port, head.encode())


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


async def test_status_is_sorted_json_indented_for_people(
    server: ControlServer, probes: Probes
) -> None:
    """/status is the status mapping as JSON with sorted keys: compact for a program,
    indented by 2 for curl, wget or ``?pretty``, compact again for ``?pretty=false``."""
    compact = json.dumps(probes.doc, sort_keys=True, separators=(",", ":")) + "\n"
    indented = json.dumps(probes.doc, sort_keys=True, indent=2) + "\n"
    reply = await get(server.port, "/status")
    assert reply.status == 200
    assert reply.headers["content-type"] == "application/json"
    assert json.loads(reply.body) == probes.doc
    assert reply.body.decode() == compact
    for agent in ("curl/8.5.0", "Wget/1.21.4"):
        head = (
            f"GET /status HTTP/1.1\r\nHost: localhost:{server.port}\r\n"
            f"User-Agent: {agent}\r\nConnection: close\r\n\r\n"
        )
        assert (await exchange(server.port, head.encode())).body.decode() == indented, agent
    assert (await get(server.port, "/status?pretty")).body.decode() == indented
    assert (await get(server.port, "/status?pretty=false")).body.decode() == compact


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
    """POST on a read-only route is 405 naming the allowed methods."""
    raw = (
        f"POST /metrics HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\nConnection: close\r\n"
        "Content-Length: 2\r\n\r\nhi"
    ).encode()
    reply = await exchange(server.port, raw)
    assert reply.status == 405
    assert set(reply.headers["allow"].replace(" ", "").split(",")) == {"GET", "HEAD"}


@pytest.mark.parametrize(
    "raw",
    [
        b"garbage\r\n\r\n",
        b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03\r\n\r\n",
        b"GET /metrics HTTP/1.1\r\nno colon here\r\n\r\n",
    ],
    ids=["words", "tls", "bad-header"],
)
async def test_malformed_request_is_400_and_serving_goes_on(
    server: ControlServer, raw: bytes
) -> None:
    """Garbage gets 400, and the server answers the next request normally."""
    assert (await exchange(server.port, raw)).status == 400
    assert (await get(server.port, "/healthz")).status == 200


async def test_oversized_request_head_is_refused(server: ControlServer) -> None:
    """A header beyond the size bound is answered 4xx and serving goes on."""
    huge = b"GET /metrics HTTP/1.1\r\nX-Pad: " + b"a" * (MAX_LINE_BYTES * 2) + b"\r\n\r\n"
    assert 400 <= (await exchange(server.port, huge)).status < 500
    assert (await get(server.port, "/healthz")).status == 200


async def test_a_body_over_the_limit_is_413(server: ControlServer) -> None:
    """A request announcing a body over MAX_BODY_BYTES is refused before any handler runs."""
    raw = (
        f"POST /status HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\nConnection: close\r\n"
        f"Content-Length: {MAX_BODY_BYTES + 1}\r\n\r\n"
    ).encode()
    reader, writer = await asyncio.open_connection("127.0.0.1", server.port)
    try:
        writer.write(raw + b"x" * 1024)
        head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), timeout=5)
    finally:
        writer.close()
    assert head.split()[1] == b"413"


async def test_a_stalled_client_does_not_hold_up_others(server: ControlServer) -> None:
    """A client that sends part of a head and waits does not stop others being answered."""
    _, writer = await asyncio.open_connection("127.0.0.1", server.port)
    writer.write(b"GET /metr")
    await writer.drain()
    try:
        assert (await get(server.port, "/healthz")).status == 200
    finally:
        writer.close()


async def test_api_lists_every_route_with_its_summary(probes: Probes) -> None:
    """/api lists the built-in routes and the ones given, each with method and summary."""

    async def hello(request: web.Request) -> web.Response:
        return text(200, "hello")

    control = ControlServer(
        registry=CollectorRegistry(),
        health=probes.health,
        ready=probes.ready,
        status=probes.status,
        port=0,
        routes=[Route("GET", "/hello", hello, "says hello")],
    )
    await control.start()
    try:
        reply = await get(control.port, "/api")
        assert reply.status == 200
        paths = {r["path"]: r for r in json.loads(reply.body)["routes"]}
        assert {"/metrics", "/healthz", "/readyz", "/status", "/api", "/hello"} <= set(paths)
        assert paths["/hello"]["summary"] == "says hello"
        assert (await get(control.port, "/hello")).body == b"hello\n"
    finally:
        await control.stop()


async def test_a_busy_port_is_one_clear_error(server: ControlServer, probes: Probes) -> None:
    """A second server on a port in use raises CannotListen naming the address and reason."""
    from wired.observability.http import CannotListen

    other = ControlServer(
        registry=CollectorRegistry(),
        health=probes.health,
        ready=probes.ready,
        status=probes.status,
        port=server.port,
    )
    with pytest.raises(CannotListen) as caught:
        await other.start()
    assert str(caught.value) == f"cannot listen on 127.0.0.1:{server.port}: Address already in use"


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
