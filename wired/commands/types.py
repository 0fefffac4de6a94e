"""``wired types list|show|validate``: the published capability types, for vendors.

A capability type is a JSON document (``*.capability.json``, schema
``urn:wired:schema:capability-type:1``, see ``docs/information-model.md``): its URI,
version, direction, members and the URIs it may be wired to. ``list`` names the types
wired publishes; ``show`` prints one (a published URI, or a file) as the document wired
reads; ``validate`` checks a vendor's files and names the place of every error.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from wired.actor.definitions import (
    CapabilityDefinition,
    DefinitionError,
    load_definition,
    published_definitions,
)
from wired.commands.arguments import command_parser


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """What ``wired types`` does and its options."""
    parser.description = "the capability types wired publishes, and a check of a vendor's files"
    actions = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    actions.add_parser("list", help="the published types: URI, version, direction, members")
    show = actions.add_parser("show", help="print types as wired reads them (JSON)")
    show.add_argument("what", nargs="+", help="a published type URI, or a .capability.json file")
    check = actions.add_parser(
        "validate", help="check .capability.json files (exit 1 if any fails)"
    )
    check.add_argument("files", nargs="+", type=Path, help="the files to check")


def parser() -> argparse.ArgumentParser:
    """The argument parser of ``wired types``."""
    return command_parser("types", add_arguments)


def main(argv: Sequence[str]) -> int:
    """Run ``wired types`` with ``argv`` (without the command name); the exit code."""
    args = parser().parse_args(list(argv))
    if args.action == "list":
        for definition in published_definitions():
            print(_line(definition))
        return 0
    if args.action == "show":
        return _show(args.what)
    return _validate(args.files)


def _line(definition: CapabilityDefinition) -> str:
    members = len(definition.members)
    return (
        f"{definition.type_uri}  {definition.version}  {definition.direction}"
        f"  {members} member{'' if members == 1 else 's'}"
    )


def _show(what: list[str]) -> int:
    published = {d.type_uri: d for d in published_definitions()}
    documents: list[dict[str, Any]] = []
    for item in what:
        if item in published:
            documents.append(document(published[item]))
            continue
        path = Path(item)
        if not path.exists():
            known = ", ".join(sorted(published)) or "none"
            print(
                f"wired types: {item} is neither a published type (they are: {known}) nor a file",
                file=sys.stderr,
            )
            return 1
        try:
            documents.append(document(load_definition(path)))
        except DefinitionError as exc:
            print(f"wired types: {exc}", file=sys.stderr)
            return 1
    print(json.dumps(documents[0] if len(documents) == 1 else documents, indent=2))
    return 0


def _validate(files: list[Path]) -> int:
    failed = 0
    for path in files:
        try:
            definition = load_definition(path)
        except DefinitionError as exc:
            failed += 1
            print(f"error: {exc}")
            continue
        print(f"ok: {path}: {_line(definition)}")
    if failed:
        print(f"{failed} of {len(files)} file(s) are not capability types", file=sys.stderr)
    return 1 if failed else 0


def document(definition: CapabilityDefinition) -> dict[str, Any]:
    """``definition`` as the JSON document that states it (what wired read, normalised)."""
    members = []
    for member in definition.members:
        entry: dict[str, Any] = {"browseName": member.browse_name, "nodeClass": str(member.kind)}
        if member.data_type:
            entry["dataType"] = member.data_type
        if member.inputs or member.outputs:
            entry["inputArguments"] = [
                {"name": a.name, "dataType": a.data_type} for a in member.inputs
            ]
            entry["outputArguments"] = [
                {"name": a.name, "dataType": a.data_type} for a in member.outputs
            ]
        members.append(entry)
    out: dict[str, Any] = {
        "type": definition.type_uri,
        "version": definition.version,
        "direction": definition.direction,
        "members": members,
    }
    if definition.compatible_with:
        out["compatibleWith"] = sorted(definition.compatible_with)
    if definition.description:
        out["description"] = definition.description
    return out
