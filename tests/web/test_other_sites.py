"""The port against other sites without a browser: foreign Hosts and Origins, tokens, headers,
bounds (issue 26). The browser's side is in ``test_other_sites_in_browser.py``."""

from __future__ import annotations

import re
from collections.abc import AsyncIterator
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
from aiohttp.test_utils import TestClient, TestServer

from tests.web.test_routes import LAB_LAYOUT, SPEC, Fixture, _report, pick
from wired.observability.guard import CONTENT_SECURITY_POLICY
from wired.observability.http import MAX_BODY_BYTES
from wired.web import EditPolicy, edit_policy

REBIND = "rebind.attacker.example"
PROXY = "wired.plant.example"


class Served:
    """A page (``wired run --allow-edit`` on loopback, its token made at start) on a port."""

    def __init__(self, page: Fixture, client: TestClient[Any, Any], policy: EditPolicy) -> None:
        self.page = page
        self.client = client
        self.policy = policy
        self.port = int(client.port or 0)

    @property
    def bearer(self) -> dict[str, str]:
        """The header the page sends with each edit."""
        return {"Authorization": f"Bearer {self.policy.token}"}

    def rebinding(self, **more: str) -> dict[str, str]:
        """The headers of a browser after a DNS rebinding: the attacker's name, as its origin."""
        return {"Host": f"{REBIND}:{self.port}", "Origin": f"http://{REBIND}:{self.port}", **more}

    def unchanged(self) -> bool:
        """The spec file is as written and no edit was emitted."""
        return self.page.spec.read_text() == SPEC and not self.page.emitted


async def _serve(tmp_path: Path, **fixture: Any) -> Served:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    policy = edit_policy(host="127.0.0.1", allow_edit=True, token_file=None)
    page = Fixture(spec, await _report(), policy, **fixture)
    client: TestClient[Any, Any] = TestClient(TestServer(page.control.application()))
    await client.start_server()
    return Served(page, client, policy)


@pytest.fixture
async def served(tmp_path: Path) -> AsyncIterator[Served]:
    """``wired run --allow-edit`` on loopback: the default names only."""
    it = await _serve(tmp_path)
    yield it
    await it.client.close()


def requests(served: Served) -> list[tuple[str, str, dict[str, object]]]:
    """One request for every route of the port (and a path outside them)."""
    body = {"json": pick(served.page)}
    paths = {"/assets/{name}": "/assets/page.js", "/api/candidates": "/api/candidates"}
    return [
        (route.method, paths.get(route.path, route.path), body if route.method == "POST" else {})
        for route in served.page.control.routes
    ] + [("GET", "/nowhere", {})]


async def test_every_route_refuses_a_foreign_host(served: Served) -> None:
    """Each route, the stream and the probes included, is 403 to a rebinding name, naming the
    option; with the token too; the spec is unchanged."""
    seen = set()
    for method, path, body in requests(served):
        for headers in (served.rebinding(), served.rebinding(**served.bearer)):
            reply = await served.client.request(method, path, headers=headers, **body)
            assert reply.status == 403, (method, path)
            assert "--allowed-host" in await reply.text()
            seen.add(path)
    assert {"/", "/metrics", "/healthz", "/readyz", "/status", "/api/stream", "/api/edit"} <= seen
    assert served.unchanged()


async def test_the_rebinding_requests_of_the_issue_are_refused_and_change_nothing(
    served: Served,
) -> None:
    """GET /api/cell, /api/candidates and POST /api/edit as a rebound browser sends them: 403,
    the spec file unchanged, no spec.edited event."""
    cell = await served.client.get("/api/cell", headers=served.rebinding())
    candidates = await served.client.get(
        "/api/candidates", params={"required": "t1/SOUTH_CLIENT"}, headers=served.rebinding()
    )
    edit = await served.client.post("/api/edit", json=pick(served.page), headers=served.rebinding())
    assert (cell.status, candidates.status, edit.status) == (403, 403, 403)
    assert served.page.digest not in await cell.text()
    assert served.unchanged()


async def test_a_rebound_page_cannot_give_the_daemon_a_layout(served: Served) -> None:
    """POST /api/layouts as a rebound browser sends it: 403, nothing kept (a page's own post
    needs no token: see test_routes.py)."""
    posted = await served.client.post("/api/layouts", json=LAB_LAYOUT, headers=served.rebinding())
    assert posted.status == 403
    assert len(served.page.layouts) == 0


async def test_an_edit_on_loopback_without_the_token_or_with_a_wrong_one_is_refused(
    served: Served,
) -> None:
    """On loopback, from the page's own origin: no token or a wrong one is 401, the spec
    unchanged; the token made at start writes it."""
    own = {"Origin": f"http://127.0.0.1:{served.port}"}
    missing = await served.client.post("/api/edit", json=pick(served.page), headers=own)
    wrong = await served.client.post(
        "/api/edit", json=pick(served.page), headers={**own, "Authorization": "Bearer nope"}
    )
    assert (missing.status, wrong.status) == (401, 401)
    assert "token" in await missing.text()
    assert served.unchanged()
    right = await served.client.post(
        "/api/edit", json=pick(served.page), headers={**own, **served.bearer}
    )
    assert right.status == 200, await right.text()
    assert served.page.emitted[0]["authenticated"] == "token"


async def test_an_origin_is_never_compared_with_the_requests_own_host(served: Served) -> None:
    """Host and Origin both the attacker's (they agree) is refused; Origin of another port or
    "null" too, with the right Host and the token."""
    port = served.port
    for origin in (f"http://127.0.0.1:{port + 1}", "null", f"http://{REBIND}:{port}"):
        reply = await served.client.post(
            "/api/edit", json=pick(served.page), headers={"Origin": origin, **served.bearer}
        )
        assert reply.status == 403, origin
    assert served.unchanged()


async def test_another_sites_page_may_link_to_the_page_but_not_fetch_from_it(
    served: Served,
) -> None:
    """Fetch Metadata of another site: a navigation to / is answered, an <img> of the stream,
    a frame of the page and a cross-site fetch are 403 (so they take no stream's place)."""
    link = {
        "Sec-Fetch-Site": "cross-site",
        "Sec-Fetch-Mode": "navigate",
        "Sec-Fetch-Dest": "document",
    }
    assert (await served.client.get("/", headers=link)).status == 200
    for headers in (
        {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "no-cors", "Sec-Fetch-Dest": "image"},
        {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate", "Sec-Fetch-Dest": "iframe"},
        {"Sec-Fetch-Site": "same-site", "Sec-Fetch-Mode": "cors", "Sec-Fetch-Dest": "empty"},
    ):
        assert (await served.client.get("/api/stream", headers=headers)).status == 403


async def test_an_allowed_host_is_answered_as_a_reverse_proxy_names_it(tmp_path: Path) -> None:
    """With --allowed-host wired.plant.example, the proxy's name (any port, https origin) is
    answered and may edit with the token; a rebinding name still may not."""
    served = await _serve(tmp_path, allowed_hosts=(PROXY,))
    try:
        proxied = {"Host": PROXY, "Origin": f"https://{PROXY}", **served.bearer}
        assert (await served.client.get("/api/cell", headers={"Host": PROXY})).status == 200
        assert (await served.client.get("/", headers={"Host": f"{PROXY}:443"})).status == 200
        assert (await served.client.get("/", headers=served.rebinding())).status == 403
        reply = await served.client.post("/api/edit", json=pick(served.page), headers=proxied)
        assert reply.status == 200, await reply.text()
    finally:
        await served.client.close()


async def test_every_answer_carries_the_security_headers(served: Served) -> None:
    """Every route (refusals and 404 too): the CSP with frame-ancestors 'none' and no inline
    script, X-Frame-Options DENY, nosniff, no-referrer, no-store but on assets, Server: wired."""
    asked = [
        *((m, p, b, served.bearer) for m, p, b in requests(served)),
        ("POST", "/api/edit", {"json": pick(served.page)}, {}),  # 401
        ("GET", "/", {}, {"Host": f"{REBIND}:{served.port}"}),  # 403
    ]
    for method, path, body, headers in asked:
        reply = await served.client.request(method, path, headers=headers, **body)
        h = reply.headers
        where = (method, path, reply.status)
        assert h["Content-Security-Policy"] == CONTENT_SECURITY_POLICY, where
        assert "frame-ancestors 'none'" in h["Content-Security-Policy"]
        assert "script-src 'self'" in h["Content-Security-Policy"]
        assert "unsafe-inline" not in h["Content-Security-Policy"]
        assert h["X-Frame-Options"] == "DENY", where
        assert h["X-Content-Type-Options"] == "nosniff", where
        assert h["Referrer-Policy"] == "no-referrer", where
        assert h["Server"] == "wired", where
        cache = "no-cache" if path.startswith("/assets/") and reply.status == 200 else "no-store"
        assert h["Cache-Control"] == cache, where
        reply.close()  # the stream's answer too, once its head is read


def test_the_page_has_no_inline_script() -> None:
    """index.html loads its scripts (the layout, the page) from /assets and has no inline
    script, handler or style attribute, so script-src and style-src 'self' let it run."""
    html = resources.files("wired.web").joinpath("assets", "index.html").read_text()
    scripts = re.findall(r"<script([^>]*)>(.*?)</script>", html, flags=re.S)
    assert scripts == [(f' src="/assets/{name}"', "") for name in ("layout.js", "page.js")]
    assert not re.search(r"\son[a-z]+\s*=", html)
    assert not re.search(r"\sstyle\s*=", html)
    assert "javascript:" not in html


async def test_streams_beyond_the_cap_are_429_and_a_closed_one_frees_its_place(
    tmp_path: Path,
) -> None:
    """With room for 2 streams the 3rd is 429 with Retry-After, saying why; once a page is
    closed another gets in."""
    served = await _serve(tmp_path, max_streams=2)
    try:
        first = await served.client.get("/api/stream")
        second = await served.client.get("/api/stream")
        assert (first.status, second.status) == (200, 200)
        third = await served.client.get("/api/stream")
        assert third.status == 429
        assert third.headers["Retry-After"] == "5"
        assert "close one" in await third.text()
        first.close()
        for _ in range(100):  # the handler sees the closed connection within a tick
            again = await served.client.get("/api/stream")
            if again.status == 200:
                break
            await again.release()
            await served.client.get("/healthz")  # a round trip: the server's loop went round
        assert again.status == 200
        again.close()
        second.close()
    finally:
        await served.client.close()


async def test_a_chunked_body_over_the_limit_is_413(served: Served) -> None:
    """A body without Content-Length that grows past MAX_BODY_BYTES is 413; nothing written."""

    async def chunks() -> AsyncIterator[bytes]:
        yield b'{"required": "'
        for _ in range(MAX_BODY_BYTES // 1024 + 2):
            yield b"x" * 1024
        yield b'"}'

    reply = await served.client.post(
        "/api/edit",
        data=chunks(),
        headers={"Content-Type": "application/json", **served.bearer},
    )
    assert reply.status == 413
    assert f"over {MAX_BODY_BYTES} bytes" in await reply.text()
    assert served.unchanged()
