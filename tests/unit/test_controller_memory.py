"""The memory of down servers on disk: its codec, its store, and a reconciler restarted."""

from __future__ import annotations

import json
import random
import shlex
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from ruamel.yaml import YAML
from structlog.testing import capture_logs

from tests.unit.fake_cell import FakeCapability, FakeServer, FakeWorld, desired_of, lab
from wired import cli
from wired.contract import Dialect
from wired.controller.memory import MemoryStore
from wired.controller.reconciler import Reconciler
from wired.controller.retries import RetryBook
from wired.model.actual import Actual, Facts, Remote, Rewire, recall, remember
from wired.model.desired import Desired, Ref
from wired.model.memory_codec import SCHEMA, UnusableMemory, decode, down_part, encode
from wired.observability.logging import get_logger

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
T1 = "opc.tcp://t1:4840"
P1 = "opc.tcp://p1:4840"


def _facts(server: str, capability: str, endpoint: str, *, provided: bool, **kw: Any) -> Facts:
    return Facts(
        ref=Ref(server, capability),
        endpoint=endpoint,
        node_id=f"ns=2;s=capability/{capability}",
        type="urn:test:sync",
        provided=provided,
        **kw,
    )


NORTH = _facts(
    "t1",
    "NORTH_CLIENT",
    T1,
    provided=False,
    role="Default",
    rewire=Rewire("ns=2;s=t1/Wiring", Dialect.NATIVE, frozenset({"SetWiring", "ClearWiring"})),
    actor="ns=2;s=t1",
)
WEST = _facts(
    "t1",
    "WEST_CLIENT",
    T1,
    provided=False,
    rewire=Rewire("ns=3;i=17", Dialect.PROTOTYPE, frozenset({"SET_WIRING"})),
)
SYNC = _facts("p1", "SyncServer", P1, provided=True, max_wirings=1)
TO_P1 = Remote(P1, "ns=2;s=capability/SyncServer", "SyncServer", "Default")


def seen(*, down: frozenset[str] = frozenset({"t1"})) -> Actual:
    """t1 (NORTH wired to p1, WEST unwired) and p1, with ``down`` not answering."""
    return Actual(
        capabilities={f.ref: f for f in (NORTH, WEST, SYNC)},
        wires={NORTH.ref: (TO_P1,), WEST.ref: (), SYNC.ref: ()},
        down=down,
    )


def spec(t1: str = T1) -> Desired:
    return Desired(endpoints={"t1": t1, "p1": P1})


def store(directory: Path, name: str = "cell") -> MemoryStore:
    return MemoryStore(directory, spec=lambda: name, log=get_logger("wired.memory"))


# ------------------------------------------------------------------------- the codec


def test_codec_round_trip_keeps_facts_wires_and_rewire_of_down_servers_only() -> None:
    """encode then decode (through JSON text) gives back the down servers' part, exactly."""
    kept = down_part(seen())
    assert set(kept.capabilities) == {NORTH.ref, WEST.ref}  # p1 is up: not kept
    document = json.loads(json.dumps(encode(kept, spec="cell")))
    assert document["schema"] == SCHEMA
    assert document["servers"]["t1"]["endpoint"] == T1
    back = decode(document, spec="cell")
    assert back.capabilities == kept.capabilities
    assert back.wires == kept.wires
    assert back.remembered == back.down == frozenset({"t1"})


def test_nothing_is_kept_while_every_server_answers() -> None:
    """down_part of a cell with no down server is empty, and so is its document."""
    assert down_part(seen(down=frozenset())).capabilities == {}
    assert encode(down_part(seen(down=frozenset())), spec="cell")["servers"] == {}


@pytest.mark.parametrize(
    ("document", "reason"),
    [
        ([1, 2], "not a JSON object"),
        ({"schema": "wired.memory/v2", "spec": "cell", "servers": {}}, "wired.memory/v2"),
        ({"schema": SCHEMA, "spec": "other", "servers": {}}, "spec 'other'"),
        ({"schema": SCHEMA, "spec": "cell", "servers": {"t1": {"endpoint": 3}}}, "servers.t1"),
    ],
    ids=["not-an-object", "other-version", "other-spec", "bad-shape"],
)
def test_codec_refuses_what_is_not_a_v1_memory_of_this_spec(document: object, reason: str) -> None:
    """Another shape, schema version or spec is refused as a whole, saying why."""
    with pytest.raises(UnusableMemory, match=reason):
        decode(document, spec="cell")


def test_a_remembered_server_whose_endpoint_changed_is_not_used() -> None:
    """A memory saved for t1 at one endpoint is not used once the spec moves t1 elsewhere."""
    loaded = decode(encode(down_part(seen()), spec="cell"), spec="cell")
    now = Actual(capabilities={SYNC.ref: SYNC}, wires={SYNC.ref: ()}, down=frozenset({"t1"}))
    assert remember(now, loaded, spec()).remembered == {"t1"}
    assert remember(now, loaded, spec(t1="opc.tcp://t1-new:4840")).remembered == frozenset()


def test_recall_keeps_this_process_view_of_servers_the_saved_memory_does_not_list() -> None:
    """Loading a memory that lists no server (all were up) keeps what this process saw of
    t1; once t1 goes down, its wire to p1 is still remembered."""
    own = seen(down=frozenset())
    empty = decode(encode(down_part(own), spec="cell"), spec="cell")
    merged = recall(own, empty)
    assert merged is not None
    assert merged.listed(NORTH.ref) == (TO_P1,)
    now = Actual(capabilities={SYNC.ref: SYNC}, wires={SYNC.ref: ()}, down=frozenset({"t1"}))
    assert remember(now, merged, spec()).listed(NORTH.ref) == (TO_P1,)


def test_recall_takes_the_saved_memory_for_the_servers_it_lists() -> None:
    """For t1, listed by the saved memory (the leader's), the saved wires win over ours."""
    own = replace(seen(down=frozenset()), wires={NORTH.ref: (), WEST.ref: (), SYNC.ref: ()})
    saved = decode(encode(down_part(seen()), spec="cell"), spec="cell")
    merged = recall(own, saved)
    assert merged is not None
    assert merged.listed(NORTH.ref) == (TO_P1,)
    assert merged.down == merged.remembered == frozenset({"t1"})
    assert merged.capabilities[SYNC.ref] == SYNC  # p1: ours, the saved memory has none
    assert recall(None, saved) is saved
    assert recall(own, None) is own


# ------------------------------------------------------------------------- the store


async def test_store_round_trip_and_writes_only_on_change(tmp_path: Path) -> None:
    """What one store saved, another (a restarted daemon) loads; an unchanged save writes
    nothing."""
    first = store(tmp_path)
    assert await first.load() is None
    assert not await first.save(seen(down=frozenset()))  # nothing down, no file needed
    assert not first.path.exists()
    assert await first.save(seen())
    stamp = first.path.stat().st_mtime_ns
    assert not await first.save(seen())
    assert first.path.stat().st_mtime_ns == stamp
    assert first.path == tmp_path / "cell.memory.json"
    assert json.loads(first.path.read_text())["spec"] == "cell"
    with capture_logs() as logs:
        loaded = await store(tmp_path).load()
    assert loaded is not None
    assert loaded.capabilities == down_part(seen()).capabilities
    assert [e["event"] for e in logs] == ["memory.loaded"]
    assert logs[0]["servers"] == ["t1"]


async def test_a_server_seen_again_drops_out_of_the_file(tmp_path: Path) -> None:
    """Once no server is down, the file is rewritten listing none."""
    saving = store(tmp_path)
    await saving.load()
    await saving.save(seen())
    assert await saving.save(seen(down=frozenset()))
    assert json.loads(saving.path.read_text())["servers"] == {}
    assert await store(tmp_path).load() is not None  # a valid, empty memory


async def test_a_failed_write_leaves_the_old_file_whole_and_no_temporary_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A write that fails before the rename keeps the previous file intact, leaves no
    partial file behind, warns once per cause, and is tried again at the next save."""
    saving = store(tmp_path)
    await saving.load()
    await saving.save(seen())
    before = saving.path.read_bytes()

    def broken(src: object, dst: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("wired.durable.os.replace", broken)
    with capture_logs() as logs:
        assert not await saving.save(seen(down=frozenset()))
        assert not await saving.save(seen(down=frozenset()))
    assert saving.path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cell.memory.json"]
    assert [e["event"] for e in logs] == ["memory.save_failed"]
    assert "No space left" in logs[0]["error"]
    monkeypatch.undo()
    assert await saving.save(seen(down=frozenset()))


async def test_a_temporary_file_left_by_a_crash_is_removed_at_load(tmp_path: Path) -> None:
    """A crash between the temporary file and the rename leaves a file that the next start
    removes; the memory itself is the last complete one."""
    saving = store(tmp_path)
    await saving.load()
    await saving.save(seen())
    (tmp_path / ".cell.memory.json.abc123.tmp").write_text('{"schema": "wired.mem')
    assert await store(tmp_path).load() is not None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cell.memory.json"]


@pytest.mark.parametrize(
    "content",
    [b"\x00\xffgarbage", b'{"schema": "wired.memory/v1", "spec": "cell"', b'{"schema": "v0"}'],
    ids=["binary", "truncated", "other-version"],
)
async def test_an_unusable_file_is_a_warning_naming_it_and_an_empty_start(
    tmp_path: Path, content: bytes
) -> None:
    """Garbage, a torn file or another version: load warns with the path, returns nothing,
    and the next save replaces the file with a valid one."""
    path = tmp_path / "cell.memory.json"
    path.write_bytes(content)
    saving = store(tmp_path)
    with capture_logs() as logs:
        assert await saving.load() is None
    [warning] = logs
    assert warning["event"] == "memory.unusable"
    assert warning["log_level"] == "warning"
    assert warning["path"] == str(path)
    assert warning["reason"]
    assert await saving.save(seen(down=frozenset()))
    assert json.loads(path.read_text())["schema"] == SCHEMA


async def test_each_spec_has_its_own_file(tmp_path: Path) -> None:
    """The file is named by the spec's metadata.name: another cell's memory is not loaded."""
    saving = store(tmp_path, "cell-a")
    await saving.load()
    await saving.save(seen())
    assert await store(tmp_path, "cell-b").load() is None
    (tmp_path / "cell-b.memory.json").write_bytes(saving.path.read_bytes())  # copied by hand
    with capture_logs() as logs:
        assert await store(tmp_path, "cell-b").load() is None
    assert "spec 'cell-a'" in logs[0]["reason"]


# ------------------------------------------------------------------ a restarted reconciler


def _world() -> FakeWorld:
    world = lab()
    world.servers["t2"] = FakeServer(
        "t2", {"NORTH_CLIENT": FakeCapability("NORTH_CLIENT", provided=False)}
    )
    return world


def _reconciler(world: FakeWorld, memory: MemoryStore | None) -> Reconciler:
    queue = RetryBook(clock=lambda: 0.0, rng=random.Random(7))
    return Reconciler(observer=world, effector=world, queue=queue, clock=lambda: 0.0, memory=memory)


@pytest.mark.parametrize("persisted", [True, False], ids=["state-dir", "no-state-dir"])
async def test_a_restarted_reconciler_keeps_a_down_servers_provider_taken(
    tmp_path: Path, persisted: bool
) -> None:
    """t2 on p1 goes down, wired restarts, the spec gives p1 to t1: with the state dir t1
    waits until t2 is back and moved; without it, p1 is given away while t2 is down."""
    world = _world()
    world.wire("t2/NORTH_CLIENT", "p1/SyncServer")
    before = desired_of(world, ("t2/NORTH_CLIENT", "p1/SyncServer"))
    first = _reconciler(world, store(tmp_path) if persisted else None)
    assert (await first.reconcile(before)).steps == ()
    world.servers["t2"].up = False
    await first.reconcile(before)
    after = desired_of(
        world, ("t1/NORTH_CLIENT", "p1/SyncServer"), ("t2/NORTH_CLIENT", "p2/SyncServer")
    )
    restarted = _reconciler(world, store(tmp_path) if persisted else None)
    await restarted.reconcile(after, generation=2)
    if not persisted:
        assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]  # the hazard
        return
    assert world.calls == []
    world.servers["t2"].up = True  # back, with its stored wire to p1
    await restarted.reconcile(after, generation=2)
    assert world.wired_to("t2/NORTH_CLIENT") == ["p2/SyncServer"]
    assert world.wired_to("t1/NORTH_CLIENT") == ["p1/SyncServer"]
    assert json.loads((tmp_path / "cell.memory.json").read_text())["servers"] == {}


# ------------------------------------------------------------------ the shipped artifacts


def test_every_shipped_daemon_keeps_its_memory_in_a_lasting_place() -> None:
    """The systemd unit, the compose daemon and the Kubernetes Pod pass --state-dir, on
    StateDirectory=, a named volume and a PersistentVolumeClaim respectively."""
    unit = (DEPLOY / "systemd" / "wired.service").read_text()
    [exec_start] = [line for line in unit.splitlines() if line.startswith("ExecStart=")]
    assert cli.parser().parse_args(shlex.split(exec_start)[1:]).state_dir == Path("/var/lib/wired")
    assert "StateDirectory=wired" in unit.splitlines()
    compose = YAML(typ="safe").load((DEPLOY / "container" / "compose.yaml").read_text())
    daemon = compose["services"]["daemon"]
    assert cli.parser().parse_args(daemon["command"]).state_dir == Path("/var/lib/wired")
    assert "wired-state:/var/lib/wired" in daemon["volumes"]
    assert "wired-state" in compose["volumes"]
    kubernetes = DEPLOY / "kubernetes"
    deployment = YAML(typ="safe").load((kubernetes / "deployment.yaml").read_text())
    pod = deployment["spec"]["template"]["spec"]
    [container] = pod["containers"]
    assert cli.parser().parse_args(container["args"]).state_dir == Path("/var/lib/wired")
    mounts = {m["name"]: m["mountPath"] for m in container["volumeMounts"]}
    assert mounts["state"] == "/var/lib/wired"
    [state] = [v for v in pod["volumes"] if v["name"] == "state"]
    claim = YAML(typ="safe").load((kubernetes / "pvc.yaml").read_text())
    assert state["persistentVolumeClaim"]["claimName"] == claim["metadata"]["name"]
    assert pod["securityContext"]["fsGroup"] == pod["securityContext"]["runAsGroup"]


def test_state_dir_comes_from_the_option_or_the_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """`--state-dir` wins; WIRED_STATE_DIR is used without it; neither means none."""
    seen_options: list[Any] = []

    async def fake_run(options: Any) -> int:
        seen_options.append(options)
        return 0

    monkeypatch.setattr("wired.commands.run.run_daemon", fake_run)
    monkeypatch.delenv("WIRED_STATE_DIR", raising=False)
    cli.main(["run", "spec.yaml"])
    monkeypatch.setenv("WIRED_STATE_DIR", "/from/env")
    cli.main(["run", "spec.yaml"])
    cli.main(["run", "spec.yaml", "--state-dir", "/from/option"])
    assert [o.state_dir for o in seen_options] == [
        None,
        Path("/from/env"),
        Path("/from/option"),
    ]
