"""``wired discover`` on a half-wired lab cell lists compatible providers for the unwired sides.

The simulated lab cell on 127.0.0.1 (ports chosen by the OS) is wired by ``wired apply`` as
the shipped spec says, minus turntable2's NORTH side. Discovery runs in a thread (it has
its own event loop) while the servers run in the test's loop.
"""

from __future__ import annotations

import asyncio
import io
import json
from pathlib import Path

import pytest

from tests.integration.test_export import lab_cell
from wired.commands.connections import spec_settings
from wired.commands.discover import EXIT_FINDINGS, discover_main, spec_document, spec_endpoints

pytestmark = pytest.mark.timeout(120)

EXCLUSIVE_AND_TAKEN = ("plotter1/SyncServer", "plotter2/SyncServer", "plotter4/SyncServer")


async def discover(*argv: str) -> tuple[int, str]:
    """``wired discover`` with the app's --spec hooks, in a thread: exit code and stdout."""
    out = io.StringIO()
    code = await asyncio.to_thread(
        discover_main,
        list(argv),
        spec_endpoints=spec_endpoints,
        spec_settings=spec_settings,
        spec_document=spec_document,
        stdout=out,
        stderr=io.StringIO(),
    )
    return code, out.getvalue()


async def test_an_unwired_turntable_side_is_offered_the_free_plotter_not_a_taken_one(
    tmp_path: Path,
) -> None:
    """turntable2/NORTH_CLIENT could use plotter3 (free), never plotter 1, 2 or 4 (taken)."""
    async with lab_cell(tmp_path, omit=("turntable2/NORTH_CLIENT",)):
        shipped = str(tmp_path / "shipped.yaml")
        code, text = await discover("--spec", shipped, "--json")
        assert code == EXIT_FINDINGS  # the unwired side is a finding
        (entry,) = json.loads(text)["compatible"]
        assert entry["capability"] == "turntable2/NORTH_CLIENT"
        providers = {p["capability"]: p for p in entry["providers"]}
        assert providers["plotter3/SyncServer"]["free"] == 1
        assert providers["plotter3/SyncServer"]["exact"] is True
        assert not set(EXCLUSIVE_AND_TAKEN) & set(providers)
        assert not any(name.startswith("turntable2/") for name in providers)  # not its own

        code, tree = await discover("--spec", shipped)
        lines = tree.splitlines()
        start = lines.index(
            "Unwired required capabilities and providers they could use (best first):"
        )
        assert lines[start + 1].startswith("  turntable2/NORTH_CLIENT @ opc.tcp://127.0.0.1:")
        listed = [line for line in lines[start + 2 :] if line.startswith("    ? ")]
        assert any(line.startswith("    ? plotter3/SyncServer @ ") for line in listed)
        assert not any(taken in line for taken in EXCLUSIVE_AND_TAKEN for line in listed)
