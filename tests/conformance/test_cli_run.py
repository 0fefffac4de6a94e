"""``wired conformance`` as a command on a live SDK station: table, JSON and JUnit written."""

from __future__ import annotations

import asyncio
import io
import json
from pathlib import Path
from xml.etree import ElementTree

from tests.conformance.servers import station
from tests.integration.sdk_cell import Gripper
from wired.commands.conformance import conformance_main


async def test_command_writes_json_and_junit(tmp_path: Path, gripper: Gripper) -> None:
    """--write --json --junit on a good station: exit 0, JSON on stdout, JUnit file valid."""
    async with station(tmp_path / "state") as st:
        out = io.StringIO()
        junit = tmp_path / "conformance.xml"
        argv = [st.url, "--remote", gripper.url, "--write", "--json", "--junit", str(junit)]
        code = await asyncio.to_thread(conformance_main, argv, stdout=out)
    assert code == 0
    [server] = json.loads(out.getvalue())["servers"]
    assert server["restored"] is True
    assert server["summary"]["fail"] == 0
    suite = ElementTree.parse(junit).getroot()[0]
    assert suite.get("failures") == "0"
    assert len(list(suite)) == len(server["results"])
