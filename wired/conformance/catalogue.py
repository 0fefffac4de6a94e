"""The conformance catalogue: every case with its id and rule, verdicts, and the report.

A case checks one rule of ``docs/information-model.md`` (named by its section). Its
verdict is pass, fail (what was expected, what came back), not applicable (the server
has nothing the rule is about, e.g. no MaxWirings) or skipped (the kit was not allowed
to run it: no ``--write``, no ``--restart-cmd``). Pure data: no I/O.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Final

RULES_DOC: Final = "docs/information-model.md"
SCHEMA: Final = "wired.conformance/v1"


class Side(enum.StrEnum):
    """Read cases only browse and read; write cases rewire the server (``--write``)."""

    READ = "read"
    WRITE = "write"


class Verdict(enum.StrEnum):
    """The outcome of one case."""

    PASS = "pass"
    FAIL = "fail"
    NOT_APPLICABLE = "not applicable"
    SKIPPED = "skipped"


@dataclass(frozen=True, slots=True)
class Case:
    """One check of the catalogue."""

    id: str
    title: str
    rule: str
    """The section of ``docs/information-model.md`` that states the rule."""
    side: Side
    doc: str = RULES_DOC
    """The page of the rule: the information model, but for a restart (the SDK's page)."""

    @property
    def anchor(self) -> str:
        """The rule as a link target: ``docs/information-model.md#setwiring``."""
        slug = re.sub(r"[^a-z0-9 -]", "", self.rule.lower()).replace(" ", "-")
        return f"{self.doc}#{slug}"


def _read(case_id: str, title: str, rule: str) -> Case:
    return Case(case_id, title, rule, Side.READ)


def _write(case_id: str, title: str, rule: str) -> Case:
    return Case(case_id, title, rule, Side.WRITE)


class Cases:
    """The catalogue, in the order the kit runs it."""

    CAPABILITY_PROPERTIES = _read(
        "read.capability-properties",
        "each native capability has Id and Type (String), Provided (Boolean) and a Wirings folder",
        "Capability properties",
    )
    PROTOTYPE_CAPABILITY = _read(
        "read.prototype-capability",
        "each prototype CAPABILITY has ID, TYPE and ROLE Strings, ROLE Required or Provided,"
        " and its unit a WIRING_INFO folder",
        "The prototype dialect",
    )
    UNIQUE_IDS = _read(
        "read.unique-ids", "capability Ids are unique on the server", "Capability properties"
    )
    MAX_WIRINGS = _read(
        "read.max-wirings",
        "MaxWirings, where present, is a UInt32 of at least 1 on a provided capability",
        "MaxWirings",
    )
    IMPLEMENTED_BY = _read(
        "read.implemented-by",
        "ImplementedBy, where present, is an array of NodeIds of nodes on the server",
        "Capability properties",
    )
    WIRE_PROPERTIES = _read(
        "read.wire-properties",
        "each listed wire has RemoteCapabilityId, RemoteEndpoint (opc.tcp) and RemoteNodeId"
        " (a NodeId) as Strings, RemoteRole a String if present",
        "Wire properties",
    )
    WIRE_TARGETS = _read(
        "read.wire-targets",
        "a wire to this server or to a --remote names a node that exists there",
        "Wire properties",
    )
    WIRING_METHODS = _read(
        "read.wiring-methods",
        "a Wiring capability has SetWiring and ClearWiring",
        "The methods of the Wiring capability",
    )
    REQUIRED_REPLACES = _write(
        "write.required-replaces",
        "SetWiring on a required capability replaces its wire, listed with the four values sent",
        "SetWiring",
    )
    PROVIDED_ADDS = _write(
        "write.provided-adds",
        "SetWiring on a provided capability adds a consumer",
        "SetWiring",
    )
    PROVIDED_IDEMPOTENT = _write(
        "write.provided-idempotent",
        "setting a provided capability's wire again does not add a second one",
        "SetWiring",
    )
    REFUSE_WRONG_TYPE = _write(
        "write.refuse-wrong-type",
        "a remote of an incompatible Type is refused (BadTypeMismatch), nothing listed",
        "SetWiring",
    )
    REFUSE_WRONG_DIRECTION = _write(
        "write.refuse-wrong-direction",
        "a remote of the same direction is refused (BadTypeMismatch), nothing listed",
        "SetWiring",
    )
    REFUSE_WRONG_ID = _write(
        "write.refuse-wrong-id",
        "a remote whose Id is not RemoteCapabilityId is refused (BadTypeMismatch)",
        "SetWiring",
    )
    REFUSE_NOT_A_CAPABILITY = _write(
        "write.refuse-not-a-capability",
        "a remote node that is not a capability is refused (BadTypeMismatch)",
        "How the dialect is recognised",
    )
    REFUSE_MISSING_NODE = _write(
        "write.refuse-missing-node",
        "a remote node that does not exist is refused (BadNodeIdUnknown), nothing listed",
        "SetWiring",
    )
    REFUSE_UNREACHABLE = _write(
        "write.refuse-unreachable",
        "a remote endpoint nobody answers at is refused (BadCommunicationError)",
        "SetWiring",
    )
    REFUSE_MISSING_MEMBER = _write(
        "write.refuse-missing-member",
        "a remote lacking the members of its type is refused (BadTypeMismatch)",
        "How members are resolved",
    )
    REFUSE_MALFORMED = _write(
        "write.refuse-malformed",
        "an endpoint that is not opc.tcp:// and a NodeId that is not one are refused"
        " (BadInvalidArgument)",
        "Failures",
    )
    REFUSE_UNKNOWN_LOCAL = _write(
        "write.refuse-unknown-local",
        "an unknown LocalCapabilityId is refused (BadInvalidArgument)",
        "Failures",
    )
    REFUSE_OTHER_ACTOR = _write(
        "write.refuse-other-actor",
        "a LocalCapabilityId of another actor is refused (BadInvalidArgument)",
        "SetWiring",
    )
    REFUSAL_STATUS = _write(
        "write.refusal-status",
        "a refused native call answers a Bad status code, not Good with an error text",
        "Failures",
    )
    CLEAR_ONE = _write(
        "write.clear-one",
        "ClearWiring with an endpoint and node removes that wire only",
        "ClearWiring",
    )
    CLEAR_ALL = _write(
        "write.clear-all",
        "ClearWiring with an empty endpoint removes every wire (prototype: SET_WIRING with an"
        " empty endpoint unsets)",
        "ClearWiring",
    )
    MAX_WIRINGS_ENFORCED = _write(
        "write.max-wirings",
        "a provided capability serving MaxWirings consumers refuses one more"
        " (BadTooManyOperations)",
        "MaxWirings",
    )
    MODEL_CHANGE_EVENT = _write(
        "write.model-change-event",
        "each change of a capability's wires is followed by a GeneralModelChangeEvent naming it",
        "Change notification",
    )
    RESTART = Case(
        "write.restart",
        "the wires survive a restart of the server (--restart-cmd)",
        "Persistence and restart",
        Side.WRITE,
        doc="docs/sdk.md",
    )

    @classmethod
    def all(cls) -> tuple[Case, ...]:
        """Every case, in catalogue order."""
        return tuple(v for v in vars(cls).values() if isinstance(v, Case))


@dataclass(frozen=True, slots=True)
class Result:
    """The verdict of one case on one server."""

    case: Case
    verdict: Verdict
    expected: str = ""
    got: str = ""
    note: str = ""
    """Why not applicable or skipped; what a pass covered; a hint for a failure."""
    subject: str = ""
    """What was tested: a capability Id, a node, a browse path."""


def passed(case: Case, note: str = "", *, subject: str = "") -> Result:
    """A pass of ``case``."""
    return Result(case, Verdict.PASS, note=note, subject=subject)


def failed(case: Case, expected: str, got: str, *, subject: str = "", note: str = "") -> Result:
    """A failure of ``case``: what the rule expects, what the server did."""
    return Result(case, Verdict.FAIL, expected=expected, got=got, subject=subject, note=note)


def not_applicable(case: Case, why: str) -> Result:
    """``case`` has nothing to check on this server."""
    return Result(case, Verdict.NOT_APPLICABLE, note=why)


def skipped(case: Case, why: str) -> Result:
    """The kit did not run ``case``."""
    return Result(case, Verdict.SKIPPED, note=why)


@dataclass(frozen=True, slots=True)
class Report:
    """One conformance run against one server."""

    endpoint: str
    results: tuple[Result, ...]
    write: bool
    reachable: bool = True
    error: str | None = None
    """Why the server could not be tested at all."""
    remotes: tuple[str, ...] = ()
    restored: bool | None = None
    """Whether the wires it had are back (None: nothing was changed)."""
    restore_note: str = ""
    seconds: float = 0.0
    notes: tuple[str, ...] = field(default=())

    def count(self, verdict: Verdict) -> int:
        """How many results have ``verdict``."""
        return sum(1 for r in self.results if r.verdict is verdict)

    @property
    def failures(self) -> tuple[Result, ...]:
        """The failed cases."""
        return tuple(r for r in self.results if r.verdict is Verdict.FAIL)

    def verdict_of(self, case_id: str) -> Verdict:
        """The verdict of the case with this id (KeyError if it did not run)."""
        for result in self.results:
            if result.case.id == case_id:
                return result.verdict
        raise KeyError(case_id)


def ordered(results: Iterable[Result]) -> tuple[Result, ...]:
    """Results in catalogue order, one per case (the first given wins)."""
    by_id: dict[str, Result] = {}
    for result in results:
        by_id.setdefault(result.case.id, result)
    return tuple(by_id[c.id] for c in Cases.all() if c.id in by_id)
