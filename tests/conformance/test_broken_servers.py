"""Broken servers, one per checked MUST rule, fail exactly the cases that check their rule.

``BROKEN`` maps each broken server to the numbered rules of docs/information-model.md it
breaks; its failed cases must be exactly those the page names for them (*Checked by*), every
other case passing or not applicable. The exceptions are explicit: a server that cannot
fail every case of its rule says which ones it fails and why (``fails``, ``why``: IM-3 and
IM-31). Every checked MUST rule could be broken on asyncua; had one not been, it would be
such an entry with no failing case. ``test_every_checked_must_rule_has_a_broken_server``
holds the table to the page, so that a rule added there needs a broken server here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conformance import broken
from tests.conformance.servers import (
    AddingHost,
    LiteralEndpointHost,
    MismarkingHost,
    Patch,
    PrototypePatch,
    SilentHost,
    StrictClearHost,
    UncheckedHost,
    UnlimitedHost,
    good_with_text,
    prototype_station,
    station,
)
from tests.conformance.test_rules import rules
from tests.integration.sdk_cell import Gripper
from wired.actor import ActorHost
from wired.conformance import Cases, Report, RunOptions, run_conformance


@dataclass(frozen=True)
class Broken:
    """A broken server: the rules it breaks and how it is built."""

    name: str
    rules: tuple[str, ...]
    host_class: type[ActorHost] = ActorHost
    patch: Patch | None = None
    remote_patch: Callable[[str], Patch] | None = None
    """A patch that needs the ``--remote`` gripper's endpoint."""
    prototype: PrototypePatch | None = None
    """Break the prototype station instead of the native one."""
    restart: bool = False
    """Run the kit with the station's restart (``--restart-cmd``)."""
    fails: frozenset[str] | None = None
    """The cases it fails when that is not every case of its rules (then ``why`` says why)."""
    why: str = ""

    def expected(self) -> set[str]:
        """The cases it must fail: ``fails``, else every case its rules name."""
        if self.fails is not None:
            return set(self.fails)
        known = rules()
        return {case for rule in self.rules for case in known[rule].checked_by}


BROKEN = [
    Broken(
        "methods-by-organizes",
        ("IM-3",),
        patch=broken.methods_organized,
        fails=frozenset({Cases.REQUIRED_REPLACES.id}),
        why="read.wiring-methods judges discovery's scan, which finds methods under any"
        " hierarchical reference (wired/opcua); only the kit's calls look through HasComponent",
    ),
    Broken("capability-without-wirings-folder", ("IM-4",), patch=broken.no_wirings_folder),
    Broken("two-capabilities-one-id", ("IM-5",), patch=broken.duplicate_id),
    Broken("implemented-by-unknown-node", ("IM-8",), patch=broken.implemented_by_unknown),
    Broken("max-wirings-int32", ("IM-9",), patch=broken.max_wirings_int32),
    Broken("max-wirings-on-required", ("IM-37",), patch=broken.max_wirings_on_required),
    Broken("accepts-any-type", ("IM-10", "IM-44"), broken.AnyTypeHost),
    Broken("malformed-wire-listed", ("IM-12",), remote_patch=broken.malformed_wire),
    Broken("added-wire-mislisted", ("IM-13",), broken.MislistingHost),
    Broken("required-adds-provided-replaces", ("IM-14",), broken.SwappedHost),
    Broken("endpoints-compared-as-written", ("IM-15",), LiteralEndpointHost),
    Broken("wiring-not-provided", ("IM-17",), patch=broken.wiring_not_provided),
    Broken("no-clear-wiring", ("IM-18",), patch=broken.no_clear_wiring),
    Broken("unknown-local-node-id-unknown", ("IM-19",), broken.UnknownLocalHost),
    Broken("connects-before-parsing", ("IM-21",), patch=broken.connects_first),
    Broken("remote-unchecked", ("IM-22",), broken.RemoteUncheckedHost),
    Broken("lists-without-checking-the-remote", ("IM-22", "IM-23", "IM-50"), UncheckedHost),
    Broken("members-not-resolved", ("IM-23", "IM-45"), broken.MemberBlindHost),
    Broken("refused-wire-listed", ("IM-24",), patch=broken.lists_refused),
    Broken("adds-instead-of-replacing", ("IM-25",), AddingHost),
    Broken("provider-replaces-refuses-again", ("IM-26",), broken.ReplacingProviderHost),
    Broken("unreachable-as-timeout", ("IM-27",), broken.TimeoutCodeHost),
    Broken("good-with-error-text", ("IM-28",), patch=good_with_text),
    Broken("marks-the-wrong-argument", ("IM-29",), MismarkingHost),
    Broken("raises-type-mismatch", ("IM-30",), patch=broken.raises_type_mismatch),
    Broken(
        "clear-connects-to-the-remote",
        ("IM-31",),
        broken.ClearConnectsHost,
        fails=frozenset(),
        why="unseen: write.clear-one names a wire whose remote (the kit's reference server)"
        " answers, and write.clear-all sends no endpoint at all, so a ClearWiring that connects"
        " answers both as it should. Only a clear naming an endpoint nobody answers at shows"
        " it, and that wire is not listed: a case making it would fail IM-34's server too",
    ),
    Broken("clear-one-clears-all", ("IM-32",), broken.ClearsAllOnMatchHost),
    Broken("clear-all-clears-one", ("IM-33",), broken.ClearsOneHost),
    Broken("refuses-to-clear-a-missing-wire", ("IM-34",), StrictClearHost),
    Broken("ignores-maxwirings", ("IM-35",), UnlimitedHost),
    Broken("no-model-change-events", ("IM-38",), SilentHost),
    Broken("no-event-notifier", ("IM-39",), patch=broken.no_event_notifier),
    Broken("wires-not-stored", ("IM-41",), broken.ForgetfulHost, restart=True),
    Broken("prototype-malformed", ("IM-47",), prototype=broken.prototype_malformed),
    Broken("prototype-says-replaced", ("IM-48",), prototype=broken.prototype_says_replaced),
    Broken("takes-a-non-capability", ("IM-49",), broken.AnyNodeHost),
    Broken("signatures-not-checked", ("IM-50",), broken.SignatureBlindHost),
]


async def _report(case: Broken, tmp_path: Path, gripper: Gripper) -> Report:
    if case.prototype is not None:
        async with prototype_station(patch=case.prototype) as url:
            return await run_conformance(url, RunOptions(write=True, remotes=[gripper.url]))
    patch = case.remote_patch(gripper.url) if case.remote_patch is not None else case.patch
    async with station(tmp_path, host_class=case.host_class, patch=patch) as st:
        options = RunOptions(
            write=True, remotes=[gripper.url], restart=st.restart if case.restart else None
        )
        return await run_conformance(st.url, options)


@pytest.mark.parametrize("case", [pytest.param(b, id=b.name) for b in BROKEN])
async def test_broken_server_fails_exactly_its_rules_cases(
    tmp_path: Path, gripper: Gripper, case: Broken
) -> None:
    """The broken server fails the cases of the rules it breaks, passes or is not applicable
    on the others, and gets its wires back."""
    report = await _report(case, tmp_path, gripper)
    assert {r.case.id for r in report.failures} == case.expected(), [
        (r.case.id, r.expected, r.got) for r in report.failures
    ]
    assert all(r.expected and r.got for r in report.failures)
    assert report.restored is not False, report.restore_note


def test_every_checked_must_rule_has_a_broken_server() -> None:
    """Each MUST rule a case checks has a broken server failing exactly its cases, or one
    failing fewer that says why; the table cites only such rules, each server once."""
    known = rules()
    checked = {r.id for r in known.values() if r.level == "MUST" and r.checked_by}
    exact = {
        rule
        for b in BROKEN
        if b.fails is None
        for rule in b.rules
        if b.expected() == set(known[rule].checked_by)
    }
    partial = {rule for b in BROKEN if b.fails is not None for rule in b.rules}
    for b in BROKEN:
        if b.fails is not None:
            named = {case for rule in b.rules for case in known[rule].checked_by}
            assert b.fails < named, f"{b.name} fails fewer cases than its rules name, or why not?"
            assert len(b.why) > 40, f"{b.name}: why does it fail fewer?"
    assert checked == exact | partial, sorted(checked - exact - partial)
    assert {rule for b in BROKEN for rule in b.rules} <= checked
    assert len({b.name for b in BROKEN}) == len(BROKEN)
