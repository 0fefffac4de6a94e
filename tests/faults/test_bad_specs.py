"""A running daemon under a barrage of bad spec edits: each rejected with a place, none obeyed.

Unit tests (tests/unit/test_spec_load.py) fuzz the loader itself; here the edits go to the
file a live ``wired run`` watches, one after another, and the process must stay healthy,
keep the last good spec and its wiring, and apply the next valid edit.
"""

from __future__ import annotations

import asyncio
import re
import time
from pathlib import Path

from tests.e2e.harness import running_daemon, wires_of
from tests.faults.support import converged, sdk_listing, spec_for
from wired.sim.cell import start_cell

LOCATED = re.compile(r"^\S*spec\.yaml:\d+:\d+: \S")


def bad_edits(good: str) -> list[tuple[str, bytes]]:
    """Named bad versions of the good spec text."""
    deep = "a: " + "[" * 40 + "]" * 40 + "\n"
    huge = good + "# " + "x" * (1024 * 1024 + 10) + "\n"
    many = good.replace("policy:", "metadata2: [" + ", ".join(["1"] * 100_001) + "]\npolicy:")
    return [
        ("random YAML", b"- [ {: ]]] !!python/object:os.system\n\t:"),
        ("not a mapping", b"just a string\n"),
        ("wrong type", good.replace("prune: true", 'prune: "true"').encode()),
        ("wrong type (list for map)", good.replace("servers:", "servers: []\nx:").encode()),
        ("unknown key", good.replace("policy:", "polcy:").encode()),
        ("missing server", good.replace("provided: plotter1/", "provided: plotter9/").encode()),
        ("non-UTF-8", good.encode().replace(b"e2e-cell", b"e2e-\xff\xfe")),
        ("deeply nested", deep.encode()),
        ("huge", huge.encode()),
        ("too many values", many.encode()),
        ("empty", b""),
        ("secret", good.replace("{timeout:", "{password: x, timeout:", 1).encode()),
    ]


async def test_barrage_of_bad_edits_keeps_the_last_good_spec(tmp_path: Path) -> None:
    """Twelve kinds of bad edit in a row: the daemon stays up (/healthz 200), rejects each with
    a located error, keeps generation 1 and its wiring, then applies a valid edit."""
    async with start_cell() as cell:
        spec = tmp_path / "spec.yaml"
        good = spec_for(cell, wires_of(cell))
        spec.write_text(good)
        async with running_daemon(spec) as daemon:
            assert await cell.wait_until(lambda: converged(cell), within=20)
            # Commissioning ends with the providers' listings, after the consumers' wires:
            # the wiring to keep is the one the daemon says Ready on.
            await daemon.ready(within=20)
            wiring = sdk_listing(cell)
            unlocated: list[str] = []
            for name, raw in bad_edits(good):
                seen = len(daemon.named("spec.rejected"))
                spec.write_bytes(raw)
                assert await cell.wait_until(  # "too many values" takes seconds to parse
                    lambda n=seen: len(daemon.named("spec.rejected")) > n, within=60
                ), name
                event = daemon.named("spec.rejected")[seen]
                assert event["errors"], name
                unlocated += [f"{name}: {e}" for e in event["errors"] if not LOCATED.match(e)]
                assert daemon.process.returncode is None, name
                assert (await daemon.get("/healthz"))[0] == 200, name
                assert (await daemon.status())["observedGeneration"] == 1, name
            assert unlocated == []
            assert sdk_listing(cell) == wiring
            _, metrics = await daemon.get("/metrics")
            assert "wired_spec_rejections_total 12.0" in metrics
            assert "wired_spec_rejected 1.0" in metrics
            spec.write_text(spec_for(cell, wires_of(cell, omit=["turntable1/SOUTH_CLIENT"])))
            assert await cell.wait_until(
                lambda: cell.side("turntable1", "SOUTH").wire is None, within=10
            )
            assert (await daemon.status())["observedGeneration"] == 2
            _, metrics = await daemon.get("/metrics")
            assert "wired_spec_rejected 0.0" in metrics
            assert 'wired_spec_info{name="e2e-cell"} 1.0' in metrics


async def test_a_spec_that_takes_seconds_to_parse_does_not_stall_the_daemon(
    tmp_path: Path,
) -> None:
    """While a 100 000-value spec is parsed and rejected, /healthz keeps answering at once."""
    async with start_cell() as cell:
        spec = tmp_path / "spec.yaml"
        good = spec_for(cell, wires_of(cell))
        spec.write_text(good)
        async with running_daemon(spec) as daemon:
            many = dict(bad_edits(good))["too many values"]
            spec.write_bytes(many)
            gaps: list[float] = []
            written = last = time.monotonic()
            async with asyncio.timeout(60):
                while not daemon.named("spec.rejected"):
                    assert (await daemon.get("/healthz"))[0] == 200
                    now = time.monotonic()
                    gaps.append(now - last)
                    last = now
            # The file is read within 0.7 s of the write (poll and debounce), so most of
            # this is the parse, during which /healthz was probed.
            assert time.monotonic() - written > 2.5, "the parse was too quick to show anything"
            # Parsed on the event loop this document blocked every answer for about 5 s.
            assert max(gaps) < 2.0, f"longest wait for /healthz: {max(gaps):.2f} s"
