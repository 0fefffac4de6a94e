"""Over three lab cells (24 servers), a repair re-scans the one server that changed.

The daemon runs as deployed (a child process) over copies of the lab cell served by two
worker processes; a wire is removed behind its back with a plain asyncua ClearWiring, and
the daemon's own metrics must show that only that turntable's server was browsed again.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from asyncua import Client, ua

from tests.e2e.harness import Daemon, running_daemon
from tests.waits import eventually
from wired.sim.right_wiring import correct_wiring
from wired.sim.scale import Fleet, FleetReport, replicate
from wired.sim.topology import default_topology_path, load_topology

pytestmark = pytest.mark.timeout(240)

COPIES = 3
VICTIM = "c001-turntable1"


@pytest.fixture(scope="module")
def fleet() -> Iterator[tuple[FleetReport, list[tuple[str, str]]]]:
    topology = load_topology(default_topology_path())
    wires = [
        (f"{w.turntable}/{w.local_capability_id}", f"{w.remote_machine}/{w.remote_capability_id}")
        for copy in replicate(topology, COPIES)
        for w in correct_wiring(copy)
    ]
    with Fleet(topology, copies=COPIES, processes=2) as running:
        yield running.start(within=180), wires


async def quiet_scans(daemon: Daemon, *, within: float) -> dict[str, float]:
    """The scan counts once two scrapes half a second apart agree: every scan the daemon
    had begun (a call's confirming scan) is counted."""
    last: list[dict[str, float]] = [await daemon.scans()]

    async def unchanged() -> dict[str, float]:
        now = await daemon.scans()
        same, last[0] = now == last[0], now
        return now if same else {}

    return await eventually(unchanged, within=within, interval=0.5, what="the scans quiet")


async def listed(client: Client, capability: str) -> int:
    folder = client.get_node(f"ns=2;s=capability/{capability}")
    for child in await folder.get_children():
        if (await child.read_browse_name()).Name == "Wirings":
            return len(await child.get_children())
    raise AssertionError(f"{capability} has no Wirings")


async def test_a_repair_rescans_only_the_changed_server(
    fleet: tuple[FleetReport, list[tuple[str, str]]], tmp_path: Path
) -> None:
    """After ClearWiring on one turntable side, the side is wired again and, between the
    two scrapes, only that turntable's server was browsed again (a new session aside)."""
    report, wires = fleet
    spec = tmp_path / "fleet.yaml"
    text = spec_text_for(report.endpoints, wires)
    spec.write_text(text)
    async with running_daemon(spec, ready_within=120) as daemon:
        await daemon.ready(within=120, interval=0.2)
        before = await quiet_scans(daemon, within=30)
        first = await daemon.scans_by_cause()
        assert set(before) == set(report.endpoints)
        async with Client(report.endpoints[VICTIM]) as client:
            wiring = client.get_node("ns=2;s=capability/Wiring")
            method = client.get_node("ns=2;s=capability/Wiring/ClearWiring")
            args = [ua.Variant(x, ua.VariantType.String) for x in ("NORTH_CLIENT", "", "")]
            await wiring.call_method(method, *args)
            assert await listed(client, "NORTH_CLIENT") == 0

            async def repaired() -> bool:
                return await listed(client, "NORTH_CLIENT") == 1

            await eventually(repaired, within=30, interval=0.02, what="NORTH_CLIENT rewired")

        async def victim_rescanned() -> bool:
            return (await daemon.scans())[VICTIM] > before[VICTIM]

        await eventually(victim_rescanned, within=10, what=f"{VICTIM} scanned again")
        await quiet_scans(daemon, within=30)
        after = await daemon.scans_by_cause()
    # A server whose session was lost and remade meanwhile (a loaded machine) is scanned
    # on its new session; that is not the repair's doing. Every other scan is.
    rescanned = {
        server
        for (server, cause), count in after.items()
        if count > first.get((server, cause), 0.0) and cause != "session"
    }
    assert rescanned == {VICTIM}, {k: v - first.get(k, 0.0) for k, v in after.items()}


def spec_text_for(endpoints: dict[str, str], wires: list[tuple[str, str]]) -> str:
    """A spec of the fleet (resync far away: only events trigger a scan here)."""
    lines = ["apiVersion: wired/v1", "kind: WiringSpec", "metadata: {name: fleet}", "servers:"]
    lines += [f'  {n}: {{endpoint: "{e}"}}' for n, e in sorted(endpoints.items())]
    lines += ["wires:"] + [f"  - {{required: {r}, provided: {p}}}" for r, p in wires]
    lines.append("policy: {prune: true, resync: 10m}")
    return "\n".join(lines) + "\n"
