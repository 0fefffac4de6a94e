"""``wired export`` round trips: export a running cell, then ``plan`` the result shows no changes.

Three cells, all on 127.0.0.1 with ports chosen by the OS: the simulated lab cell wired as
the shipped spec says, a cell in the prototype dialect, and a half-wired lab cell whose
unwired sides the export lists with their compatible providers. The command runs in a
thread (it has its own event loop) while the servers run in the test's loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
from collections.abc import AsyncIterator, Sequence
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.integration.sdk_cell import GRIPPER
from wired.actor import ActorHost, Capability, Wire, endpoint_url, new_server, stop_server
from wired.commands.apply import apply_once
from wired.commands.export import EXIT_OK, EXIT_UNREACHABLE, export_main
from wired.commands.plan import plan_once
from wired.sim import SimulatedCell, start_cell
from wired.spec import WiringSpec, load_spec

pytestmark = pytest.mark.timeout(120)

SHIPPED = Path(__file__).resolve().parents[2] / "config" / "factory-in-a-box.yaml"


@dataclass(frozen=True)
class Exported:
    """What one run of ``wired export`` gave."""

    code: int
    text: str
    err: str


async def export(*argv: str) -> Exported:
    """Run ``wired export`` in a thread; its exit code, the file it wrote (if -o) or stdout."""
    out, err = io.StringIO(), io.StringIO()
    code = await asyncio.to_thread(export_main, list(argv), stdout=out, stderr=err)
    text = out.getvalue()
    if "-o" in argv:
        target = Path(argv[argv.index("-o") + 1])
        text = target.read_text(encoding="utf-8") if target.exists() else ""
    return Exported(code, text, err.getvalue())


async def plan_exit(path: Path) -> tuple[int, str]:
    """``wired plan --detailed-exitcode`` on ``path``: the exit code and what it printed."""
    out = io.StringIO()
    code = await plan_once(path, detailed_exitcode=True, out=out)
    return code, out.getvalue()


def shipped_spec_for(cell: SimulatedCell, *, omit: Sequence[str] = ()) -> str:
    """The shipped spec with the running cell's endpoints, minus the wires of ``omit``."""
    shipped = load_spec(SHIPPED).spec
    lines = ["apiVersion: wired/v1", "kind: WiringSpec", "metadata: {name: lab}", "servers:"]
    lines += [f'  {name}: {{endpoint: "{cell.endpoint(name)}"}}' for name in shipped.servers]
    wires = [w for w in shipped.wires if w.required not in omit]
    lines.append("wires:" if wires else "wires: []")
    lines += [f"  - {{required: {w.required}, provided: {w.provided}}}" for w in wires]
    lines.append("policy: {prune: true}")
    return "\n".join(lines) + "\n"


def wires_by_endpoint(spec: WiringSpec) -> set[tuple[str, str, str, str]]:
    """A spec's wires as (consumer endpoint, Id, provider endpoint, Id): free of the names."""
    at = {name: server.endpoint.rstrip("/") for name, server in spec.servers.items()}
    found = set()
    for wire in spec.wires:
        (cs, _, cid), (ps, _, pid) = wire.required.partition("/"), wire.provided.partition("/")
        found.add((at[cs], cid, at[ps], pid))
    return found


@asynccontextmanager
async def lab_cell(tmp_path: Path, *, omit: Sequence[str] = ()) -> AsyncIterator[SimulatedCell]:
    """The simulated lab cell, wired by ``wired apply`` as the shipped spec says, minus ``omit``."""
    async with contextlib.AsyncExitStack() as stack:
        async with asyncio.timeout(30):
            cell = await stack.enter_async_context(start_cell())
            spec = tmp_path / "shipped.yaml"
            spec.write_text(shipped_spec_for(cell, omit=omit), encoding="utf-8")
            out = io.StringIO()
            assert await apply_once(spec, out=out) == 0, out.getvalue()
        yield cell


# ------------------------------------------------------------------------- the lab cell


async def test_lab_cell_wired_as_shipped_exports_to_a_spec_that_plans_no_changes(
    tmp_path: Path,
) -> None:
    """Every wire of the shipped spec comes back, under made names, and plan exits 0."""
    async with lab_cell(tmp_path) as cell:
        target = tmp_path / "cell.yaml"
        endpoints = [cell.endpoint(m) for m in cell.machines]
        exported = await export(*endpoints, "-o", str(target))
        assert exported.code == EXIT_OK, exported.err
        spec = load_spec(target).spec
        assert spec.policy.prune is False
        shipped = load_spec(tmp_path / "shipped.yaml").spec
        assert wires_by_endpoint(spec) == wires_by_endpoint(shipped)
        assert len(spec.wires) == 8
        assert sorted(spec.servers) == [
            "inputstation",
            "outputstation",
            "plotter",
            "plotter-2",
            "plotter-3",
            "plotter-4",
            "turntable",
            "turntable-2",
        ]
        code, printed = await plan_exit(target)
        assert code == 0, printed
        assert "No changes" in printed
        again = await export(*reversed(endpoints))
        assert again.text == exported.text  # stable: same names, same order, same text


async def test_exporting_with_the_spec_keeps_its_names_and_gives_back_its_wires(
    tmp_path: Path,
) -> None:
    """With --spec the shipped names stay, the wires are the spec's own, each server is
    pinned to the ApplicationUri it states, and plan exits 0."""
    async with lab_cell(tmp_path) as cell:
        shipped = tmp_path / "shipped.yaml"
        exported = await export("--spec", str(shipped), "--name", "adopted")
        assert exported.code == EXIT_OK, exported.err
        target = tmp_path / "adopted.yaml"
        target.write_text(exported.text, encoding="utf-8")
        spec, original = load_spec(target).spec, load_spec(shipped).spec
        assert spec.metadata.name == "adopted"
        assert {
            n: s.model_copy(update={"application_uri": None}) for n, s in spec.servers.items()
        } == original.servers
        assert {n: s.application_uri for n, s in spec.servers.items()} == {
            n: f"urn:wired:{n}" for n in original.servers
        }
        assert {(w.required, w.provided) for w in spec.wires} == {
            (w.required, w.provided) for w in original.wires
        }
        code, printed = await plan_exit(target)
        assert code == 0, printed
        assert cell.endpoint("plotter1") in exported.text


async def test_an_unreachable_server_means_no_spec_is_written(tmp_path: Path) -> None:
    """One endpoint that does not answer: exit 3, the endpoint and cause named, no file."""
    async with lab_cell(tmp_path) as cell:
        dead = await stopped_server_url()
        target = tmp_path / "cell.yaml"
        exported = await export(cell.endpoint("input1"), dead, "-o", str(target), "--timeout", "3")
        assert exported.code == EXIT_UNREACHABLE
        assert f"{dead} did not answer" in exported.err
        assert "no spec written" in exported.err
        assert not target.exists()


async def stopped_server_url() -> str:
    """The endpoint of a server that was started and stopped again: nothing listens there."""
    server = await new_server(name="gone")
    await server.start()
    url = endpoint_url(server)
    await stop_server(server)
    return url


# ------------------------------------------------------------------------- half wired


async def test_half_wired_cell_lists_unwired_capabilities_with_compatible_providers(
    tmp_path: Path,
) -> None:
    """Each unwired side is a commented wire to a provider with room, never its own turntable."""
    omit = ("turntable2/NORTH_CLIENT", "turntable2/EAST_CLIENT", "turntable1/SOUTH_CLIENT")
    async with lab_cell(tmp_path, omit=omit):
        shipped = tmp_path / "shipped.yaml"
        target = tmp_path / "half.yaml"
        exported = await export("--spec", str(shipped), "-o", str(target))
        assert exported.code == EXIT_OK, exported.err
        spec = load_spec(target).spec
        assert len(spec.wires) == 5
        hints = {
            line.split("required: ")[1].split(",")[0]: line
            for line in exported.text.splitlines()
            if line.startswith("  # - {required: ")
        }
        assert sorted(hints) == sorted(omit)
        in_use = {w.provided for w in spec.wires if w.provided.startswith("plotter")}
        assert in_use == {"plotter1/SyncServer", "plotter4/SyncServer"}
        for consumer, line in hints.items():
            named = line.split("provided: ")[1].split("}")[0]
            assert named.split("/")[0] != consumer.split("/")[0]  # not its own turntable
            assert not any(plotter in line for plotter in in_use)  # exclusive and taken
        assert "plotter3/SyncServer" in exported.text  # the one physically there, now free
        code, printed = await plan_exit(target)
        assert code == 0, printed
        # Uncommenting a hint is all it takes to wire it: plan then adds exactly that wire.
        edited = exported.text.replace(
            "  # - {required: turntable2/NORTH_CLIENT", "  - {required: turntable2/NORTH_CLIENT"
        )
        target.write_text(edited, encoding="utf-8")
        code, printed = await plan_exit(target)
        assert code == 2, printed
        assert "+ turntable2/NORTH_CLIENT ->" in printed


# ------------------------------------------------------------------------- prototype dialect


@dataclass
class PrototypeCell:
    """A loader station requiring grippers and a gripper shop providing two, prototype only."""

    shop_url: str
    station_url: str
    station: ActorHost
    offer: Capability


@asynccontextmanager
async def prototype_cell() -> AsyncIterator[PrototypeCell]:
    """Two servers whose capabilities are all prototype functional units (CAPABILITY, SET_WIRING).

    The shop provides OFFER_SERVER and SPARE_SERVER (exclusive, no Wiring endpoint); the
    station's Loader and Feeder units each require a gripper and have SET_WIRING.
    """
    async with contextlib.AsyncExitStack() as stack:
        shop = await new_server(name="gripper-shop")
        shop_host = await ActorHost.attach(shop, definitions=[GRIPPER])
        idx = await shop.register_namespace("urn:example:shop")
        offers = []
        for name, cap_id in (("Offer", "OFFER_SERVER"), ("Spare", "SPARE_SERVER")):
            unit = await shop.nodes.objects.add_object(idx, name)
            await unit.add_method(idx, "Grip", _noop, [], [])
            await unit.add_variable(idx, "Opened", True)
            offers.append(
                await shop_host.prototype_unit(
                    unit,
                    capability_id=cap_id,
                    type_uri=GRIPPER.type_uri,
                    provided=True,
                    wiring=False,
                )
            )
        await shop.start()
        stack.push_async_callback(stop_server, shop)
        stack.push_async_callback(shop_host.stop)
        station = await new_server(name="loader-station")
        station_host = await ActorHost.attach(station, definitions=[GRIPPER])
        idx = await station.register_namespace("urn:example:station")
        for name, cap_id in (("Loader", "LOADER_CLIENT"), ("Feeder", "FEEDER_CLIENT")):
            unit = await station.nodes.objects.add_object(idx, name)
            await station_host.prototype_unit(
                unit, capability_id=cap_id, type_uri=GRIPPER.type_uri, provided=False
            )
        await station.start()
        await station_host.start()
        stack.push_async_callback(stop_server, station)
        stack.push_async_callback(station_host.stop)
        yield PrototypeCell(endpoint_url(shop), endpoint_url(station), station_host, offers[0])


async def _noop(parent: object) -> list[object]:
    return []


async def test_prototype_dialect_cell_exports_to_a_spec_that_plans_no_changes(
    tmp_path: Path,
) -> None:
    """A WIRING_INFO wire comes back as a spec wire, the unwired unit is hinted; plan exits 0."""
    async with asyncio.timeout(60), prototype_cell() as cell:
        wire = Wire("OFFER_SERVER", cell.shop_url, cell.offer.node_id, "Provided")
        await cell.station.set_wiring("LOADER_CLIENT", wire)
        target = tmp_path / "proto.yaml"
        exported = await export(cell.station_url, cell.shop_url, "-o", str(target))
        assert exported.code == EXIT_OK, exported.err
        spec = load_spec(target).spec
        shop, station = (
            next(n for n, s in spec.servers.items() if s.endpoint == url)
            for url in (cell.shop_url, cell.station_url)
        )
        assert [(w.required, w.provided) for w in spec.wires] == [
            (f"{station}/LOADER_CLIENT", f"{shop}/OFFER_SERVER")
        ]
        # The prototype dialect has no MaxWirings: both units of the shop are unlimited.
        hint = f"  # - {{required: {station}/FEEDER_CLIENT, provided: {shop}/OFFER_SERVER}}"
        lines = exported.text.splitlines()
        assert hint + "  # unlimited" in lines, exported.text
        assert lines[lines.index(hint + "  # unlimited") + 1].endswith(
            f"or: {shop}/SPARE_SERVER (unlimited)"
        )
        code, printed = await plan_exit(target)
        assert code == 0, printed
