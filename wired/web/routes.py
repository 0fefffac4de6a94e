"""The page's routes on the daemon's port: the page, its assets, its data, its stream, its edits.

``page_routes`` returns them for ``ControlServer(routes=...)``. Reads compute from what the
daemon holds; the writes are ``POST /api/edit`` (a pick) and ``POST /api/undo`` (the last
write undone), both guarded by ``EditPolicy`` (see ``wired.web.auth``) in ``_may_write``,
both previewed first (``POST /api/preview``, ``POST /api/undo/preview``: the diff and the
digest it applies to, nothing written), and made by ``wired.web.edit``. The live stream
(``/api/stream``, Server-Sent Events) sends the cell document once, then a delta at each change (see
``wired.web.delta``), checked every ``STREAM_TICK`` seconds, one computation per tick however
many pages are open; the browser's EventSource reconnects by itself after ``retry``
milliseconds, naming the last number it got (``Last-Event-ID``): it gets the delta it missed
if that is the latest, else the whole document. A page that read ``/api/cell`` first names
its version (``?since=EPOCH.SEQ``, the ``X-Wired-Version`` of that answer) the same way.
Assets carry an ``ETag`` (a browser's revalidation is a 304). ``/api/layouts`` keeps the
layouts pages computed (``GET ?keys=``, ``POST`` one: see ``wired.web.layouts``), so that a
browser that has none draws without starting ELK. At most
``MAX_STREAMS`` streams are open at once (each holds a connection and a task): one more is
429, so that a page opened in a loop cannot exhaust the daemon. Other sites' pages are
refused before any of these routes run (``wired.observability.guard``).
"""

from __future__ import annotations

import asyncio
import functools
import hashlib
import secrets
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

from aiohttp import web

from wired.model.compatible import candidates
from wired.model.desired import Ref
from wired.observability.http import STOPPING, Route, json_response, text
from wired.web.auth import EditPolicy
from wired.web.cell import CellSource, cell_document, short_type
from wired.web.delta import Sequence, Step
from wired.web.edit import Change, EditRefused, change, undo, write, write_undo
from wired.web.layout_file import LayoutFile
from wired.web.layouts import LayoutRefused, LayoutStore
from wired.web.ranking import ORDER, ranked

STREAM_TICK = 0.2
"""Seconds between looks at the cell for a stream: changes reach the page within this."""
KEEPALIVE_SECONDS = 15.0
"""A comment line this often keeps proxies and the browser from closing an idle stream."""
RETRY_MILLISECONDS = 1000
MAX_STREAMS = 32
"""Open streams at most: a control room's screens and a few laptops, with room to spare."""
STREAM_RETRY_AFTER_SECONDS = 5
ASSETS = {
    "page.js": "text/javascript",
    "layout.js": "text/javascript",
    "page.css": "text/css",
    "layout-worker.js": "text/javascript",  # ELK in a Web Worker
    "elk.bundled.js": "text/javascript",  # elkjs, vendored: see assets/ELK.md
    "ELK-LICENSE.md": "text/markdown",
}
NAME_LIMIT = 64
LAYOUT_KEYS = 64
"""Layouts asked for at most in one GET (a page asks for the shapes it lacks, in batches)."""

Emit = Callable[..., object]


@functools.cache
def _asset(name: str) -> bytes:
    return resources.files("wired.web").joinpath("assets", name).read_bytes()


@functools.cache
def _etag(name: str) -> str:
    """The asset's validator: a browser asks again (no-cache) and gets 304 if unchanged, so
    it keeps its compiled copy of the scripts (ELK's 1.6 MB among them)."""
    return '"' + hashlib.sha256(_asset(name)).hexdigest()[:20] + '"'


def _ref(value: object, field: str) -> Ref:
    if not isinstance(value, str) or value.count("/") != 1 or not all(value.split("/")):
        raise web.HTTPBadRequest(text=f"{field} must be SERVER/CapabilityId\n")
    server, capability = value.split("/")
    return Ref(server, capability)


async def _request(request: web.Request, what: str) -> tuple[dict[str, Any], str]:
    """The JSON object of an editor's request (``what``: a pick, an undo) and the digest of
    the spec it names; 415 or 400 saying what is wrong."""
    if request.content_type != "application/json":
        raise web.HTTPUnsupportedMediaType(text=f"send the {what} as application/json\n")
    try:
        body = await request.json()
    except ValueError:
        raise web.HTTPBadRequest(text="the body is not JSON\n") from None
    if not isinstance(body, dict):
        raise web.HTTPBadRequest(text="the body must be a JSON object\n")
    digest = body.get("digest")
    if not isinstance(digest, str):
        raise web.HTTPBadRequest(text="digest: the spec digest the page saw is required\n")
    return body, digest


def _seq_of(header: str | None, *, epoch: str) -> int | None:
    """The version a reconnecting page holds (its ``Last-Event-ID``), if of this process."""
    held_epoch, _, seq = (header or "").partition(".")
    if held_epoch != epoch or not seq.isdigit():
        return None
    return int(seq)


def _gone(request: web.Request) -> bool:
    """Whether the client of ``request`` has closed its connection."""
    transport = request.transport
    return transport is None or transport.is_closing()


class Page:
    """The handlers, over one daemon's source of data, edit policy and spec file."""

    def __init__(
        self,
        *,
        source: CellSource,
        policy: EditPolicy,
        spec_path: Path,
        emit: Emit,
        layouts: LayoutStore,
        layout_file: LayoutFile | None = None,
        max_streams: int = MAX_STREAMS,
    ) -> None:
        self.source = source
        self.layouts = layouts
        self.layout_file = layout_file
        self.policy = policy
        self.spec_path = spec_path
        self.emit = emit
        self.max_streams = max_streams
        self.streams = 0
        """Streams open now."""
        self._lock = asyncio.Lock()
        self._sequence = Sequence(self.document)
        self._computed_at = float("-inf")
        self._epoch = secrets.token_hex(4)
        """Names this process in event ids: a page that held another daemon's numbers resyncs."""

    def document(self) -> dict[str, Any]:
        """The cell document now."""
        return cell_document(self.source, edit=self.policy.describe())

    def _step(self) -> Step:
        """The numbered document, computed at most once per tick."""
        now = time.monotonic()
        last = self._sequence.last
        if last is None or now - self._computed_at >= STREAM_TICK:
            last = self._sequence.advance()
            self._computed_at = now
        return last

    async def index(self, request: web.Request) -> web.Response:
        """The page."""
        return web.Response(body=_asset("index.html"), content_type="text/html", charset="utf-8")

    async def asset(self, request: web.Request) -> web.Response:
        """One of the page's files (scripts, styles): shipped in the wheel, no CDN."""
        name = request.match_info["name"]
        if name not in ASSETS:
            return text(404, f"no route {request.path}")
        headers = {"Cache-Control": "no-cache", "ETag": _etag(name)}
        if request.headers.get("If-None-Match") == headers["ETag"]:
            return web.Response(status=304, headers=headers)
        return web.Response(
            body=_asset(name), content_type=ASSETS[name], charset="utf-8", headers=headers
        )

    async def cell(self, request: web.Request) -> web.Response:
        """The cell as the daemon holds it, with the number of its version (``seq``); its
        ``X-Wired-Version`` (``EPOCH.SEQ``) is what ``/api/stream?since=`` takes."""
        step = self._step()
        return web.Response(
            text=step.body,
            content_type="application/json",
            headers={"X-Wired-Version": f"{self._epoch}.{step.seq}"},
        )

    async def stream(self, request: web.Request) -> web.StreamResponse:
        """The cell document each time it changes, as Server-Sent Events."""
        if self.streams >= self.max_streams:
            return text(
                429,
                f"{self.max_streams} pages already follow the cell live, the most this daemon"
                " serves at once: close one",
                headers={"Retry-After": str(STREAM_RETRY_AFTER_SECONDS)},
            )
        self.streams += 1
        try:
            return await self._stream(request)
        finally:
            self.streams -= 1

    async def _stream(self, request: web.Request) -> web.StreamResponse:
        response = web.StreamResponse(
            headers={
                "Content-Type": "text/event-stream",
                "Cache-Control": "no-store",
                "X-Accel-Buffering": "no",
            }
        )
        await response.prepare(request)
        await response.write(f"retry: {RETRY_MILLISECONDS}\n\n".encode())
        stopping = request.app[STOPPING]
        # The version the page holds: the last event it got (a browser's reconnect), else
        # the one of the /api/cell it read first (the page fetches it with its scripts).
        since = request.headers.get("Last-Event-ID") or request.query.get("since")
        held = _seq_of(since, epoch=self._epoch)
        quiet_since = time.monotonic()
        # A closed tab ends its stream within a tick (not at the next write): it frees its
        # place under MAX_STREAMS.
        while not stopping.is_set() and not _gone(request):
            step = self._step()
            if step.seq != held:
                # The deltas since the version the page holds, else the whole document.
                missed = self._sequence.since(held)
                if missed is None:
                    text = f"id: {self._epoch}.{step.seq}\nevent: cell\ndata: {step.body}\n\n"
                else:
                    base = held or 0
                    text = "".join(
                        f"id: {self._epoch}.{base + n}\nevent: delta\ndata: {data}\n\n"
                        for n, data in enumerate(missed, start=1)
                    )
                await response.write(text.encode())
                held, quiet_since = step.seq, time.monotonic()
            elif time.monotonic() - quiet_since > KEEPALIVE_SECONDS:
                await response.write(b": keep-alive\n\n")
                quiet_since = time.monotonic()
            try:
                async with asyncio.timeout(STREAM_TICK):
                    await stopping.wait()
            except TimeoutError:
                pass
        return response

    async def kept_layouts(self, request: web.Request) -> web.Response:
        """The layouts kept for the shapes ``?keys=K1,K2`` names (those kept; none is 200)."""
        keys = [k for k in request.query.get("keys", "").split(",") if k][:LAYOUT_KEYS]
        found = {k: entry for k in keys if (entry := self.layouts.get(k)) is not None}
        return json_response({"layouts": found})

    async def keep_layout(self, request: web.Request) -> web.Response:
        """Keep the layout a page computed (``{"shape": ELK's graph as JSON text, "layout":
        ...}``) if it draws its graph: 201 kept, 200 kept already, 422 saying why not."""
        if request.content_type != "application/json":
            raise web.HTTPUnsupportedMediaType(text="send the layout as application/json\n")
        try:
            body = await request.json()
        except ValueError:
            raise web.HTTPBadRequest(text="the body is not JSON\n") from None
        if not isinstance(body, dict) or not isinstance(body.get("shape"), str):
            raise web.HTTPBadRequest(text="shape: ELK's graph, as JSON text, is required\n")
        layout = body.get("layout")
        if not isinstance(layout, dict):
            raise web.HTTPBadRequest(text="layout: ELK's answer, as the page keeps it\n")
        try:
            key, new = self.layouts.put(body["shape"], layout)
        except LayoutRefused as refused:
            return text(422, f"this layout is not kept: {refused}")
        if new and self.layout_file is not None:
            await self.layout_file.save(self.layouts)
        return json_response({"key": key}, status=201 if new else 200)

    async def candidates(self, request: web.Request) -> web.Response:
        """The compatible providers of a required capability, best first."""
        consumer = _ref(request.query.get("required"), "required")
        desired, report = self.source.desired(), self.source.report()
        if desired is None or report is None:
            return text(503, "the daemon has not reconciled yet")
        actual = report.after or report.actual
        facts = actual.capabilities.get(consumer)
        if facts is None or facts.provided:
            return text(404, f"{consumer} is not a required capability of the cell")
        current = next(
            (w.provider for w in desired.wires_naming(consumer) if w.consumer == consumer), None
        )
        return json_response(
            {
                "required": str(consumer),
                "type": facts.type,
                "typeName": short_type(facts.type),
                "desired": str(current) if current else None,
                "order": ORDER,
                "candidates": ranked(desired, actual, consumer),
            }
        )

    async def _pick(self, request: web.Request) -> tuple[Ref, Ref, str, dict[str, Any]]:
        """The (required, provider, digest) of a JSON pick request, and its body."""
        body, digest = await _request(request, "pick")
        required = _ref(body.get("required"), "required")
        provider = _ref(body.get("provider"), "provider")
        desired, report = self.source.desired(), self.source.report()
        if desired is not None and report is not None:
            actual = report.after or report.actual
            facts = actual.capabilities.get(required)
            if facts is None or facts.provided:
                raise web.HTTPUnprocessableEntity(
                    text=f"{required} is not a required capability of the cell\n"
                )
            offered = {c.provider for c in candidates(desired, actual, required)}
            if provider not in offered:
                raise web.HTTPUnprocessableEntity(
                    text=f"{provider} is not a compatible provider with room for {required}\n"
                )
        return required, provider, digest, body

    async def preview(self, request: web.Request) -> web.Response:
        """The spec change of a pick, as a diff and the whole new YAML (nothing written)."""
        required, provider, digest, _ = await self._pick(request)
        try:
            edit = change(
                self.spec_path, required=str(required), provider=str(provider), digest=digest
            )
        except EditRefused as refused:
            return text(refused.status, str(refused))
        return json_response(
            {
                "diff": edit.diff,
                "yaml": edit.text,
                "digest": edit.digest,
                "base": edit.base,
                "previous": edit.previous,
                "edit": self.policy.describe(),
            }
        )

    def _may_write(self, request: web.Request) -> web.Response | None:
        """The refusal of a write (``--allow-edit`` off, no token or a wrong one), or None."""
        if not self.policy.allowed:
            return text(
                403,
                "editing is off: start wired run with --allow-edit, or copy the YAML"
                " into the spec yourself",
            )
        if not self.policy.accepts(request.headers.get("Authorization")):
            return text(
                401,
                "an edit needs the token (Authorization: Bearer): the one in --edit-token-file,"
                " or open the link with the token that wired run printed at start",
                headers={"WWW-Authenticate": 'Bearer realm="wired"'},
            )
        return None

    async def edit(self, request: web.Request) -> web.Response:
        """Write a pick into the spec file (``--allow-edit`` and the bearer token)."""
        if (refusal := self._may_write(request)) is not None:
            return refusal
        required, provider, digest, body = await self._pick(request)
        by = str(body.get("by") or "anonymous")[:NAME_LIMIT]
        peer = request.remote or "unknown"
        async with self._lock:  # two edits at once: the second sees the first's digest
            try:
                edit = change(
                    self.spec_path, required=str(required), provider=str(provider), digest=digest
                )
            except EditRefused as refused:
                return text(refused.status, str(refused))
            await asyncio.to_thread(write, self.spec_path, edit)
        self.emit(
            "spec.edited",
            key=f"spec.edit:{required}",
            required=str(required),
            provided=str(provider),
            previous=edit.previous,
            by=by,
            peer=peer,
            authenticated="token",
            digest=edit.digest,
            path=str(self.spec_path),
        )
        return json_response(
            {"digest": edit.digest, "base": edit.base, "diff": edit.diff, "previous": edit.previous}
        )

    def _undo(self, digest: str) -> Change | web.Response:
        try:
            return undo(self.spec_path, digest=digest)
        except EditRefused as refused:
            return text(refused.status, str(refused))

    async def undo_preview(self, request: web.Request) -> web.Response:
        """The undo of the page's last write, as a diff (nothing written)."""
        _, digest = await _request(request, "undo")
        edit = self._undo(digest)
        if isinstance(edit, web.Response):
            return edit
        return json_response(
            {
                "diff": edit.diff,
                "yaml": edit.text,
                "digest": edit.digest,
                "base": edit.base,
                "edit": self.policy.describe(),
            }
        )

    async def undo(self, request: web.Request) -> web.Response:
        """Restore the spec as it was before the page's last write (as ``edit`` is guarded)."""
        if (refusal := self._may_write(request)) is not None:
            return refusal
        body, digest = await _request(request, "undo")
        by = str(body.get("by") or "anonymous")[:NAME_LIMIT]
        async with self._lock:
            edit = self._undo(digest)
            if isinstance(edit, web.Response):
                return edit
            await asyncio.to_thread(write_undo, self.spec_path, edit)
        self.emit(
            "spec.undone",
            key="spec.undo",
            by=by,
            peer=request.remote or "unknown",
            authenticated="token",
            digest=edit.digest,
            replaced=edit.base,
            path=str(self.spec_path),
        )
        return json_response({"digest": edit.digest, "base": edit.base, "diff": edit.diff})


def page_routes(
    *,
    source: CellSource,
    policy: EditPolicy,
    spec_path: Path,
    emit: Emit,
    layouts: LayoutStore | None = None,
    layout_file: LayoutFile | None = None,
    max_streams: int = MAX_STREAMS,
) -> list[Route]:
    """The page's routes, for ``ControlServer(routes=...)``; ``layouts``: where the pages'
    layouts are kept (a new, empty store when not given), ``layout_file``: where they are
    saved as they come (none: in memory only)."""
    page = Page(
        source=source,
        policy=policy,
        spec_path=spec_path,
        emit=emit,
        layouts=LayoutStore() if layouts is None else layouts,
        layout_file=layout_file,
        max_streams=max_streams,
    )
    return [
        Route("GET", "/", page.index, "the operator's page: the cell, live"),
        Route("GET", "/assets/{name}", page.asset, "the page's scripts and styles"),
        Route("GET", "/api/cell", page.cell, "the cell as the daemon holds it (the page's data)"),
        Route(
            "GET",
            "/api/stream",
            page.stream,
            "Server-Sent Events: the cell, then a numbered delta on each change",
        ),
        Route(
            "GET",
            "/api/layouts",
            page.kept_layouts,
            "?keys=K1,K2: the layouts pages computed for these shapes, kept",
        ),
        Route(
            "POST",
            "/api/layouts",
            page.keep_layout,
            "keep a layout the page computed, if it draws its graph (no token: no spec change)",
        ),
        Route(
            "GET",
            "/api/candidates",
            page.candidates,
            "?required=SERVER/Id: compatible providers, best first",
        ),
        Route("POST", "/api/preview", page.preview, "a pick's change to the spec, as a diff"),
        Route(
            "POST",
            "/api/edit",
            page.edit,
            "write a pick into the spec (--allow-edit; the bearer token)",
        ),
        Route(
            "POST",
            "/api/undo/preview",
            page.undo_preview,
            "the undo of the page's last write, as a diff",
        ),
        Route(
            "POST",
            "/api/undo",
            page.undo,
            "restore the spec kept before the page's last write (--allow-edit; the token)",
        ),
    ]
