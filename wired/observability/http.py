"""The daemon's HTTP port on aiohttp: /metrics, /healthz, /readyz, /status, /api, and more routes.

The hand-written HTTP/1.1 server this replaces answered four read-only routes; the operator's
page (``wired.web``) needs a body on some requests, a stream of updates and static assets, so
the port runs on aiohttp (why aiohttp: ``docs/operations.md``, "The page"). This module owns
the server and the routes every daemon has; ``routes=`` adds others (the page's), each with a
one-line summary that ``/api`` lists for machines.

Rules it keeps: a request that does not name the daemon as it is known (``Host``), or comes
from another site's page (``Origin``, ``Sec-Fetch-Site``), is 403 before routing, on every
route (``wired.observability.guard``); every answer carries the security headers and a
``Server`` without versions; a failing callable is a 500 and serving goes on; a path outside
the routes is 404 ``no route PATH``; a request body over ``MAX_BODY_BYTES`` is 413 before a
handler runs; a busy port is one ``CannotListen`` naming the address and the system's
reason. Nothing here blocks the event loop: every handler computes from what the daemon
already holds.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
from collections.abc import Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass

from aiohttp import web
from prometheus_client import CollectorRegistry
from prometheus_client.exposition import CONTENT_TYPE_LATEST, choose_encoder, generate_latest
from structlog.typing import FilteringBoundLogger

from wired.observability.guard import SECURITY_HEADERS, SERVER, AllowedHosts, cross_site_refusal

# A request body larger than this is refused (413): the only bodies are the page's edit
# requests, a few hundred bytes of JSON.
MAX_BODY_BYTES = 64 * 1024
# aiohttp's own bounds on a request head: a request line or a header beyond this is a 400.
MAX_LINE_BYTES = 8190
# How long stop() waits for handlers still running (a page's update stream ends at once).
SHUTDOWN_SECONDS = 1.0
TEXT = "text/plain"

# aiohttp logs every malformed request it answers 400 (a port scan, a TLS hello) as an ERROR
# with a traceback. The client got its answer; the daemon's log is for the cell. Our own
# handlers' failures are logged as http.handler_failed.
PROTOCOL_LOG = logging.getLogger("wired.http.protocol")
PROTOCOL_LOG.setLevel(logging.CRITICAL)

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]
STOPPING: web.AppKey[asyncio.Event] = web.AppKey("stopping", asyncio.Event)
"""Set when the server stops: long-lived handlers (event streams) end on it."""


@dataclass(frozen=True, slots=True)
class Route:
    """One route of the port: method, path, handler, and what it is for (listed by /api)."""

    method: str
    path: str
    handler: Handler
    summary: str


def text(status: int, body: str, *, headers: Mapping[str, str] | None = None) -> web.Response:
    """A plain-text response with a trailing newline."""
    return web.Response(
        status=status, text=f"{body}\n", content_type=TEXT, headers=dict(headers or {})
    )


def json_response(document: object, *, status: int = 200, pretty: bool = True) -> web.Response:
    """``document`` as JSON with sorted keys, pretty (indent 2) or compact; unknown types
    as strings."""
    if pretty:
        body = json.dumps(document, sort_keys=True, indent=2, default=str)
    else:  # CPython's C encoder: about 5x faster than an indented document
        body = json.dumps(document, sort_keys=True, separators=(",", ":"), default=str)
    return web.Response(status=status, body=f"{body}\n".encode(), content_type="application/json")


TERMINAL_CLIENTS = ("curl/", "wget/", "httpie/")
"""User agents of people at a terminal, who read the JSON as it comes (lower case)."""


def wants_pretty(request: web.BaseRequest) -> bool:
    """Whether a large document is indented for its reader: asked for (``?pretty``, not
    ``=false`` or ``=0``) or a person's terminal tool asks, as the Kubernetes API server
    does. Programs polling get compact JSON: a document of a 200-server status's shape
    took 20 ms to indent on the development machine, 4 ms compact."""
    if "pretty" in request.query:
        return request.query["pretty"].lower() not in {"0", "false", "no"}
    agent = request.headers.get("User-Agent", "").lower()
    return agent.startswith(TERMINAL_CLIENTS)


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
    """The daemon's HTTP endpoint for Prometheus, probes, status, and the routes given."""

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
        routes: Sequence[Route] = (),
        allowed_hosts: Sequence[str] = (),
    ) -> None:
        """``allowed_hosts``: the names beyond the address (``--allowed-host``; BadHost if one
        is not a host name)."""
        self._allowed = AllowedHosts.of(allowed_hosts)
        self._registry = registry
        self._health = health
        self._ready = ready
        self._status = status
        self._host = host
        self._requested_port = port
        self._log = log
        self._runner: web.AppRunner | None = None
        self._port = 0
        self.routes: tuple[Route, ...] = (
            Route("GET", "/metrics", self._metrics, "Prometheus exposition of the registry"),
            Route("GET", "/healthz", self._healthz, "200 while the loop is alive, 503 if not"),
            Route("GET", "/readyz", self._readyz, "200 once a spec is held and reconciled"),
            Route("GET", "/status", self._status_json, "the status document (conditions)"),
            Route("GET", "/api", self._index, "this list of routes, as JSON"),
            *routes,
        )

    @property
    def host(self) -> str:
        """The address the server listens on."""
        return self._host

    @property
    def port(self) -> int:
        """The port the server listens on (the one the OS picked when asked for port 0)."""
        if self._runner is None:
            raise RuntimeError("the control server is not started")
        return self._port

    def application(self) -> web.Application:
        """The aiohttp application of these routes (tests drive it without a socket)."""
        app = web.Application(
            client_max_size=MAX_BODY_BYTES, middlewares=[self._refuse_other_sites, self._guard]
        )
        app[STOPPING] = asyncio.Event()
        app.on_response_prepare.append(_secure)

        async def stopping(app: web.Application) -> None:
            app[STOPPING].set()

        app.on_shutdown.append(stopping)
        for route in self.routes:
            if route.method == "GET":
                app.router.add_get(route.path, route.handler)
            else:
                app.router.add_route(route.method, route.path, route.handler)
        return app

    async def start(self) -> None:
        """Listen on host:port; returns once the socket is bound (CannotListen if it cannot)."""
        if self._runner is not None:
            raise RuntimeError("the control server is already started")
        runner = web.AppRunner(
            self.application(),
            access_log=None,
            logger=PROTOCOL_LOG,
            shutdown_timeout=SHUTDOWN_SECONDS,
            max_line_size=MAX_LINE_BYTES,
            max_field_size=MAX_LINE_BYTES,
        )
        await runner.setup()
        site = web.TCPSite(runner, self._host, self._requested_port, reuse_address=True)
        try:
            await site.start()
        except OSError as exc:  # in use, not an address of this host, no permission
            await runner.cleanup()
            raise CannotListen(self._host, self._requested_port, exc) from None
        self._runner = runner
        self._port = int(runner.addresses[0][1])

    async def stop(self) -> None:
        """Stop listening, end the streams and close the connections still open."""
        runner, self._runner = self._runner, None
        if runner is not None:
            await runner.cleanup()

    @web.middleware
    async def _refuse_other_sites(
        self, request: web.Request, handler: Handler
    ) -> web.StreamResponse:
        """A foreign Host, a foreign Origin or another site's fetch is 403, on every path."""
        sockname = request.transport.get_extra_info("sockname") if request.transport else None
        if not sockname:
            return text(403, "the connection is gone")
        local = (str(sockname[0]), int(sockname[1]))
        refusal = self._allowed.host_refusal(request.headers.get("Host"), local=local)
        if refusal is None:
            refusal = cross_site_refusal(request.method, request.headers)
        origin = request.headers.get("Origin")
        if refusal is None and origin is not None:
            refusal = self._allowed.origin_refusal(origin, local=local)
        if refusal is not None:
            return text(403, refusal)
        return await handler(request)

    @web.middleware
    async def _guard(self, request: web.Request, handler: Handler) -> web.StreamResponse:
        """Bodies over the limit are 413, unknown paths 404, a failing handler 500."""
        length = request.content_length
        if length is not None and length > MAX_BODY_BYTES:
            return text(413, f"request body over {MAX_BODY_BYTES} bytes")
        try:
            return await handler(request)
        except web.HTTPNotFound:
            return text(404, f"no route {request.path}")
        except web.HTTPMethodNotAllowed as refused:
            allow = {"Allow": refused.headers.get("Allow", "")}
            return text(405, f"{request.method} not allowed", headers=allow)
        except web.HTTPRequestEntityTooLarge:
            return text(413, f"request body over {MAX_BODY_BYTES} bytes")
        except (web.HTTPException, ConnectionError):
            raise
        except Exception:  # a failing callable must not take the endpoint down with it
            if self._log is not None:
                self._log.exception("http.handler_failed", path=request.path)
            return text(500, "internal error")

    async def _metrics(self, request: web.Request) -> web.Response:
        """The exposition of the registry: the text format, or OpenMetrics when asked for."""
        accept = request.headers.get("Accept", "")
        if "application/openmetrics-text" in accept:
            encoder, content_type = choose_encoder(accept)
            return web.Response(
                body=encoder(self._registry), headers={"Content-Type": content_type}
            )
        body = generate_latest(self._registry)
        return web.Response(body=body, headers={"Content-Type": CONTENT_TYPE_LATEST})

    async def _healthz(self, request: web.Request) -> web.Response:
        """200 while the daemon's loop is alive, 503 when it is stuck or dead."""
        return text(200, "ok") if self._health() else text(503, "unhealthy")

    async def _readyz(self, request: web.Request) -> web.Response:
        """200 once the daemon has a spec and has reconciled, 503 before."""
        return text(200, "ready") if self._ready() else text(503, "not ready")

    async def _status_json(self, request: web.Request) -> web.Response:
        """The daemon's status as JSON (sorted keys; indented for a person, see
        ``wants_pretty``); unknown types as strings."""
        return json_response(self._status(), pretty=wants_pretty(request))

    async def _index(self, request: web.Request) -> web.Response:
        """Every route with its method and summary."""
        return json_response(
            {
                "routes": [
                    {"method": r.method, "path": r.path, "summary": r.summary} for r in self.routes
                ]
            }
        )


async def _secure(request: web.Request, response: web.StreamResponse) -> None:
    """The security headers on every answer; nothing an answer may cache unless it says so."""
    response.headers.update(SECURITY_HEADERS)
    response.headers["Server"] = SERVER
    response.headers.setdefault("Cache-Control", "no-store")
