"""Serve /metrics, /healthz, /readyz and /status over a minimal HTTP/1.1 server on asyncio.

Four read-only routes do not justify a web framework as a dependency. The server reads one
bounded request head, answers, and closes the connection (``Connection: close``), so there is
no keep-alive, no body and no chunking to get wrong. Whatever a client sends, the worst it
gets is a 4xx; the server keeps serving the next connection.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from http import HTTPStatus

from prometheus_client import CollectorRegistry
from prometheus_client.exposition import CONTENT_TYPE_LATEST, generate_latest
from structlog.typing import FilteringBoundLogger

# A request head (request line and headers) larger than this is refused: our routes take no
# parameters, so a few KiB is generous.
MAX_HEAD_BYTES = 8192
# Time a client gets to send its request head, so a slow or idle one cannot hold a connection.
READ_TIMEOUT_SECONDS = 5.0
# After answering, what the client still sends (a body, the rest of an oversized head) is read
# and dropped for a moment before closing: closing a socket with unread input makes the kernel
# send a reset, which can destroy the response before the client has read it.
LINGER_SECONDS = 1.0
LINGER_BYTES = 64 * 1024
TEXT = "text/plain; charset=utf-8"
ALLOWED = ("GET", "HEAD")
REQUEST_LINE = re.compile(r"(?P<method>[!#$%&'*+\-.^_`|~0-9A-Za-z]+) (?P<target>\S+) HTTP/1\.[01]")


@dataclass(frozen=True, slots=True)
class Response:
    """What to answer: status, content type and body (left out for HEAD)."""

    status: HTTPStatus
    body: bytes = b""
    content_type: str = TEXT
    headers: Mapping[str, str] = field(default_factory=dict)


def _text(status: HTTPStatus, text: str) -> Response:
    """A plain-text response with a trailing newline."""
    return Response(status, f"{text}\n".encode())


class BadRequest(Exception):
    """The request head is not HTTP/1.x we understand; answered with ``status``."""

    def __init__(self, status: HTTPStatus, reason: str) -> None:
        super().__init__(reason)
        self.status = status


def parse_head(head: bytes) -> tuple[str, str]:
    """The method and path of a request head, or BadRequest."""
    try:
        text = head.decode("ascii")
    except UnicodeDecodeError:
        raise BadRequest(HTTPStatus.BAD_REQUEST, "request head is not ASCII") from None
    request_line, *headers = text.removesuffix("\r\n\r\n").split("\r\n")
    match = REQUEST_LINE.fullmatch(request_line)
    if match is None:
        raise BadRequest(HTTPStatus.BAD_REQUEST, "malformed request line")
    for header in headers:
        name, colon, _ = header.partition(":")
        if not colon or not name or name != name.strip():
            raise BadRequest(HTTPStatus.BAD_REQUEST, "malformed header")
    target = match["target"]
    if not target.startswith("/"):
        raise BadRequest(HTTPStatus.BAD_REQUEST, "only paths are accepted as request targets")
    return match["method"], target.split("?", 1)[0]


class CannotListen(OSError):
    """The control server could not bind its address: which one, and the system's reason."""

    def __init__(self, host: str, port: int, cause: OSError) -> None:
        reason = cause.strerror or str(cause)
        if cause.errno and reason.startswith("error while attempting"):  # asyncio's wording
            reason = os.strerror(cause.errno)  # names the address again: just the reason
        super().__init__(cause.errno, f"cannot listen on {host}:{port}: {reason}")
        self.host = host
        self.port = port

    def __str__(self) -> str:
        return str(self.strerror)


class ControlServer:
    """The daemon's HTTP endpoint for Prometheus, probes and a human-readable status."""

    def __init__(
        self,
        *,
        registry: CollectorRegistry,
        health: Callable[[], bool],
        ready: Callable[[], bool],
        status: Callable[[], Mapping[str, object]],
        host: str = "127.0.0.1",
        port: int = 9464,
        log: FilteringBoundLogger | None = None,
    ) -> None:
        self._registry = registry
        self._health = health
        self._ready = ready
        self._status = status
        self._host = host
        self._requested_port = port
        self._log = log
        self._server: asyncio.Server | None = None
        self._connections: set[asyncio.Task[object]] = set()
        self._routes: dict[str, Callable[[], Response]] = {
            "/metrics": self._metrics,
            "/healthz": self._healthz,
            "/readyz": self._readyz,
            "/status": self._status_json,
        }

    @property
    def port(self) -> int:
        """The port the server listens on (the one the OS picked when asked for port 0)."""
        if self._server is None or not self._server.sockets:
            raise RuntimeError("the control server is not started")
        port: int = self._server.sockets[0].getsockname()[1]
        return port

    async def start(self) -> None:
        """Listen on host:port; returns once the socket is bound (CannotListen if it cannot)."""
        if self._server is not None:
            raise RuntimeError("the control server is already started")
        try:
            self._server = await asyncio.start_server(
                self._handle, self._host, self._requested_port, limit=MAX_HEAD_BYTES
            )
        except OSError as exc:  # in use, not an address of this host, no permission
            raise CannotListen(self._host, self._requested_port, exc) from None

    async def stop(self) -> None:
        """Stop listening and close the connections still open."""
        server, self._server = self._server, None
        if server is None:
            return
        server.close()
        # close() only stops accepting; a client that connected and sent nothing would hold
        # its handler until READ_TIMEOUT_SECONDS, so handlers still running are cancelled.
        for task in list(self._connections):
            task.cancel()
        await server.wait_closed()

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """Answer one request on a fresh connection, then close it."""
        task = asyncio.current_task()
        if task is not None:
            self._connections.add(task)
        try:
            response, method = await self._respond(reader)
            await self._send(writer, response, head_only=method == "HEAD")
            await self._linger(reader, writer)
        except (ConnectionError, asyncio.IncompleteReadError):
            pass  # the client went away: nobody to answer
        finally:
            self._connections.discard(task)
            writer.close()
            with contextlib.suppress(ConnectionError):
                await writer.wait_closed()

    async def _respond(self, reader: asyncio.StreamReader) -> tuple[Response, str]:
        """Read the request head and produce the response and the method it answers."""
        try:
            async with asyncio.timeout(READ_TIMEOUT_SECONDS):
                head = await reader.readuntil(b"\r\n\r\n")
            method, path = parse_head(head)
        except TimeoutError:
            return _text(HTTPStatus.REQUEST_TIMEOUT, "request head not received in time"), ""
        except asyncio.LimitOverrunError:
            return _text(HTTPStatus.REQUEST_HEADER_FIELDS_TOO_LARGE, "request head too large"), ""
        except asyncio.IncompleteReadError as incomplete:
            if not incomplete.partial:
                raise  # a connection opened and closed without a request
            return _text(HTTPStatus.BAD_REQUEST, "incomplete request head"), ""
        except BadRequest as bad:
            return _text(bad.status, str(bad)), ""
        if method not in ALLOWED:
            allow = {"Allow": ", ".join(ALLOWED)}
            text = f"{method} not allowed\n".encode()
            return Response(HTTPStatus.METHOD_NOT_ALLOWED, text, headers=allow), method
        route = self._routes.get(path)
        if route is None:
            return _text(HTTPStatus.NOT_FOUND, f"no route {path}"), method
        try:
            return route(), method
        except Exception:  # a failing callable must not take the endpoint down with it
            if self._log is not None:
                self._log.exception("http.handler_failed", path=path)
            return _text(HTTPStatus.INTERNAL_SERVER_ERROR, "internal error"), method

    @staticmethod
    async def _send(writer: asyncio.StreamWriter, response: Response, *, head_only: bool) -> None:
        """Write the status line, headers and (unless HEAD) the body."""
        lines = [
            f"HTTP/1.1 {response.status.value} {response.status.phrase}",
            f"Content-Type: {response.content_type}",
            f"Content-Length: {len(response.body)}",
            "Connection: close",
            *(f"{name}: {value}" for name, value in response.headers.items()),
        ]
        writer.write(("\r\n".join(lines) + "\r\n\r\n").encode("latin-1"))
        if not head_only:
            writer.write(response.body)
        await writer.drain()

    @staticmethod
    async def _linger(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """Say we are done sending, then drop what the client still sends, for a bounded time."""
        if writer.can_write_eof():
            writer.write_eof()
        dropped = 0
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(LINGER_SECONDS):
                while dropped < LINGER_BYTES and (chunk := await reader.read(4096)):
                    dropped += len(chunk)

    def _metrics(self) -> Response:
        """The exposition of the registry in the Prometheus text format."""
        return Response(HTTPStatus.OK, generate_latest(self._registry), CONTENT_TYPE_LATEST)

    def _healthz(self) -> Response:
        """200 while the daemon's loop is alive, 503 when it is stuck or dead."""
        if self._health():
            return _text(HTTPStatus.OK, "ok")
        return _text(HTTPStatus.SERVICE_UNAVAILABLE, "unhealthy")

    def _readyz(self) -> Response:
        """200 once the daemon has a spec and has reconciled, 503 before."""
        if self._ready():
            return _text(HTTPStatus.OK, "ready")
        return _text(HTTPStatus.SERVICE_UNAVAILABLE, "not ready")

    def _status_json(self) -> Response:
        """The daemon's status as pretty JSON (sorted keys); unknown types as strings."""
        body = json.dumps(self._status(), sort_keys=True, indent=2, default=str) + "\n"
        return Response(HTTPStatus.OK, body.encode(), "application/json")
