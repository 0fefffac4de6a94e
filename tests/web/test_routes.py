"""The page's routes without a browser: data, candidates, previews, edits and their refusals."""

from __future__ import annotations

import json
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
from aiohttp.test_utils import TestClient, TestServer
from prometheus_client import CollectorRegistry

from tests.unit.fake_cell import desired_of, lab
from wired.controller.reconciler import PassReport, Reconciler
from wired.controller.retries import RetryBook
from wired.observability.http import MAX_BODY_BYTES, ControlServer
from wired.spec import load_spec
from wired.web import (
    CellSource,
    EditPolicy,
    EditSetupError,
    LayoutStore,
    RecentEvents,
    edit_policy,
    page_routes,
)
from wired.web.edit import digest_of

SPEC = """\
# a hand-kept spec
apiVersion: wired/v1
kind: WiringSpec
metadata: {name: lab}
servers:
  t1: {endpoint: "opc.tcp://t1:4840"}
  p1: {endpoint: "opc.tcp://p1:4840"}
  p2: {endpoint: "opc.tcp://p2:4840"}
wires:   # who feeds whom
  - {required: t1/NORTH_CLIENT, provided: p1/SyncServer}
policy: {prune: true}
"""
TOKEN = "s3cret-token-of-the-cell"


class Fixture:
    """A page over a fake lab cell after one pass, and what it emitted."""

    def __init__(
        self,
        spec: Path,
        report: PassReport,
        policy: EditPolicy,
        *,
        allowed_hosts: tuple[str, ...] = (),
        **page: Any,
    ) -> None:
        """``page``: more options of ``page_routes`` (``max_streams``)."""
        self.spec = spec
        self.report = report
        self.emitted: list[dict[str, Any]] = []
        loaded = load_spec(spec)
        self.digest = loaded.digest
        world = lab(plotters=2)
        self.desired = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
        source = CellSource(
            status=lambda: {
                "servers": {n: {"endpoint": "", "up": True} for n in ("t1", "p1", "p2")}
            },
            report=lambda: self.report,
            desired=lambda: self.desired,
            loaded=lambda: loaded,
            generation=lambda: 1,
            recent=RecentEvents(),
        )
        self.layouts = LayoutStore()
        self.control = ControlServer(
            registry=CollectorRegistry(),
            health=lambda: True,
            ready=lambda: True,
            status=lambda: {},
            routes=page_routes(
                source=source,
                policy=policy,
                spec_path=spec,
                emit=self.emit,
                layouts=self.layouts,
                **page,
            ),
            allowed_hosts=allowed_hosts,
        )

    def emit(self, name: str, **fields: Any) -> None:
        self.emitted.append({"event": name, **fields})


async def _report() -> PassReport:
    world = lab(plotters=2)
    desired = desired_of(world, ("t1/NORTH_CLIENT", "p1/SyncServer"))
    reconciler = Reconciler(observer=world, effector=world, queue=RetryBook(clock=time.monotonic))
    await reconciler.reconcile(desired)
    return await reconciler.reconcile(desired)


async def _client(
    tmp_path: Path, policy: EditPolicy, **session: Any
) -> tuple[Fixture, TestClient[Any, Any]]:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    page = Fixture(spec, await _report(), policy)
    client: TestClient[Any, Any] = TestClient(TestServer(page.control.application()), **session)
    await client.start_server()
    return page, client


@pytest.fixture
async def editing(tmp_path: Path) -> AsyncIterator[tuple[Fixture, TestClient[Any, Any]]]:
    """A page with --allow-edit on loopback (the token made at start), and a client that
    sends it as the page does."""
    policy = edit_policy(host="127.0.0.1", allow_edit=True, token_file=None)
    bearer = {"Authorization": f"Bearer {policy.token}"}
    page, client = await _client(tmp_path, policy, headers=bearer)
    yield page, client
    await client.close()


@pytest.fixture
async def reading(tmp_path: Path) -> AsyncIterator[tuple[Fixture, TestClient[Any, Any]]]:
    """A page without --allow-edit."""
    page, client = await _client(tmp_path, EditPolicy(allowed=False))
    yield page, client
    await client.close()


@pytest.fixture
async def tokened(tmp_path: Path) -> AsyncIterator[tuple[Fixture, TestClient[Any, Any]]]:
    """A page off loopback: --allow-edit with --edit-token-file."""
    token_file = tmp_path / "token"
    token_file.write_text(TOKEN + "\n")
    policy = edit_policy(host="0.0.0.0", allow_edit=True, token_file=token_file)
    page, client = await _client(tmp_path, policy)
    yield page, client
    await client.close()


def pick(page: Fixture, **changes: object) -> dict[str, object]:
    """An edit request wiring t1/SOUTH_CLIENT to p2/SyncServer against the current digest."""
    return {
        "required": "t1/SOUTH_CLIENT",
        "provider": "p2/SyncServer",
        "digest": page.digest,
        "by": "tester",
        **changes,
    }


async def test_the_page_and_its_assets_come_from_the_package(reading: Any) -> None:
    """/ is the HTML page naming its script; the script and styles are served; others are 404."""
    _, client = reading
    page = await client.get("/")
    assert page.status == 200
    assert '<script src="/assets/page.js">' in await page.text()
    assert (
        (await client.get("/assets/page.js")).headers["Content-Type"].startswith("text/javascript")
    )
    assert (await client.get("/assets/page.css")).status == 200
    assert (await client.get("/assets/secrets.txt")).status == 404


async def test_an_asset_unchanged_since_the_browser_got_it_is_304(reading: Any) -> None:
    """An asset has an ETag; asked again with it (If-None-Match) it is 304 with no body, so the
    browser keeps its compiled copy; with another tag it is sent whole."""
    _, client = reading
    first = await client.get("/assets/elk.bundled.js")
    tag = first.headers["ETag"]
    assert first.status == 200
    assert len(await first.read()) > 1_000_000
    again = await client.get("/assets/elk.bundled.js", headers={"If-None-Match": tag})
    assert (again.status, await again.read(), again.headers["ETag"]) == (304, b"", tag)
    other = await client.get("/assets/elk.bundled.js", headers={"If-None-Match": '"other"'})
    assert other.status == 200
    worker = await client.get("/assets/layout-worker.js")
    assert worker.headers["Content-Type"].startswith("text/javascript")
    assert worker.headers["ETag"] != tag


async def test_a_path_outside_the_routes_is_404(reading: Any) -> None:
    """An unknown path is 404 naming it."""
    _, client = reading
    reply = await client.get("/nowhere")
    assert (reply.status, await reply.text()) == (404, "no route /nowhere\n")


async def test_api_lists_the_page_routes(reading: Any) -> None:
    """/api lists the page's routes beside the probes."""
    _, client = reading
    paths = {r["path"] for r in (await (await client.get("/api")).json())["routes"]}
    assert {"/", "/api/cell", "/api/stream", "/api/candidates", "/api/edit", "/metrics"} <= paths


async def test_the_cell_document_names_machines_wires_and_states(reading: Any) -> None:
    """/api/cell has each server with its capabilities, the wire ok and the free side unwired."""
    page, client = reading
    document = await (await client.get("/api/cell")).json()
    assert [s["name"] for s in document["servers"]] == ["t1", "p1", "p2"]
    t1 = {c["id"]: c for c in document["servers"][0]["capabilities"]}
    assert t1["SOUTH_CLIENT"]["state"] == "unwired"
    assert document["spec"]["digest"] == page.digest
    assert document["edit"] == {"allowed": False, "tokenRequired": False}
    assert any(
        w["required"] == "t1/NORTH_CLIENT" and w["provider"] == "p1/SyncServer"
        for w in document["wires"]
    )


async def test_candidates_offer_the_free_plotter_only(reading: Any) -> None:
    """The unwired side gets p2 (p1 is exclusive and taken); a provided capability is 404."""
    _, client = reading
    found = await (
        await client.get("/api/candidates", params={"required": "t1/SOUTH_CLIENT"})
    ).json()
    assert [c["provider"] for c in found["candidates"]] == ["p2/SyncServer"]
    assert (await client.get("/api/candidates", params={"required": "p1/SyncServer"})).status == 404
    assert (await client.get("/api/candidates", params={"required": "nonsense"})).status == 400


async def test_a_preview_is_a_diff_and_writes_nothing(reading: Any) -> None:
    """Without --allow-edit the preview still shows the diff and the whole YAML to copy."""
    page, client = reading
    reply = await client.post("/api/preview", json=pick(page))
    assert reply.status == 200
    body = await reply.json()
    assert "+  - {required: t1/SOUTH_CLIENT, provided: p2/SyncServer}\n" in body["diff"]
    assert body["yaml"].startswith("# a hand-kept spec\n")
    assert page.spec.read_text() == SPEC


async def test_an_edit_without_allow_edit_is_refused(reading: Any) -> None:
    """POST /api/edit is 403 saying how to turn editing on; the file is untouched."""
    page, client = reading
    reply = await client.post("/api/edit", json=pick(page))
    assert reply.status == 403
    assert "--allow-edit" in await reply.text()
    assert page.spec.read_text() == SPEC


async def test_an_edit_writes_the_spec_with_its_comments_and_is_an_event(editing: Any) -> None:
    """An edit adds one line, keeps the comments, validates, and emits spec.edited naming who."""
    page, client = editing
    reply = await client.post("/api/edit", json=pick(page))
    assert reply.status == 200, await reply.text()
    written = page.spec.read_text()
    assert written == SPEC.replace(
        "policy:", "  - {required: t1/SOUTH_CLIENT, provided: p2/SyncServer}\npolicy:"
    )
    assert (await reply.json())["digest"] == digest_of(written.encode())
    load_spec(page.spec)
    [event] = page.emitted
    assert event["event"] == "spec.edited"
    assert (event["by"], event["required"], event["provided"]) == (
        "tester",
        "t1/SOUTH_CLIENT",
        "p2/SyncServer",
    )
    assert event["peer"] == "127.0.0.1"


async def test_an_edit_against_a_stale_digest_is_refused(editing: Any) -> None:
    """A digest that is not the file's is 409 with a clear message; the file is untouched."""
    page, client = editing
    reply = await client.post("/api/edit", json=pick(page, digest="0" * 64))
    assert reply.status == 409
    assert "the spec changed since this page read it" in await reply.text()
    assert page.spec.read_text() == SPEC


async def test_an_incompatible_provider_is_refused(editing: Any) -> None:
    """Picking a provider that is not a candidate (taken, or a consumer) is 422."""
    page, client = editing
    reply = await client.post("/api/edit", json=pick(page, provider="p1/SyncServer"))
    assert reply.status == 422


async def test_an_edit_that_is_not_json_or_from_another_site_is_refused(editing: Any) -> None:
    """A form post is 415, an Origin other than the daemon's is 403."""
    page, client = editing
    assert (await client.post("/api/edit", data={"a": "b"})).status == 415
    other = await client.post(
        "/api/edit", json=pick(page), headers={"Origin": "http://evil.example"}
    )
    assert other.status == 403
    assert page.spec.read_text() == SPEC


async def test_off_loopback_an_edit_needs_the_token(tokened: Any) -> None:
    """Without a token or with a wrong one the edit is 401; with the right one it is written."""
    page, client = tokened
    missing = await client.post("/api/edit", json=pick(page))
    assert missing.status == 401
    assert missing.headers["WWW-Authenticate"].startswith("Bearer")
    wrong = await client.post(
        "/api/edit", json=pick(page), headers={"Authorization": "Bearer nope"}
    )
    assert wrong.status == 401
    assert page.spec.read_text() == SPEC
    right = await client.post(
        "/api/edit", json=pick(page), headers={"Authorization": f"Bearer {TOKEN}"}
    )
    assert right.status == 200
    assert page.emitted[0]["authenticated"] == "token"


def test_allow_edit_off_loopback_without_a_token_does_not_start(tmp_path: Path) -> None:
    """--allow-edit on 0.0.0.0 without --edit-token-file, or with a short token, is refused."""
    with pytest.raises(EditSetupError, match="needs --edit-token-file"):
        edit_policy(host="0.0.0.0", allow_edit=True, token_file=None)
    short = tmp_path / "short"
    short.write_text("abc")
    with pytest.raises(EditSetupError, match="shorter than 16"):
        edit_policy(host="127.0.0.1", allow_edit=True, token_file=short)
    assert edit_policy(host="127.0.0.1", allow_edit=True, token_file=None).allowed


async def test_a_body_over_the_limit_is_413(editing: Any) -> None:
    """An edit request over MAX_BODY_BYTES is refused and nothing is written."""
    page, client = editing
    reply = await client.post(
        "/api/edit",
        data=b"{" + b" " * (MAX_BODY_BYTES + 10) + b"}",
        headers={"Content-Type": "application/json"},
    )
    assert reply.status == 413
    assert page.spec.read_text() == SPEC


async def test_the_stream_sends_the_cell_at_once(reading: Any) -> None:
    """/api/stream is text/event-stream: a retry hint, then the cell document as an event."""
    _, client = reading
    reply = await client.get("/api/stream")
    assert reply.headers["Content-Type"] == "text/event-stream"
    seen = b""
    while b"\n\ndata" not in seen and b"data: " not in seen.split(b"event: cell\n", 1)[-1]:
        seen += await reply.content.readany()
    head, _, rest = seen.partition(b"event: cell\ndata: ")
    assert head.startswith(b"retry: 1000")
    while not rest.endswith(b"\n\n"):
        rest += await reply.content.readany()
    assert json.loads(rest)["servers"][0]["name"] == "t1"
    reply.close()


def test_wired_run_with_allow_edit_off_loopback_and_no_token_is_one_line(tmp_path: Path) -> None:
    """``wired run --allow-edit --host 0.0.0.0`` without a token file exits 1 with one line."""
    import subprocess

    from tests.e2e.harness import WIRED

    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    done = subprocess.run(
        [WIRED, "run", str(spec), "--allow-edit", "--host", "0.0.0.0", "--port", "0"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 1
    assert done.stdout == ""
    assert done.stderr == (
        "wired run: --allow-edit on 0.0.0.0, which is not loopback, needs --edit-token-file\n"
    )


LAB_LAYOUT = json.loads((Path(__file__).parent / "elk_lab_cell.json").read_text())
"""ELK's layout of a lab cell, as a page posts it (see test_layouts.py)."""


async def test_a_layout_a_page_computed_is_kept_and_served_to_the_next(reading: Any) -> None:
    """POST /api/layouts keeps a layout that draws its graph (201, then 200: kept already),
    without a token on a daemon that does not edit; GET ?keys= serves it by its key, and
    names no shape it does not keep."""
    page, client = reading
    kept = await client.post("/api/layouts", json=LAB_LAYOUT)
    assert kept.status == 201
    key = (await kept.json())["key"]
    assert (await client.post("/api/layouts", json=LAB_LAYOUT)).status == 200
    found = await (await client.get(f"/api/layouts?keys=00000000,{key}")).json()
    assert found == {"layouts": {key: LAB_LAYOUT}}
    assert await (await client.get("/api/layouts")).json() == {"layouts": {}}
    assert len(page.layouts) == 1


async def test_a_layout_that_does_not_draw_its_graph_or_is_not_json_is_refused(
    reading: Any,
) -> None:
    """A layout with a wire through a box is 422 saying so; a form post 415; a body without
    a shape 400: nothing kept."""
    page, client = reading
    bad = json.loads(json.dumps(LAB_LAYOUT))
    bad["layout"]["edges"]["e3"] = [[264, 345], [270, 345], [270, 100], [650, 100], [650, 345]]
    bad["layout"]["edges"]["e3"].append([284, 345])
    refused = await client.post("/api/layouts", json=bad)
    assert refused.status == 422
    assert "edge e3 passes through node n3" in await refused.text()
    form = await client.post("/api/layouts", data={"shape": LAB_LAYOUT["shape"]})
    assert form.status == 415
    assert (await client.post("/api/layouts", json={"layout": {}})).status == 400
    assert len(page.layouts) == 0
