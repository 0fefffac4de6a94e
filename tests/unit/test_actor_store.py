"""The wirings store: atomic replacement, crash safety, and loading that never fails the actor."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from wired.actor.store import WiringStore
from wired.actor.wire import Wire

WIRE = Wire("SyncServer", "opc.tcp://127.0.0.1:4843", "ns=2;s=capability/SyncServer", "Default")


def test_saved_wires_load_back_unchanged(tmp_path: Path) -> None:
    """What is saved is what is loaded, capability by capability."""
    store = WiringStore(tmp_path / "wirings.json")
    store.save({"NORTH_CLIENT": [WIRE], "EMPTY": []})
    loaded = store.load()
    assert loaded.issues == ()
    assert dict(loaded.wires) == {"NORTH_CLIENT": (WIRE,)}


def test_missing_file_is_an_empty_store(tmp_path: Path) -> None:
    """A store that was never written loads as no wires and no issues."""
    loaded = WiringStore(tmp_path / "absent.json").load()
    assert (dict(loaded.wires), loaded.issues) == ({}, ())


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"{not json", "not valid JSON"),
        (b"\xff\xfe\x00", "not valid JSON"),
        (b'{"version": 99, "capabilities": {}}', "not a version 1"),
        (b'{"version": 1, "capabilities": []}', "'capabilities' is not an object"),
    ],
)
def test_unusable_file_is_an_issue_not_an_error(
    tmp_path: Path, content: bytes, needle: str
) -> None:
    """A corrupt or foreign file yields an issue naming the file, and no wires."""
    path = tmp_path / "wirings.json"
    path.write_bytes(content)
    loaded = WiringStore(path).load()
    assert dict(loaded.wires) == {}
    [issue] = loaded.issues
    assert needle in issue.message
    assert str(path) in str(issue)


def test_bad_entries_are_reported_and_good_ones_kept(tmp_path: Path) -> None:
    """One malformed wire is an issue naming its place; its neighbours still load."""
    path = tmp_path / "wirings.json"
    good = WIRE.to_json()
    path.write_text(
        json.dumps(
            {
                "version": 1,
                "capabilities": {
                    "A": [good, {"remote_endpoint": 5}, {"surprise": "x"}],
                    "B": "not a list",
                },
            }
        )
    )
    loaded = WiringStore(path).load()
    assert dict(loaded.wires) == {"A": (WIRE,)}
    messages = sorted(issue.message for issue in loaded.issues)
    assert messages == [
        "A[1]: wire field remote_endpoint must be a string",
        "A[2]: unknown wire fields: surprise",
        "B: wires are not a list",
    ]


def test_failed_replace_keeps_the_old_file_and_leaves_no_temporary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """If the rename fails mid-save, the previous file is intact and no temp file remains."""
    store = WiringStore(tmp_path / "wirings.json")
    store.save({"NORTH_CLIENT": [WIRE]})

    def broken_replace(src: str, dst: str) -> None:
        raise OSError("disk pulled")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk pulled"):
        store.save({"NORTH_CLIENT": []})
    monkeypatch.undo()
    assert dict(store.load().wires) == {"NORTH_CLIENT": (WIRE,)}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["wirings.json"]


WRITER = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from wired.actor.store import WiringStore
    from wired.actor.wire import Wire
    store = WiringStore(Path(sys.argv[1]))
    n = 0
    print("ready", flush=True)
    while True:
        n += 1
        url = "opc.tcp://127.0.0.1:4840"
        wires = [Wire(f"C{i}", url, f"ns=2;s=c{i}", str(n)) for i in range(200)]
        store.save({"NORTH_CLIENT": wires})
    """
)


def test_sigkill_during_saves_always_leaves_a_valid_store(tmp_path: Path) -> None:
    """A process killed with SIGKILL while saving in a loop leaves a complete, loadable file."""
    path = tmp_path / "wirings.json"
    for round_ in range(5):
        writer = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True
        )
        assert writer.stdout is not None
        assert writer.stdout.readline().strip() == "ready"
        deadline = time.monotonic() + 10
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.05 + 0.05 * round_)
        writer.send_signal(signal.SIGKILL)
        writer.wait(timeout=10)
        loaded = WiringStore(path).load()
        assert loaded.issues == ()
        wires = loaded.wires["NORTH_CLIENT"]
        assert len(wires) == 200
        assert len({w.remote_role for w in wires}) == 1  # one consistent generation
