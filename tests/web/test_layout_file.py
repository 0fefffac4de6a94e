"""The pages' layouts kept on disk: saved as they come, read back checked, bad files said."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import structlog
from aiohttp.test_utils import TestClient, TestServer
from structlog.testing import capture_logs

from tests.web.test_layouts import RECORDED, shifted
from tests.web.test_routes import SPEC, Fixture, _report
from wired.web.auth import EditPolicy
from wired.web.layout_file import LayoutFile
from wired.web.layouts import LayoutStore

LOG = structlog.get_logger()


async def test_layouts_saved_are_read_back_in_their_order(tmp_path: Path) -> None:
    """Three layouts saved, then read into a new store: the same entries, oldest first."""
    store = LayoutStore()
    for n in range(3):
        store.put(*shifted(n))
    file = LayoutFile(tmp_path / "layouts.json", log=LOG)
    assert await file.save(store)
    again = LayoutStore()
    assert file.load_into(again) == 3
    assert again.entries() == store.entries()


def test_a_missing_file_is_no_layout_and_no_warning(tmp_path: Path) -> None:
    """No file yet (a first start): nothing kept, nothing said."""
    with capture_logs() as said:
        assert LayoutFile(tmp_path / "layouts.json", log=LOG).load_into(LayoutStore()) == 0
    assert said == []


def test_a_broken_file_or_entry_is_said_and_the_rest_is_kept(tmp_path: Path) -> None:
    """A file that is not JSON, or of another version: a warning naming the file and why,
    nothing kept. An entry whose layout does not draw its graph is skipped; the valid one
    beside it is kept."""
    path = tmp_path / "layouts.json"
    for text, why in (("{", "not valid JSON"), ('{"version": 9}', "not a version 1")):
        path.write_text(text)
        with capture_logs() as said:
            assert LayoutFile(path, log=LOG).load_into(LayoutStore()) == 0
        assert [e["event"] for e in said] == ["layouts.unusable"]
        assert why in said[0]["reason"]
        assert said[0]["path"] == str(path)
    bad: dict[str, Any] = json.loads(json.dumps(RECORDED))
    bad["layout"]["nodes"]["n0"][0] += 10_000  # a box far outside its drawing
    path.write_text(json.dumps({"version": 1, "layouts": [bad, RECORDED, "x"]}))
    store = LayoutStore()
    with capture_logs() as said:
        assert LayoutFile(path, log=LOG).load_into(store) == 1
    assert store.entries() == [RECORDED]
    assert (said[0]["kept"], said[0]["skipped"]) == (1, 2)


async def test_a_layout_posted_is_on_disk_for_the_next_daemon(tmp_path: Path) -> None:
    """POST /api/layouts on a page with a layout file writes it; a store read from the file
    afterwards serves the same layout under the same key."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    file = LayoutFile(tmp_path / "layouts.json", log=LOG)
    page = Fixture(spec, await _report(), EditPolicy(allowed=False), layout_file=file)
    client: TestClient[Any, Any] = TestClient(TestServer(page.control.application()))
    await client.start_server()
    try:
        kept = await client.post("/api/layouts", json=RECORDED)
        assert kept.status == 201
        key = (await kept.json())["key"]
    finally:
        await client.close()
    after_restart = LayoutStore()
    assert file.load_into(after_restart) == 1
    assert after_restart.get(key) == RECORDED
