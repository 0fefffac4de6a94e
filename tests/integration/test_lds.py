"""Asking a real OPC UA discovery server (node-opcua's LDS): what it lists, and bad answers.

node-opcua's LDS from npm, on loopback (tests/discovery_server); the simulated machines
register with it as ``wired sim --lds`` makes them. FindServersOnNetwork (the LDS-ME's
mDNS side) is asked too; whether multicast reaches other hosts is not tried here.
"""

from __future__ import annotations

import asyncio
import io
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.discovery_server.process import free_port, needs_node, running_lds, trust_ca
from tests.waits import eventually
from wired.actor.pki import create_pki
from wired.commands.discover import discover_main
from wired.commands.export import export_main
from wired.model.location import AMBIGUOUS, locate
from wired.opcua.lds import ask, ask_all
from wired.sim.blackhole import black_hole
from wired.sim.cell import start_cell
from wired.sim.registration import Registration, register
from wired.sim.security import CellSecurity
from wired.sim.topology import default_topology_path, load_topology
from wired.spec import load_spec_bytes

pytestmark = [pytest.mark.timeout(180), needs_node]


@pytest.fixture(scope="module")
def lds(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with running_lds(tmp_path_factory.mktemp("lds")) as url:
        yield url


async def test_the_lds_lists_each_running_machine_at_the_endpoint_clients_use(lds: str) -> None:
    """Every machine of the lab cell is listed by its ApplicationUri at its public endpoint
    (its proxy's port) while it runs, and no longer once the cell has stopped."""
    async with start_cell(discovery=[lds]) as cell:
        answer = await ask(lds, request_timeout=5)
        assert answer.error is None, answer.error
        listed = {r.application_uri: r.endpoint for r in answer.registrations}
        for machine in cell.machines:
            assert listed[f"urn:wired:{machine}"] == cell.endpoint(machine), listed
        assert any(r.discovery_server for r in answer.registrations)
    after = await ask(lds, request_timeout=5)
    assert not {r.application_uri for r in after.registrations} & {
        f"urn:wired:{m}" for m in cell.machines
    }


async def test_a_discovery_server_that_is_down_or_mute_is_an_answer_naming_it() -> None:
    """A port where nothing listens and a black hole that never answers are each an Answer
    with the reason, within the timeout; neither raises."""
    dead = f"opc.tcp://127.0.0.1:{free_port()}"
    async with black_hole() as hole:
        down, mute = await ask_all([dead, hole.url], request_timeout=1.0)
    assert down.source == dead
    assert "refused" in (down.error or ""), down
    assert mute.source == hole.url
    assert "no answer within 1 s" in (mute.error or ""), mute


async def test_two_discovery_servers_that_disagree_place_the_machine_nowhere(
    lds: str, tmp_path: Path
) -> None:
    """A second LDS lists plotter1's ApplicationUri at another endpoint: asked together,
    the two place it nowhere (AmbiguousLocation naming both endpoints)."""
    with running_lds(tmp_path / "second") as second:
        async with start_cell(discovery=[lds]) as cell:
            elsewhere = cell.endpoint("plotter2")
            await register(second, Registration("urn:wired:plotter1", "plotter1", elsewhere))
            answers = await ask_all([lds, second], request_timeout=5)
            found = locate(["urn:wired:plotter1", "urn:wired:plotter2"], answers)
    assert (found["urn:wired:plotter1"].cause or "").startswith(AMBIGUOUS)
    assert cell.endpoint("plotter1") in (found["urn:wired:plotter1"].cause or "")
    assert elsewhere in (found["urn:wired:plotter1"].cause or "")
    assert found["urn:wired:plotter2"].endpoint == elsewhere


async def test_export_with_the_lds_writes_machines_by_identity_and_discover_lists_them(
    lds: str, tmp_path: Path
) -> None:
    """``wired export --lds`` writes each registered machine by its applicationUri with the
    LDS under discovery:, and the file loads; ``wired discover --lds`` scans every one."""
    async with start_cell(discovery=[lds]) as cell:
        await cell.wire_correctly()
        out, err = io.StringIO(), io.StringIO()
        code = await asyncio.to_thread(export_main, ["--lds", lds], stdout=out, stderr=err)
        assert code == 0, err.getvalue()
        spec = load_spec_bytes(out.getvalue().encode(), source="exported").spec
        assert spec.discovery is not None
        assert spec.discovery.servers == [lds]
        assert len(spec.servers) == len(cell.machines)
        for name, entry in spec.servers.items():  # named as each registered itself
            assert entry.endpoint is None
            assert entry.application_uri == f"urn:wired:{name}"
        assert len(spec.wires) == len(cell.plan())
        listed, errors = io.StringIO(), io.StringIO()
        code = await asyncio.to_thread(
            discover_main, ["--lds", lds, "--json"], stdout=listed, stderr=errors
        )
        # 2 would be findings of the cell itself (a provider's listing that lags its
        # consumer's); 3 a server that did not answer, 1 an error: neither may happen.
        assert code in (0, 2), errors.getvalue()
        for machine in cell.machines:
            assert cell.endpoint(machine) in listed.getvalue()


async def test_an_lds_that_does_not_answer_fails_discover_naming_it() -> None:
    """``wired discover --lds`` with a dead discovery server exits 1 naming it."""
    dead = f"opc.tcp://127.0.0.1:{free_port()}"
    errors = io.StringIO()
    code = await asyncio.to_thread(
        discover_main, ["--lds", dead, "--timeout", "1"], stdout=io.StringIO(), stderr=errors
    )
    assert code == 1
    assert f"the discovery server {dead} did not answer" in errors.getvalue()


async def test_a_secured_cell_registers_where_security_none_is_refused(tmp_path: Path) -> None:
    """An LDS as node-opcua ships it (no RegisterServer on security None, no unknown
    certificate; the plant's CA trusted) lists the machines of the secured cell, which
    register over SignAndEncrypt with their certificates; the unsecured cell's it refuses."""
    topology = load_topology(default_topology_path())
    names = [machine.id for machine in topology.machines]
    pki = create_pki(tmp_path / "pki", names)
    trust_ca(tmp_path / "lds", pki)
    with running_lds(
        tmp_path / "lds", unsecured_registration=False, accept_unknown=False
    ) as strict:
        async with start_cell(discovery=[strict]):
            refused = await ask(strict, request_timeout=5)
        async with start_cell(security=CellSecurity(pki), discovery=[strict]):

            async def all_listed() -> bool:
                answer = await ask(strict, request_timeout=5)
                uris = {r.application_uri for r in answer.registrations}
                return uris >= {f"urn:wired:{name}" for name in names}

            # a refused registration is tried again within seconds (1 s, doubling)
            await eventually(all_listed, within=20, what="every secured machine listed")
    assert {r.application_uri for r in refused.registrations if not r.discovery_server} == set()
