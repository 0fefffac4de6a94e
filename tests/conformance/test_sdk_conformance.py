"""The SDK's own actors against the conformance kit: every case that applies passes."""

from __future__ import annotations

from pathlib import Path

from tests.conformance.servers import prototype_station, station
from tests.integration.sdk_cell import PUBLISHED_GRIPPER, Gripper, robot_server
from wired.actor import Wire
from wired.conformance import Cases, Report, RunOptions, Side, Verdict, run_conformance


def _by_verdict(report: Report, verdict: Verdict) -> set[str]:
    return {r.case.id for r in report.results if r.verdict is verdict}


async def test_sdk_station_passes_every_case(tmp_path: Path, gripper: Gripper) -> None:
    """A wired SDK station passes every case, the restart included, and keeps its wire."""
    async with station(tmp_path) as st:
        assert st.host is not None
        wire = Wire("GripServer", gripper.url, gripper.capability.node_id, "Default")
        await st.host.set_wiring("GripperClient", wire)
        options = RunOptions(write=True, remotes=[gripper.url], restart=st.restart)
        report = await run_conformance(st.url, options)
        assert st.host is not None
        kept = list(st.host.capability("GripperClient").wires.values())
    assert [r for r in report.results if r.verdict is Verdict.FAIL] == []
    assert _by_verdict(report, Verdict.NOT_APPLICABLE) == {Cases.PROTOTYPE_CAPABILITY.id}
    assert {r.case.id for r in report.results} == {c.id for c in Cases.all()}
    assert report.restored is True
    assert [a.wire for a in kept] == [wire]


async def test_sdk_robot_passes_every_case_that_applies(gripper: Gripper) -> None:
    """The integration tests' robot, knowing the published gripper type, fails nothing;
    MaxWirings and restart do not apply to it."""
    async with robot_server(definitions=[PUBLISHED_GRIPPER]) as robot:
        report = await run_conformance(robot.url, RunOptions(write=True, remotes=[gripper.url]))
    assert report.failures == ()
    assert report.verdict_of(Cases.MAX_WIRINGS_ENFORCED.id) is Verdict.NOT_APPLICABLE
    assert report.verdict_of(Cases.RESTART.id) is Verdict.SKIPPED
    assert report.verdict_of(Cases.REQUIRED_REPLACES.id) is Verdict.PASS
    assert report.verdict_of(Cases.REFUSE_WRONG_SIGNATURE.id) is Verdict.PASS
    assert report.restored is True


async def test_read_only_run_skips_write_cases_and_changes_nothing(
    tmp_path: Path, gripper: Gripper
) -> None:
    """Without write the write cases are skipped with the reason and no wire is touched."""
    async with station(tmp_path) as st:
        report = await run_conformance(st.url, RunOptions(remotes=[gripper.url]))
    write = {c.id for c in Cases.all() if c.side is Side.WRITE}
    assert _by_verdict(report, Verdict.SKIPPED) == write
    assert all("--write" in r.note for r in report.results if r.case.id in write)
    assert report.restored is None
    assert report.failures == ()


async def test_prototype_dialect_runs_what_applies(gripper: Gripper) -> None:
    """Prototype units pass the cases that apply; the native-only ones are not applicable."""
    async with prototype_station() as url:
        report = await run_conformance(url, RunOptions(write=True, remotes=[gripper.url]))
    assert report.failures == ()
    assert _by_verdict(report, Verdict.NOT_APPLICABLE) == {
        Cases.CAPABILITY_PROPERTIES.id,
        Cases.MAX_WIRINGS.id,
        Cases.IMPLEMENTED_BY.id,
        Cases.WIRE_PROPERTIES.id,
        Cases.WIRE_TARGETS.id,
        Cases.WIRING_CAPABILITY.id,
        Cases.WIRING_METHODS.id,
        Cases.PROVIDED_ADDS.id,
        Cases.PROVIDED_IDEMPOTENT.id,
        Cases.ENDPOINT_FORMS.id,
        Cases.CLEAR_ONE.id,
        Cases.CLEAR_MISSING.id,
        Cases.MAX_WIRINGS_ENFORCED.id,
        Cases.REFUSAL_STATUS.id,
        Cases.ARGUMENT_RESULTS.id,
    }
    assert report.verdict_of(Cases.PROTOTYPE_CAPABILITY.id) is Verdict.PASS
    assert report.verdict_of(Cases.REQUIRED_REPLACES.id) is Verdict.PASS
    assert report.verdict_of(Cases.CLEAR_ALL.id) is Verdict.PASS
    assert report.restored is True


async def test_unreachable_server_is_reported_not_raised() -> None:
    """A server nobody answers at gives a report saying so, with no results."""
    from wired.conformance.runner import _free_endpoint

    report = await run_conformance(_free_endpoint("127.0.0.1"), RunOptions(timeout=2.0))
    assert not report.reachable
    assert report.error
    assert report.results == ()


async def test_simulated_turntable_passes_every_case_that_applies() -> None:
    """A wired.sim turntable (an SDK server) fails nothing, with the cell's stations as remotes."""
    from wired.sim.cell import start_cell

    async with start_cell() as cell:
        ids = [m.id for m in cell.topology.machines]
        turntable = next(m.id for m in cell.topology.machines if m.kind.value == "turntable")
        remotes = [cell.endpoint(m) for m in ids if m != turntable]
        report = await run_conformance(
            cell.endpoint(turntable), RunOptions(write=True, remotes=remotes)
        )
    assert report.failures == ()
    assert report.verdict_of(Cases.MAX_WIRINGS_ENFORCED.id) is Verdict.PASS
    assert report.verdict_of(Cases.REFUSE_MISSING_MEMBER.id) is Verdict.PASS
    assert report.restored is True
