"""Other sites against the page, in headless Chromium: a page of another origin tries a fetch,
a form post and a frame of the daemon's page; a rebound name tries the page itself (issue 26).

The daemon here is the page's port over a fake cell (``tests.web.test_routes.Fixture``) with
``--allow-edit`` on loopback; the attacker's site is a second aiohttp server on loopback,
reached by Chromium under a name of ``ATTACKER_DOMAIN`` (``--host-resolver-rules``).
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from aiohttp import web

from tests.web.conftest import ATTACKER_DOMAIN, Browser
from tests.web.test_routes import SPEC, Fixture, _report
from wired.web import edit_policy

pytestmark = pytest.mark.slow

EVIL = f"evil.{ATTACKER_DOMAIN}"
REBIND = f"rebind.{ATTACKER_DOMAIN}"


@dataclass
class Daemon:
    """The page's port on 127.0.0.1, what it answered, and its spec file."""

    page: Fixture
    port: int
    answered: list[tuple[str, str, int]] = field(default_factory=list)
    news: asyncio.Event = field(default_factory=asyncio.Event)
    """Set at each answer."""

    def edit(self) -> dict[str, str]:
        """The pick an attacker wants: t1's SOUTH side to p2, against the current digest."""
        return {
            "required": "t1/SOUTH_CLIENT",
            "provider": "p2/SyncServer",
            "digest": self.page.digest,
            "by": "attacker",
        }

    async def until_answered(self, what: Callable[[str, str, int], bool], count: int) -> None:
        """Wait until ``count`` answers match ``what`` (method, path, status)."""
        async with asyncio.timeout(10):
            while True:
                self.news.clear()
                if sum(1 for a in self.answered if what(*a)) >= count:
                    return
                await self.news.wait()

    def unchanged(self) -> bool:
        """The spec file is as written and no edit was emitted."""
        return self.page.spec.read_text() == SPEC and not self.page.emitted


async def _listen(app: web.Application) -> tuple[web.AppRunner, int]:
    runner = web.AppRunner(app)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    return runner, int(runner.addresses[0][1])


@pytest.fixture
async def daemon(tmp_path: Path) -> AsyncIterator[Daemon]:
    """``wired run --allow-edit`` on loopback (its token made at start), on a free port."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    policy = edit_policy(host="127.0.0.1", allow_edit=True, token_file=None)
    page = Fixture(spec, await _report(), policy)
    app = page.control.application()
    seen = Daemon(page, 0)

    async def record(request: web.Request, response: web.StreamResponse) -> None:
        seen.answered.append((request.method, request.path, response.status))
        seen.news.set()

    app.on_response_prepare.append(record)
    runner, seen.port = await _listen(app)
    yield seen
    await runner.cleanup()


def attack_page(daemon: Daemon) -> str:
    """Another site's page: a fetch of the cell, a JSON edit, a simple (no-preflight) edit,
    a form post of the edit as text/plain, and a frame of the daemon's page."""
    target = f"http://127.0.0.1:{daemon.port}"
    edit = json.dumps(daemon.edit())
    # text/plain form fields are "name=value": the JSON's last string swallows the "=".
    field_name, field_value = edit[:-1] + ', "pad": "', '"}'
    return f"""<!doctype html><html><body>
<iframe id="frame" name="frame" src="{target}/"></iframe>
<form id="form" method="POST" action="{target}/api/edit" enctype="text/plain" target="sink">
  <input type="hidden" name='{field_name}' value='{field_value}'>
</form>
<iframe id="sink" name="sink"></iframe>
<script>
window.results = {{}};
const edit = {json.dumps(edit)};
const settle = (key) => [
  (r) => {{ results[key] = "answered " + r.type + " " + r.status; }},
  (e) => {{ results[key] = "blocked " + e.name; }},
];
fetch("{target}/api/cell").then(...settle("read"));
fetch("{target}/api/edit", {{method: "POST", headers: {{"Content-Type": "application/json"}},
  body: edit}}).then(...settle("edit"));
fetch("{target}/api/edit", {{method: "POST", mode: "no-cors",
  headers: {{"Content-Type": "text/plain"}}, body: edit}}).then(...settle("simple"));
document.getElementById("sink").addEventListener("load", () => {{ results.form = "done"; }});
document.getElementById("form").submit();
</script></body></html>"""


@pytest.fixture
async def attacker(daemon: Daemon) -> AsyncIterator[int]:
    """The attacker's site on loopback (its port), serving ``attack_page`` at /attack.html."""

    async def attack(request: web.Request) -> web.Response:
        return web.Response(text=attack_page(daemon), content_type="text/html")

    app = web.Application()
    app.router.add_get("/attack.html", attack)
    runner, port = await _listen(app)
    yield port
    await runner.cleanup()


async def test_another_sites_page_cannot_fetch_post_to_or_frame_the_daemon(
    browser: Browser, daemon: Daemon, attacker: int
) -> None:
    """From http://evil.attacker.example: the fetches fail, the daemon refuses the form post
    and the simple post (403), the frame shows no page; the spec file is unchanged."""
    await browser.open(f"http://{EVIL}:{attacker}/attack.html")
    results = await browser.until(
        "const r = window.results; return r && r.read && r.edit && r.simple && r.form && r;",
        within=10,
        what="every attempt settled",
    )
    # The simple post goes out (no preflight) and is refused; its answer, same-origin by
    # Cross-Origin-Resource-Policy, is a network error to the page.
    assert all(results[k].startswith("blocked") for k in ("read", "edit", "simple")), results

    def edits(method: str, path: str, status: int) -> bool:
        return method == "POST" and path == "/api/edit"

    await daemon.until_answered(edits, 2)  # the simple post and the form post
    assert {s for m, p, s in daemon.answered if edits(m, p, s)} == {403}
    assert ("OPTIONS", "/api/edit", 403) in daemon.answered  # the JSON edit's preflight
    await daemon.until_answered(lambda m, p, s: (m, p) == ("GET", "/"), 1)
    framed = await browser.in_frame(
        "frame", "return [location.href, Boolean(document.getElementById('graph'))]"
    )
    assert framed[1] is False, framed
    assert daemon.unchanged()


async def test_a_rebound_name_gets_no_page_and_no_edit(browser: Browser, daemon: Daemon) -> None:
    """http://rebind.attacker.example:PORT/ reaches the daemon's socket: the page is refused
    naming --allowed-host, its own-origin fetches and edit are 403; the spec is unchanged."""
    await browser.open(f"http://{REBIND}:{daemon.port}/")
    body = await browser.js("return document.body.innerText")
    assert "--allowed-host" in body
    assert await browser.js("return document.getElementById('graph')") is None
    await browser.js(
        "window.rebound = {};"
        "fetch('/api/cell').then(r => { window.rebound.read = r.status; });"
        "fetch('/api/edit', {method: 'POST', headers: {'Content-Type': 'application/json'},"
        " body: JSON.stringify(arguments[0])}).then(r => { window.rebound.edit = r.status; });",
        daemon.edit(),
    )
    rebound = await browser.until(
        "const r = window.rebound; return r.read && r.edit && r;", within=10, what="both answers"
    )
    assert rebound == {"read": 403, "edit": 403}
    assert daemon.unchanged()


async def test_the_daemons_own_page_still_runs_under_its_policy(
    browser: Browser, daemon: Daemon
) -> None:
    """The page itself, under its CSP, draws the cell and goes live."""
    await browser.open(f"http://127.0.0.1:{daemon.port}/")
    await browser.until(
        "return document.querySelectorAll('g.machine').length === 3", within=10, what="3 machines"
    )
    await browser.until(
        "return document.getElementById('live').textContent === 'live'", within=10, what="live"
    )
