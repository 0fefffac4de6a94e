"""Every ``--help`` of ``wired`` and ``wired sim`` says each option's default."""

from __future__ import annotations

import argparse

from wired.cli import parser as wired_parser
from wired.sim.cli import parser as sim_parser


def _parsers() -> dict[str, argparse.ArgumentParser]:
    top = wired_parser()
    [commands] = [a for a in top._actions if isinstance(a, argparse._SubParsersAction)]
    found = {f"wired {name}": sub for name, sub in commands.choices.items()}
    found["wired sim"] = sim_parser()
    return found


def _undocumented(parser: argparse.ArgumentParser) -> list[str]:
    """Options with a default worth saying (not off, not a flag) whose help does not say it."""
    missing = []
    for action in parser._actions:
        if not action.option_strings or action.default in (None, False, argparse.SUPPRESS):
            continue
        if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
            continue
        if "default" not in (action.help or ""):
            missing.append(action.option_strings[-1])
    return missing


def test_every_option_with_a_default_says_it_in_its_help() -> None:
    """No option of any subcommand hides its default (argparse prints none by itself)."""
    assert {name: _undocumented(p) for name, p in _parsers().items() if _undocumented(p)} == {}


def test_run_help_names_the_port_and_its_default() -> None:
    """`wired run --help` explains --port and shows 9464."""
    text = _parsers()["wired run"].format_help()
    assert "--port PORT" in text
    assert "(default: 9464)" in " ".join(text.split())
