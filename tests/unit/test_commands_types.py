"""``wired types``: the published capability types listed and shown, a vendor's files checked
with every error named by its place."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from wired.actor.definitions import load_definition, published_definitions
from wired.cli import main
from wired.commands.types import document

TYPES = Path(__file__).resolve().parents[2] / "wired" / "actor" / "types"
SYNC_2 = "urn:factory-in-a-box:capability:pallet-sync:2"


def test_list_names_every_published_type(capsys: pytest.CaptureFixture[str]) -> None:
    """One line per published type: its URI, version, direction and member count."""
    assert main(["types", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(published_definitions()) == 3
    assert any(line.startswith(f"{SYNC_2}  2.0.0  either  ") for line in lines)


def test_show_prints_a_published_type_as_wired_reads_it(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``show URI`` prints the document: what it is compatible with and every member."""
    assert main(["types", "show", SYNC_2]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["type"] == SYNC_2
    assert shown["compatibleWith"] == ["urn:factory-in-a-box:capability:pallet-sync:1"]
    assert "Initiate" in {m["browseName"] for m in shown["members"]}


def test_a_shown_document_reads_back_as_the_same_definition(tmp_path: Path) -> None:
    """What ``show`` prints is itself a valid type file of the same definition."""
    for definition in published_definitions():
        path = tmp_path / "again.capability.json"
        path.write_text(json.dumps(document(definition)))
        assert load_definition(path) == definition


def test_validate_passes_the_published_files(capsys: pytest.CaptureFixture[str]) -> None:
    """Every file wired ships validates (exit 0, one ok line each)."""
    files = sorted(str(p) for p in TYPES.glob("*.capability.json"))
    assert main(["types", "validate", *files]) == 0
    assert capsys.readouterr().out.count("ok: ") == len(files)


def test_validate_names_the_place_of_an_error_and_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A vendor's file with a Variable lacking its dataType fails naming the member; a file
    that is not JSON fails naming the file; a good one beside them still passes."""
    bad = tmp_path / "bad.capability.json"
    bad.write_text(
        json.dumps(
            {
                "type": "urn:vendor:robot:1",
                "version": "1.0.0",
                "members": [{"browseName": "Speed", "nodeClass": "Variable"}],
            }
        )
    )
    broken = tmp_path / "broken.capability.json"
    broken.write_text("{not json")
    good = TYPES / "gripper-1.capability.json"
    assert main(["types", "validate", str(bad), str(broken), str(good)]) == 1
    captured = capsys.readouterr()
    assert f"error: {bad}.members[0]: a Variable needs a dataType" in captured.out
    assert f"error: {broken}: " in captured.out
    assert f"ok: {good}: " in captured.out
    assert "2 of 3 file(s) are not capability types" in captured.err


def test_show_of_something_unknown_says_what_is_published(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """An unknown URI (and no such file) exits 1 and lists the published URIs."""
    assert main(["types", "show", "urn:nobody:1"]) == 1
    assert SYNC_2 in capsys.readouterr().err
