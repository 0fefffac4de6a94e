"""The page names the leader and the standby members of an active/standby pair on etcd."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

from tests.e2e.harness import Daemon, running_daemon, spec_text, wires_of
from tests.ha.etcd_process import ETCD, Cluster
from tests.web.conftest import Browser
from wired.sim.cell import SimulatedCell

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(ETCD is None, reason="no etcd binary (Debian: etcd-server)"),
]

BADGE = "const b = document.getElementById('leader'); return b.hidden ? null : b.textContent"


async def shows(browser: Browser, daemon: Daemon, text: str) -> str:
    """Open ``daemon``'s page and wait for its leadership badge to read ``text``."""
    await browser.open(daemon.url + "/")
    script = f"const t = (() => {{ {BADGE} }})(); return t && t.startsWith(arguments[0]) && t"
    shown: str = await browser.until(script, text, within=15, what=f"the badge {text!r}")
    return shown


async def test_each_members_page_names_the_leader_and_a_killed_leader_is_replaced_there(
    cell: SimulatedCell, etcd: Cluster, browser: Browser, tmp_path: Path
) -> None:
    """box-a's page says it leads with box-b on standby; box-b's names box-a and says both
    follow the cell's spec; once box-a is killed, box-b's page says box-b leads (without a
    reload). Alone, no badge."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    lease = ("--ha-lease", "2s")
    async with contextlib.AsyncExitStack() as stack:
        first = await stack.enter_async_context(
            running_daemon(spec, "--ha-etcd", etcd.endpoints, "--ha-id", "box-a", *lease)
        )
        await first.wait_for_event(
            "ha.leadership", within=10, where=lambda e: e.get("leading") is True
        )
        second = await stack.enter_async_context(
            running_daemon(spec, "--ha-etcd", etcd.endpoints, "--ha-id", "box-b", *lease)
        )
        assert await shows(browser, first, "leader: box-a (this member) · standby: box-b")
        assert await shows(browser, second, "standby: box-b · leader: box-a")
        in_sync = f"const t = (() => {{ {BADGE} }})(); return t && t.includes(arguments[0])"
        await browser.until(
            in_sync, "spec generation 1 on every member", within=15, what="the cell's spec"
        )
        first.process.kill()
        await first.process.wait()
        script = f"const t = (() => {{ {BADGE} }})(); return t && t.startsWith('leader: box-b')"
        await browser.until(script, within=15, what="box-b leading, on the open page")
    async with running_daemon(spec) as alone:
        await browser.open(alone.url + "/")
        await browser.until(
            "return document.getElementById('spec').textContent.includes('generation')",
            within=15,
            what="the page loaded",
        )
        assert await browser.js(BADGE) is None
