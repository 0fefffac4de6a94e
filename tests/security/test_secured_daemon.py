"""``wired run`` against secured actors: commissioning, refusals, secrets, foreign endpoints."""

from __future__ import annotations

import asyncio
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.e2e.harness import running_daemon
from tests.integration.sdk_cell import GRIPPER_URI
from tests.security.support import listener, make_pki, secured_robot
from tests.waits import eventually
from wired.actor import Account, RemoteCapability, UserDirectory, Wire, hash_password
from wired.actor.pki import create_pki
from wired.contract import WIRING_ROLE, Dialect
from wired.sim.cell import SimulatedCell, start_cell
from wired.sim.security import CellSecurity

ROOT = Path(__file__).resolve().parents[2]
SECURED_SPEC = ROOT / "config" / "factory-in-a-box-secured.yaml"
SECRET = "s3cret-wire-pw-7f3a"
USERS = UserDirectory(
    [
        Account("wired", hash_password(SECRET), frozenset({WIRING_ROLE})),
        Account("viewer", hash_password(SECRET), frozenset({"Operator"})),
    ]
)


def secured_spec(
    cell: SimulatedCell, pki_root: Path, *, user: str = "wired", env: str | None = None
) -> str:
    """config/factory-in-a-box-secured.yaml for the running cell: its endpoints, this PKI."""
    text = SECURED_SPEC.read_text()
    for machine in cell.machines:
        port = next(m.port for m in cell.topology.machines if m.id == machine)
        text = text.replace(f'"opc.tcp://127.0.0.1:{port}"', f'"{cell.endpoint(machine)}"')
    text = text.replace("pki/", f"{pki_root}/").replace("username: wired", f"username: {user}")
    if env is not None:
        text = re.sub(r"passwordFile: [^}]+", f"passwordEnv: {env}", text)
    return text


def count_refused_calls(cell: SimulatedCell) -> Callable[[], int]:
    """Count, on every turntable, the wiring calls refused by the wiring-role rule."""
    refused = [0]
    for machine_id, runner in cell.runners.items():
        access = runner.sdk.access if runner.sdk else None
        if access is None or not machine_id.startswith("turntable"):
            continue
        original = access._calls_wiring_method

        def counting(body: object, original: Callable[[object], bool] = original) -> bool:
            calls = original(body)
            refused[0] += int(calls)
            return calls

        access._calls_wiring_method = counting  # type: ignore[method-assign]
    return lambda: refused[0]


@pytest.mark.parametrize("policy", ["Basic256Sha256", "Aes256_Sha256_RsaPss"])
async def test_daemon_commissions_the_secured_cell(tmp_path: Path, policy: str) -> None:
    """Over SignAndEncrypt only, with a file-held password, the daemon wires the whole cell,
    with Basic256Sha256 and with an Aes policy named as the spec names it."""
    pki = create_pki(tmp_path / "pki", [m.id for m in _topology_machines()])
    (tmp_path / "pki" / "wired.password").write_text(SECRET + "\n")
    async with start_cell(security=CellSecurity(pki, users=USERS)) as cell:
        spec = tmp_path / "spec.yaml"
        text = secured_spec(cell, tmp_path / "pki")
        spec.write_text(text.replace("policy: Basic256Sha256", f"policy: {policy}"))
        assert f"policy: {policy}" in spec.read_text()
        async with running_daemon(spec) as daemon:
            assert await cell.wait_until(lambda: cell.counters().finished > 1, within=60)
            assert len(daemon.named("wire.applied")) >= 8
            _, status = await daemon.get("/status")
        assert cell.conflicts == 0
    assert SECRET not in "\n".join(daemon.lines)
    assert SECRET not in status


async def test_user_without_wiring_role_is_a_permanent_access_denied(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A refused user fails permanently with AccessDenied, is not retried, and stays secret."""
    pki = create_pki(tmp_path / "pki", [m.id for m in _topology_machines()])
    monkeypatch.setenv("WIRED_TEST_PASSWORD", SECRET)
    async with start_cell(security=CellSecurity(pki, users=USERS)) as cell:
        spec = tmp_path / "spec.yaml"
        spec.write_text(
            secured_spec(cell, tmp_path / "pki", user="viewer", env="WIRED_TEST_PASSWORD")
        )
        refused = count_refused_calls(cell)
        async with running_daemon(spec) as daemon:
            failed = await daemon.wait_for_event("wire.failed", within=30)
            assert failed["reason"] == "AccessDenied", failed
            assert failed["permanent"] is True, failed
            # Under load the first calls of the other wires come over seconds: wait until
            # the refusals stop (3 s without one), then no retry may follow.
            seen: list[int] = []

            async def settled() -> bool:
                seen.append(refused())
                return len(seen) >= 4 and len(set(seen[-4:])) == 1

            await eventually(settled, within=60, interval=1.0, what="the refusals stopped")
            first = refused()
            await asyncio.sleep(5)  # a window in which retries would show; at most a stray one
            assert refused() - first <= 2, (first, refused())
            assert refused() <= 2 * 8
            _, status = await daemon.get("/status")
        assert cell.side("turntable1", "NORTH").wire is None
    assert SECRET not in "\n".join(daemon.lines)
    assert SECRET not in status


async def test_foreign_wire_is_reported_and_never_contacted(tmp_path: Path) -> None:
    """A wire to an endpoint outside the spec is a foreign wire; nobody connects to it."""
    pki = make_pki(tmp_path / "pki")
    # Unsecured robot: `wired discover --spec` does not apply the spec's security yet.
    async with listener() as bait, secured_robot(pki, secured=False) as robot:

        async def pretend(local: object, wire: Wire) -> RemoteCapability:
            return RemoteCapability("ns=2;i=1", "GripServer", GRIPPER_URI, True, Dialect.NATIVE, {})

        robot.host.checker.check = pretend  # type: ignore[method-assign]
        await robot.host.set_wiring(
            "GripperClient", Wire("GripServer", bait.url, "ns=2;i=1", "Default")
        )
        spec = tmp_path / "spec.yaml"
        spec.write_text(
            "apiVersion: wired/v1\nkind: WiringSpec\nmetadata: {name: foreign}\n"
            f'servers:\n  robot:\n    endpoint: "{robot.url}"\n'
            "wires: []\npolicy: {prune: false, resync: 1s}\n"
        )
        discover = await asyncio.create_subprocess_exec(
            str(Path(sys.executable).parent / "wired"), "discover", "--spec", str(spec),
            stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
            env={**os.environ},
        )  # fmt: skip
        out, err = await asyncio.wait_for(discover.communicate(), timeout=60)
        assert "foreign_wire" in out.decode(), (out.decode(), err.decode()[-2000:])
        async with running_daemon(spec):
            await asyncio.sleep(3)  # at least two resyncs
        assert bait.accepted == []


def _topology_machines() -> list[object]:
    from wired.sim.topology import default_topology_path, load_topology

    return list(load_topology(default_topology_path()).machines)


async def test_daemon_refuses_servers_whose_certificate_it_does_not_trust(tmp_path: Path) -> None:
    """With trustList naming another CA, the daemon opens no session and wires nothing."""
    pki = create_pki(tmp_path / "pki", [m.id for m in _topology_machines()])
    (tmp_path / "pki" / "wired.password").write_text(SECRET + "\n")
    stranger = create_pki(tmp_path / "other", ["nobody"])
    async with start_cell(security=CellSecurity(pki, users=USERS)) as cell:
        text = secured_spec(cell, tmp_path / "pki").replace(
            f"trustList: {tmp_path / 'pki'}/trusted", f"trustList: {stranger.trust_dir}"
        )
        assert str(stranger.trust_dir) in text
        spec = tmp_path / "spec.yaml"
        spec.write_text(text)
        async with running_daemon(spec) as daemon:
            await daemon.wait_for_event("server.down", within=20)
            await asyncio.sleep(2)
            assert daemon.named("wire.applied") == []
        assert cell.side("turntable1", "NORTH").wire is None
