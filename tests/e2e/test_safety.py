"""A spec that does not match the running cell never unwires it; plan and apply tell the truth.

Each case is tried as a user would: the ``wired`` command as a process, against the
simulated lab cell on loopback, with the spec file edited by hand.
"""

from __future__ import annotations

import asyncio
import json
import os
import pty
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from tests.e2e.harness import WIRED, free_port, running_daemon, spec_text, wires_of
from tests.e2e.test_daemon import wired_to
from wired.sim.cell import SimulatedCell, start_cell

TYPO_SIDE = "turntable2/NORTH_CLIENT"


@pytest.fixture
async def cell() -> AsyncIterator[SimulatedCell]:
    async with start_cell() as running:
        yield running


async def wired(*args: str) -> tuple[int, str]:
    """Run ``wired ARGS`` without a terminal: its exit code and output."""
    process = await asyncio.create_subprocess_exec(
        WIRED,
        *args,
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.STDOUT,
    )
    out, _ = await asyncio.wait_for(process.communicate(), timeout=60)
    assert process.returncode is not None
    return process.returncode, out.decode()


def provider_of(cell: SimulatedCell, required: str) -> str:
    """The provider the correct wiring gives ``required``."""
    return dict(wires_of(cell))[required]


def line_of(text: str, needle: str) -> int:
    """The 1-based line of the first line of ``text`` containing ``needle``."""
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


async def commissioned(cell: SimulatedCell, tmp_path: Path) -> Path:
    """The cell wired as the correct spec (prune on) says; that spec's path."""
    good = tmp_path / "good.yaml"
    good.write_text(spec_text(cell, wires_of(cell), prune=True))
    code, out = await wired("apply", str(good), "--yes")
    assert code == 0, out
    return good


async def test_typo_in_a_required_id_halts_nothing(cell: SimulatedCell, tmp_path: Path) -> None:
    """`turntable2/NORTH_CLIENTT` with prune on: plan and apply exit 1 naming file:line and
    'did you mean NORTH_CLIENT?', plan no removal, and the side stays wired."""
    good = await commissioned(cell, tmp_path)
    plotter = provider_of(cell, TYPO_SIDE).partition("/")[0]
    typo = tmp_path / "typo.yaml"
    text = good.read_text().replace(f"{TYPO_SIDE},", f"{TYPO_SIDE}T,")
    typo.write_text(text)
    line = line_of(text, f"{TYPO_SIDE}T")
    code, out = await wired("plan", str(typo), "--detailed-exitcode")
    assert code == 1, out
    assert f"{typo}:{line}: required {TYPO_SIDE}T" in out
    assert "did you mean NORTH_CLIENT?" in out
    assert f"- {TYPO_SIDE}" not in out
    assert "matches" not in out
    code, out = await wired("apply", str(typo), "--yes")
    assert code == 1, out
    assert wired_to(cell, "turntable2", "NORTH") == plotter
    code, out = await wired("plan", str(good), "--detailed-exitcode")
    assert code == 0, out


async def test_typo_in_a_provided_id_halts_nothing(cell: SimulatedCell, tmp_path: Path) -> None:
    """`plotterN/SyncServerr`: plan exits 1 suggesting SyncServer, apply removes nothing."""
    good = await commissioned(cell, tmp_path)
    provider = provider_of(cell, TYPO_SIDE)
    typo = tmp_path / "typo.yaml"
    text = good.read_text().replace(
        f"{TYPO_SIDE}, provided: {provider}}}", f"{TYPO_SIDE}, provided: {provider}r}}"
    )
    assert text != good.read_text()
    typo.write_text(text)
    code, out = await wired("plan", str(typo), "--detailed-exitcode")
    assert code == 1, out
    assert f"provided {provider}r" in out
    assert "did you mean SyncServer?" in out
    code, out = await wired("apply", str(typo), "--yes")
    assert code == 1, out
    assert wired_to(cell, "turntable2", "NORTH") == provider.partition("/")[0]
    code, out = await wired("plan", str(good), "--detailed-exitcode")
    assert code == 0, out


async def test_mistyped_endpoint_does_not_unwire_its_neighbour(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """turntable2 at a port where nothing listens: plan names it with 'connection refused',
    plans no removal of turntable1/EAST_SERVER's listing, and exits 1; apply removes nothing."""
    good = await commissioned(cell, tmp_path)
    port = free_port()
    wrong = f"opc.tcp://127.0.0.1:{port}"
    mistyped = tmp_path / "mistyped.yaml"
    mistyped.write_text(good.read_text().replace(cell.endpoint("turntable2"), wrong))
    code, out = await wired("plan", str(mistyped))
    assert code == 1, out
    assert f"turntable2 at {wrong}: connection refused" in out
    assert "- turntable1/EAST_SERVER" not in out
    code, out = await wired("apply", str(mistyped), "--yes")
    assert code == 1, out
    assert "Apply complete" not in out
    code, out = await wired("plan", str(good), "--detailed-exitcode")
    assert code == 0, out


async def test_nothing_answers_is_an_error_not_no_changes(tmp_path: Path) -> None:
    """With no server answering, plan (with and without --detailed-exitcode) and apply exit 1
    and name every endpoint with its cause."""
    ports = [free_port() for _ in range(2)]
    spec = tmp_path / "silent.yaml"
    spec.write_text(
        "apiVersion: wired/v1\nkind: WiringSpec\nmetadata: {name: silent}\nservers:\n"
        f'  t1: {{endpoint: "opc.tcp://127.0.0.1:{ports[0]}", timeout: 2s}}\n'
        f'  p1: {{endpoint: "opc.tcp://127.0.0.1:{ports[1]}", timeout: 2s}}\n'
        "wires:\n  - {required: t1/NORTH_CLIENT, provided: p1/SyncServer}\n"
    )
    for args in (("plan",), ("plan", "--detailed-exitcode"), ("apply", "--yes")):
        code, out = await wired(args[0], str(spec), *args[1:])
        assert code == 1, out
        for port in ports:
            assert f"at opc.tcp://127.0.0.1:{port}: connection refused" in out
        assert "No changes. The cell matches" not in out
        assert "Apply complete" not in out
    code, out = await wired("plan", str(spec), "--json")
    document = json.loads(out)
    assert (code, document["result"]["reason"]) == (1, "ServerUnreachable")
    assert {s["server"] for s in document["unreachable"]} == {"t1", "p1"}


async def apply_on_a_terminal(spec: Path, answer: str | None, *extra: str) -> tuple[int, str]:
    """``wired apply SPEC`` with a pseudo-terminal as stdin, answering ``answer`` at the
    question (None: expect no question)."""
    leader, follower = pty.openpty()
    try:
        process = await asyncio.create_subprocess_exec(
            WIRED,
            "apply",
            str(spec),
            *extra,
            stdin=follower,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        assert process.stdout is not None
        seen = b""
        if answer is not None:
            while b"Enter a value:" not in seen:
                chunk = await asyncio.wait_for(process.stdout.read(256), timeout=60)
                assert chunk, seen.decode()
                seen += chunk
            assert b"Do you want to perform these actions?" in seen
            os.write(leader, answer.encode() + b"\n")
        rest, _ = await asyncio.wait_for(process.communicate(), timeout=60)
        assert process.returncode is not None
        return process.returncode, (seen + rest).decode()
    finally:
        os.close(leader)
        os.close(follower)


async def test_apply_asks_on_a_terminal(cell: SimulatedCell, tmp_path: Path) -> None:
    """On a terminal apply shows the plan and asks: 'no' calls nothing (exit 1), 'yes' wires;
    --yes does not ask."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    code, out = await apply_on_a_terminal(spec, "no")
    assert code == 1, out
    assert "+ turntable1/NORTH_CLIENT" in out
    assert "Apply cancelled." in out
    assert wired_to(cell, "turntable1", "NORTH") is None
    code, out = await apply_on_a_terminal(spec, "yes")
    assert code == 0, out
    assert "Apply complete." in out
    assert wired_to(cell, "turntable1", "NORTH") is not None
    await cell.stop_machine("turntable2", forget_wirings=True)
    await cell.start_machine("turntable2")
    code, out = await apply_on_a_terminal(spec, None, "--yes")
    assert code == 0, out
    assert "Enter a value" not in out


async def test_apply_warns_of_a_daemon_governing_the_cell(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """With a daemon answering for the same spec name, apply says so before it acts."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(spec_text(cell, wires_of(cell)))
    async with running_daemon(spec, "--dry-run") as daemon:
        code, out = await wired("apply", str(spec), "--yes", "--daemon-url", daemon.url)
    assert code == 0, out
    assert f"A wired daemon at {daemon.url} governs this cell (e2e-cell" in out


async def test_daemon_keeps_the_wire_a_typo_would_remove(
    cell: SimulatedCell, tmp_path: Path
) -> None:
    """A running daemon meeting a typo'd Id: SpecResolved=False (UnknownCapability), Ready
    False with that reason, a spec.unresolved event, the side stays wired; fixing resumes."""
    spec = tmp_path / "spec.yaml"
    good = spec_text(cell, wires_of(cell), prune=True)
    spec.write_text(good)
    plotter = provider_of(cell, TYPO_SIDE).partition("/")[0]
    async with running_daemon(spec) as daemon:
        assert await cell.wait_until(
            lambda: wired_to(cell, "turntable2", "NORTH") == plotter, within=20
        )
        # The side's commissioning call is logged after it took effect: count from after it.
        await daemon.wait_for_event(
            "wire.applied",
            within=20,
            where=lambda e: str(e.get("key")).startswith(f"call:{TYPO_SIDE}:"),
        )
        before = len(daemon.events)
        spec.write_text(good.replace(f"{TYPO_SIDE},", f"{TYPO_SIDE}T,"))
        event = await daemon.wait_for_event("spec.unresolved", within=20)
        assert "did you mean NORTH_CLIENT?" in event["message"]
        conditions = {c["type"]: c for c in (await daemon.status())["conditions"]}
        assert conditions["SpecResolved"]["status"] == "False"
        assert conditions["SpecResolved"]["reason"] == "UnknownCapability"
        assert (conditions["Ready"]["status"], conditions["Ready"]["reason"]) == (
            "False",
            "UnknownCapability",
        )
        await asyncio.sleep(1.5)  # passes go on; none may unwire the side
        assert wired_to(cell, "turntable2", "NORTH") == plotter
        calls = [e for e in daemon.events[before:] if e.get("event") == "wire.applied"]
        assert not [e for e in calls if TYPO_SIDE in str(e)], calls
        spec.write_text(good)

        async def resolved() -> bool:
            conditions = {c["type"]: c for c in (await daemon.status())["conditions"]}
            return conditions["SpecResolved"]["status"] == "True"

        deadline = asyncio.get_running_loop().time() + 20
        while not await resolved():
            assert asyncio.get_running_loop().time() < deadline, "SpecResolved stayed False"
            await asyncio.sleep(0.1)
