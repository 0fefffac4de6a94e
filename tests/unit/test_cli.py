"""The command line: parsing maps to the right app call; plan text and JSON read well."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.unit.test_model_plan import P1, T1N, cell, desired
from wired.cli import main, parser
from wired.model.plan import plan
from wired.render.plan_text import PLAN_SCHEMA, plan_json, plan_text

CONFIG = Path(__file__).resolve().parents[2] / "config"


def test_run_options_parse() -> None:
    """`wired run SPEC --port 0 --dry-run` parses into the daemon's options."""
    args = parser().parse_args(
        ["run", "spec.yaml", "--port", "0", "--dry-run", "--log-format", "json"]
    )
    assert (args.command, args.spec, args.port, args.dry_run, args.log_format) == (
        "run",
        Path("spec.yaml"),
        0,
        True,
        "json",
    )


def test_plan_flags_parse() -> None:
    """`wired plan --json --detailed-exitcode` sets both flags."""
    args = parser().parse_args(["plan", "s.yaml", "--json", "--detailed-exitcode"])
    assert args.json
    assert args.detailed_exitcode


def test_unknown_command_exits_with_usage() -> None:
    """An unknown command is a usage error (exit 2 from argparse), not a traceback."""
    with pytest.raises(SystemExit) as exited:
        parser().parse_args(["frobnicate"])
    assert exited.value.code == 2


def test_validate_returns_0_for_the_shipped_spec(capsys: pytest.CaptureFixture[str]) -> None:
    """`wired validate` on the default spec exits 0 and says it is valid."""
    assert main(["validate", str(CONFIG / "factory-in-a-box.yaml")]) == 0
    assert "valid (8 servers, 8 wires)" in capsys.readouterr().out


def test_validate_returns_1_with_located_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`wired validate` on a broken spec exits 1 and prints the error's place."""
    broken = tmp_path / "broken.yaml"
    broken.write_text("apiVersion: wired/v1\nkind: WiringSpec\nmetadata: {name: x}\nservers: {}\n")
    assert main(["validate", str(broken)]) == 1
    assert f"{broken}:4:10: servers: must not be empty" in capsys.readouterr().out


def test_plan_text_is_terraform_like() -> None:
    """The plan prints one '+' line per wire and a summary line."""
    text = plan_text(
        plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), cell(T1N, P1)), title="wired plan: x"
    )
    assert "  + t1/NORTH_CLIENT -> p1/SyncServer\n" in text + "\n"
    assert text.endswith("Plan: 1 to wire, 0 to rewire, 0 to unwire.")


def test_plan_json_is_versioned_and_complete() -> None:
    """The JSON plan carries its schema, each action's target and remote, and the summary."""
    document = json.loads(
        plan_json(
            plan(desired(("t1/NORTH_CLIENT", "p1/SyncServer")), cell(T1N, P1)),
            name="x",
            generation=4,
        )
    )
    assert document["schema"] == PLAN_SCHEMA
    [action] = document["actions"]
    assert (action["target"], action["remote"]["capabilityId"], action["symbol"]) == (
        "t1/NORTH_CLIENT",
        "SyncServer",
        "+",
    )
    assert document["summary"] == {"add": 1, "change": 0, "remove": 0, "listings": 0}


def test_discover_with_spec_uses_its_security_settings() -> None:
    """`wired discover --spec` gets each server's policy, certificate, trust list and user."""
    from wired.commands.connections import spec_settings

    settings = spec_settings(str(CONFIG / "factory-in-a-box-secured.yaml"))
    one = settings["opc.tcp://127.0.0.1:4846"]
    assert (
        one.security_string()
        == "Basic256Sha256,SignAndEncrypt,pki/daemon/cert.pem,pki/daemon/key.pem"
    )
    assert one.trust_list == Path("pki/trusted")
    assert one.username == "wired"
    assert one.password_ref == "file:pki/wired.password"
