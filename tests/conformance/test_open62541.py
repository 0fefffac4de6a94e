"""The kit against a third OPC UA stack: a gripper provider on open62541, through its Python
binding o6, written from docs/information-model.md and the published types alone
(examples/open62541).

o6 2.2.0's server listens on every interface and cannot report a port bound to 0, so the
gripper and the kit run in a network namespace of their own that has only loopback
(``unshare --net``; in a user namespace of its own too where that is the only way
permitted), on a fixed port: tests/conformance/o6_netns.py, run in a child process with this
interpreter. o6 has its own interpreter, never this one: importing o6 starts its ten-minute
Script Mode timer (no o6 Credential here), at the end of which it ends the process that
imported it. ``WIRED_O6_PYTHON`` names it, else ``.venv-o6`` (``make o6`` builds it, ``make
test`` too). Without it, or where no such namespace is permitted, the test skips, saying why.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from wired.conformance import Cases

ROOT = Path(__file__).resolve().parents[2]
RUN_WAIT = 110.0
"""Seconds the driver may take in all (its own bounds: 30 s to start the gripper, 60 s for
the kit, 5 s and 5 more to stop it)."""
UNSHARES = (["unshare", "--net"], ["unshare", "--user", "--map-root-user", "--net"])
"""A network namespace of its own: as root; else in a user namespace of its own too (where
unprivileged user namespaces are allowed)."""


def _o6_python() -> str | None:
    """``WIRED_O6_PYTHON``, else the repository's .venv-o6: the interpreter that has o6."""
    named = os.environ.get("WIRED_O6_PYTHON")
    if named:
        return named
    venv = ROOT / ".venv-o6/bin/python"
    return str(venv) if venv.exists() else None


def _why_no_o6(python: str | None) -> str | None:
    """Why ``python`` cannot run the gripper, or None when it can."""
    if python is None:
        return "no o6 interpreter: set WIRED_O6_PYTHON or build .venv-o6 (make o6)"
    # Looked up without importing it (an import would start its timer in the probe too).
    probe = "import importlib.util, sys; sys.exit(importlib.util.find_spec('o6') is None)"
    try:
        found = subprocess.run([python, "-c", probe], timeout=30, check=False).returncode == 0
    except OSError as error:
        return f"the o6 interpreter {python} cannot run: {error}"
    return None if found else f"o6 is not installed for {python}"


def _unshare() -> tuple[list[str], str | None]:
    """The first of ``UNSHARES`` permitted here, or why none is."""
    refusals = []
    for unshare in UNSHARES:
        try:
            probe = subprocess.run(
                [*unshare, "--", "ip", "link", "set", "lo", "up"],
                capture_output=True,
                text=True,
                timeout=30,
                check=False,
            )
        except OSError as error:
            return [], f"unshare or ip is missing ({error}): o6 cannot be confined to loopback"
        if probe.returncode == 0:
            return unshare, None
        refusals.append(f"{' '.join(unshare)}: {probe.stderr.strip()}")
    why = "; ".join(refusals)
    return [], f"no network namespace is permitted here, and o6 listens on every interface: {why}"


O6_PYTHON = _o6_python()
UNSHARE: list[str] = []
WHY_NOT = _why_no_o6(O6_PYTHON)
if WHY_NOT is None:
    UNSHARE, WHY_NOT = _unshare()
pytestmark = [
    pytest.mark.skipif(WHY_NOT is not None, reason=str(WHY_NOT)),
    pytest.mark.timeout(RUN_WAIT + 20),
]


async def run_in_netns(report: Path, log: Path) -> tuple[int, str]:
    """``python -m tests.conformance.o6_netns`` in a network namespace of its own: its exit
    code and stderr. On overrun its whole process group (the gripper in it) is killed."""
    process = await asyncio.create_subprocess_exec(
        *UNSHARE,
        "--",
        sys.executable,
        "-m",
        "tests.conformance.o6_netns",
        "--python",
        str(O6_PYTHON),
        "--report",
        str(report),
        "--log",
        str(log),
        cwd=ROOT,
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.PIPE,
        start_new_session=True,
    )
    try:
        async with asyncio.timeout(RUN_WAIT):
            _, stderr = await process.communicate()
    except TimeoutError:
        pytest.fail(f"the o6 driver did not end within {RUN_WAIT:g} s")
    finally:
        # Whatever is left of its group (unshare execs the driver, so its pid is the group's).
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        if process.returncode is None:
            await process.wait()
    return process.returncode, stderr.decode(errors="replace")


async def test_command_on_o6_gripper_passes_every_case_that_applies(tmp_path: Path) -> None:
    """``wired conformance GRIPPER --write --restart-cmd 'kill -USR2 PID'`` on the o6 gripper,
    both in a namespace of loopback only, exits 0: every case passes (the provider's,
    MaxWirings, ImplementedBy, model-change events and the restart among them) or is not
    applicable with its reason; wires restored."""
    report, log_file = tmp_path / "report.json", tmp_path / "gripper.log"
    code, stderr = await run_in_netns(report, log_file)
    log = (log_file.read_text(errors="replace") if log_file.exists() else "")[-2000:]
    assert report.exists(), (code, stderr[-3000:], log)
    [server] = json.loads(report.read_text(encoding="utf-8"))["servers"]
    results = server["results"]
    failures = [
        (r["id"], r["expected"], r["got"])
        for r in results
        if r["verdict"] != "pass" and r["verdict"] != "not applicable"
    ]
    assert code == 0, (failures, stderr[-3000:], log)
    verdicts = {r["id"]: r["verdict"] for r in results}
    assert set(verdicts.values()) == {"pass", "not applicable"}, failures
    assert all(r["note"] for r in results if r["verdict"] == "not applicable")
    passed = {case for case, verdict in verdicts.items() if verdict == "pass"}
    assert {
        Cases.IMPLEMENTED_BY.id,
        Cases.MAX_WIRINGS.id,
        Cases.WIRING_METHODS.id,
        Cases.PROVIDED_ADDS.id,
        Cases.PROVIDED_IDEMPOTENT.id,
        Cases.ENDPOINT_FORMS.id,
        Cases.REFUSE_WRONG_TYPE.id,
        Cases.REFUSE_UNREACHABLE.id,
        Cases.REFUSE_MALFORMED.id,
        Cases.CLEAR_ONE.id,
        Cases.CLEAR_ALL.id,
        Cases.CLEAR_MISSING.id,
        Cases.MAX_WIRINGS_ENFORCED.id,
        Cases.MODEL_CHANGE_EVENT.id,
        Cases.RESTART.id,
    } <= passed
    assert server["restored"] is True
