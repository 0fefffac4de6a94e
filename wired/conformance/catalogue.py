"""The conformance catalogue: every case with its id and rule, verdicts, and the report.

A case checks numbered rules of ``docs/information-model.md`` (``IM-21``, ...; the page
names, beside each rule, the cases that check it, and a test holds the two together). Its
verdict is pass, fail (what was expected, what came back), not applicable (the server
has nothing the rule is about, e.g. no MaxWirings) or skipped (the kit was not allowed
to run it: no ``--write``, no ``--restart-cmd``). Pure data: no I/O.
"""

from __future__ import annotations

import enum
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
    rules: tuple[str, ...]
    """The numbered rules of ``docs/information-model.md`` it checks, the main one first."""
    side: Side
    doc: str = RULES_DOC

    @property
    def rule(self) -> str:
        """The rules as a report shows them: ``IM-25, IM-13``."""
        return ", ".join(self.rules)

    @property
    def anchor(self) -> str:
        """The main rule as a link target: ``docs/information-model.md#im-25``."""
        return f"{self.doc}#{self.rules[0].lower()}"


def _read(case_id: str, title: str, *rules: str) -> Case:
    return Case(case_id, title, rules, Side.READ)


def _write(case_id: str, title: str, *rules: str) -> Case:
    return Case(case_id, title, rules, Side.WRITE)


class Cases:
    """The catalogue, in the order the kit runs it."""

    CAPABILITY_PROPERTIES = _read(
        "read.capability-properties",
        "each native capability has Id and Type (String), Provided (Boolean) and a Wirings folder",
        "IM-4",
    )
    PROTOTYPE_CAPABILITY = _read(
        "read.prototype-capability",
        "each prototype CAPABILITY has ID, TYPE and ROLE Strings, ROLE Required or Provided,"
        " and its unit a WIRING_INFO folder",
        "IM-47",
    )
    UNIQUE_IDS = _read("read.unique-ids", "capability Ids are unique on the server", "IM-5")
    MAX_WIRINGS = _read(
        "read.max-wirings",
        "MaxWirings, where present, is a UInt32 of at least 1 on a provided capability",
        "IM-9",
        "IM-37",
    )
    IMPLEMENTED_BY = _read(
        "read.implemented-by",
        "ImplementedBy, where present, is an array of NodeIds of nodes on the server",
        "IM-8",
    )
    WIRE_PROPERTIES = _read(
        "read.wire-properties",
        "each listed wire has RemoteCapabilityId, RemoteEndpoint (opc.tcp) and RemoteNodeId"
        " (a NodeId) as Strings, RemoteRole a String if present",
        "IM-12",
        "IM-47",
    )
    WIRE_TARGETS = _read(
        "read.wire-targets",
        "a wire to this server or to a --remote names a node that exists there",
        "IM-12",
    )
    WIRING_CAPABILITY = _read(
        "read.wiring-capability",
        "an actor has at most one Wiring capability, and it has Provided = true",
        "IM-17",
    )
    WIRING_METHODS = _read(
        "read.wiring-methods",
        "a Wiring capability has SetWiring and ClearWiring",
        "IM-18",
        "IM-3",
    )
    REQUIRED_REPLACES = _write(
        "write.required-replaces",
        "SetWiring on a required capability replaces its wire, listed with the four values sent",
        "IM-25",
        "IM-13",
        "IM-14",
        "IM-3",
        "IM-48",
    )
    PROVIDED_ADDS = _write(
        "write.provided-adds",
        "SetWiring on a provided capability adds a consumer",
        "IM-26",
        "IM-13",
        "IM-14",
    )
    PROVIDED_IDEMPOTENT = _write(
        "write.provided-idempotent",
        "setting a provided capability's wire again does not add a second one",
        "IM-26",
    )
    ENDPOINT_FORMS = _write(
        "write.endpoint-forms",
        "the same wire with its endpoint written in another form (OPC.TCP, a trailing slash)"
        " is the same wire for SetWiring and ClearWiring",
        "IM-15",
        "IM-32",
    )
    REFUSE_WRONG_TYPE = _write(
        "write.refuse-wrong-type",
        "a remote of an incompatible Type is refused (BadTypeMismatch), nothing listed",
        "IM-22",
        "IM-10",
        "IM-44",
        "IM-24",
        "IM-30",
    )
    REFUSE_WRONG_DIRECTION = _write(
        "write.refuse-wrong-direction",
        "a remote of the same direction is refused (BadTypeMismatch), nothing listed",
        "IM-22",
        "IM-24",
    )
    REFUSE_WRONG_ID = _write(
        "write.refuse-wrong-id",
        "a remote whose Id is not RemoteCapabilityId is refused (BadTypeMismatch)",
        "IM-22",
        "IM-24",
    )
    REFUSE_NOT_A_CAPABILITY = _write(
        "write.refuse-not-a-capability",
        "a remote node that is not a capability is refused (BadTypeMismatch)",
        "IM-49",
        "IM-22",
        "IM-24",
    )
    REFUSE_MISSING_NODE = _write(
        "write.refuse-missing-node",
        "a remote node that does not exist is refused (BadNodeIdUnknown), nothing listed",
        "IM-22",
        "IM-24",
    )
    REFUSE_UNREACHABLE = _write(
        "write.refuse-unreachable",
        "a remote endpoint nobody answers at is refused (BadCommunicationError)",
        "IM-22",
        "IM-27",
        "IM-24",
    )
    REFUSE_MISSING_MEMBER = _write(
        "write.refuse-missing-member",
        "a remote lacking the members of its type is refused (BadTypeMismatch)",
        "IM-23",
        "IM-45",
        "IM-43",
        "IM-24",
    )
    REFUSE_WRONG_SIGNATURE = _write(
        "write.refuse-wrong-signature",
        "a remote whose member has another signature than its type's published definition"
        " is refused (BadTypeMismatch)",
        "IM-50",
        "IM-24",
    )
    REFUSE_MALFORMED = _write(
        "write.refuse-malformed",
        "an endpoint that is not opc.tcp:// and a NodeId that is not one are refused"
        " (BadInvalidArgument) before any connection is tried",
        "IM-21",
        "IM-24",
    )
    REFUSE_UNKNOWN_LOCAL = _write(
        "write.refuse-unknown-local",
        "an unknown LocalCapabilityId is refused (BadInvalidArgument)",
        "IM-19",
        "IM-24",
    )
    REFUSE_OTHER_ACTOR = _write(
        "write.refuse-other-actor",
        "a LocalCapabilityId of another actor is refused (BadInvalidArgument)",
        "IM-19",
        "IM-24",
    )
    REFUSAL_STATUS = _write(
        "write.refusal-status",
        "a refused native call answers a Bad status code, not Good with an error text",
        "IM-28",
    )
    ARGUMENT_RESULTS = _write(
        "write.argument-results",
        "a refusal's InputArgumentResults, if given, mark the argument at fault and no other",
        "IM-29",
        "IM-21",
    )
    CLEAR_ONE = _write(
        "write.clear-one",
        "ClearWiring with an endpoint and node removes that wire only",
        "IM-32",
        "IM-31",
    )
    CLEAR_ALL = _write(
        "write.clear-all",
        "ClearWiring with an empty endpoint removes every wire (prototype: SET_WIRING with an"
        " empty endpoint unsets)",
        "IM-33",
        "IM-31",
        "IM-48",
    )
    CLEAR_MISSING = _write(
        "write.clear-missing",
        "ClearWiring of a wire that is not listed answers Good and changes nothing",
        "IM-34",
    )
    MAX_WIRINGS_ENFORCED = _write(
        "write.max-wirings",
        "a provided capability serving MaxWirings consumers refuses one more"
        " (BadTooManyOperations)",
        "IM-35",
        "IM-24",
    )
    MODEL_CHANGE_EVENT = _write(
        "write.model-change-event",
        "each change of a capability's wires is followed by a GeneralModelChangeEvent naming it",
        "IM-38",
        "IM-39",
    )
    RESTART = _write(
        "write.restart",
        "the wires survive a restart of the server (--restart-cmd)",
        "IM-41",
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
