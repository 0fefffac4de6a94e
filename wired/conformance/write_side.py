"""The write-side cases: rewire the server through its Wiring endpoint and judge each answer.

Each case starts from a cleared capability, makes its calls through the ``Rig`` and
returns one ``Result``. The good counterparts are the ``--remote`` servers' capabilities of
the target's type and opposite direction, then the reference server's. When the server
refuses even the first good counterpart, the cases that need an accepted wire are not
applicable (the note says why: often a type whose members the kit does not know). The
event and refusal-status cases are judged last, from what the others recorded.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from wired.conformance.answers import Answer, WireValues, sent, show
from wired.conformance.catalogue import (
    Case,
    Cases,
    Result,
    Side,
    failed,
    not_applicable,
    passed,
    skipped,
)
from wired.conformance.observed import argument_results, model_change_events, refusal_status
from wired.conformance.reference import ReferenceServer
from wired.conformance.rig import Restart, Rig
from wired.conformance.subjects import NO_SUCH_ID, Counterparts, Remote, Target, Targets

RESTART_WAIT = 60.0
"""Seconds the kit waits for a restarted server to answer again."""


@dataclass
class WriteRun:
    """Everything the write cases need: rig, targets, counterparts."""

    rig: Rig
    targets: Targets
    reference: ReferenceServer
    counterparts: dict[str, Counterparts]
    remote_pool: dict[str, list[Remote]]
    """Good counterparts on ``--remote`` servers, by target NodeId."""
    unreachable: str
    """An endpoint where nobody listens."""
    restart: Restart | None = None
    restart_wait: float = RESTART_WAIT
    gate: dict[str, str | None] = field(default_factory=dict)
    """Per target NodeId: None when a good counterpart was accepted, else why not."""

    def good(self, target: Target) -> list[Remote]:
        """The counterparts ``target`` should accept, best first."""
        mine = self.counterparts[target.capability.node_id]
        pool = self.remote_pool.get(target.capability.node_id, [])
        return [*pool, *(self.reference.remote(i) for i in mine.good)]

    async def usable(self, target: Target) -> str | None:
        """None if ``target`` accepts its first good counterpart, else why it did not."""
        key = target.capability.node_id
        if key not in self.gate:
            first = self.good(target)[0]
            side = "required" if target.capability.provided else "provided"
            await self.rig.reset(target)
            answer, listed = await self.rig.set(target, first)
            await self.rig.reset(target)
            self.gate[key] = (
                None
                if answer.accepted and listed
                else f"{target.name} did not accept the kit's counterpart {first.capability_id}"
                f" at {first.endpoint} ({answer.describe()}; {show(listed)}): pass --remote"
                f" ENDPOINT of a server with a {side}"
                f" {target.capability.type} that it accepts"
            )
        return self.gate[key]


NO_METHOD = "NoMethod"
"""What the probe answers for a method it does not find through HasComponent."""


async def _uncallable(run: WriteRun) -> str | None:
    """Why the kit cannot call a native target's Wiring methods, or None when it can.

    Discovery lists a Wiring capability's methods under any hierarchical reference; a client
    calls those it finds through ``HasComponent`` (IM-3). The first ClearWiring of each target
    (the reset every case starts with) tells the two apart before any case depends on it.
    """
    run.rig.case_id = "preflight"
    for target in run.targets.all():
        if not target.native:
            continue
        answer, _ = await run.rig.clear(target)
        if answer.code == NO_METHOD:
            return (
                f"no ClearWiring is a HasComponent child of {target.method_object}, the Wiring"
                f" capability of {target.name}'s actor"
            )
    return None


def _cannot_call(why: str) -> list[Result]:
    """write.required-replaces fails (it checks IM-3); the others have nothing to call."""
    results = [
        failed(
            Cases.REQUIRED_REPLACES,
            "SetWiring and ClearWiring as HasComponent children of the Wiring capability, where"
            " clients look for methods",
            why,
        )
    ]
    results += [
        not_applicable(case, f"the kit cannot call the Wiring methods ({why})")
        for case in Cases.all()
        if case.side is Side.WRITE and case is not Cases.REQUIRED_REPLACES
    ]
    return results


async def run_write_side(run: WriteRun) -> list[Result]:
    """Every write case, in catalogue order."""
    why = await _uncallable(run)
    if why is not None:
        return _cannot_call(why)
    results: list[Result] = []
    for case, step in (
        (Cases.REQUIRED_REPLACES, required_replaces),
        (Cases.PROVIDED_ADDS, provided_adds),
        (Cases.PROVIDED_IDEMPOTENT, provided_idempotent),
        (Cases.ENDPOINT_FORMS, endpoint_forms),
        (Cases.REFUSE_WRONG_TYPE, refuse_wrong_type),
        (Cases.REFUSE_WRONG_DIRECTION, refuse_wrong_direction),
        (Cases.REFUSE_WRONG_ID, refuse_wrong_id),
        (Cases.REFUSE_NOT_A_CAPABILITY, refuse_not_a_capability),
        (Cases.REFUSE_MISSING_NODE, refuse_missing_node),
        (Cases.REFUSE_UNREACHABLE, refuse_unreachable),
        (Cases.REFUSE_MISSING_MEMBER, refuse_missing_member),
        (Cases.REFUSE_WRONG_SIGNATURE, refuse_wrong_signature),
        (Cases.REFUSE_MALFORMED, refuse_malformed),
        (Cases.REFUSE_UNKNOWN_LOCAL, refuse_unknown_local),
        (Cases.REFUSE_OTHER_ACTOR, refuse_other_actor),
        (Cases.CLEAR_ONE, clear_one),
        (Cases.CLEAR_ALL, clear_all),
        (Cases.CLEAR_MISSING, clear_missing),
        (Cases.MAX_WIRINGS_ENFORCED, max_wirings),
        (Cases.RESTART, restart),
    ):
        run.rig.case_id = case.id
        try:
            results.append(await step(case, run))
        except Exception as exc:  # one case's trouble (a timeout, a lost session) is its result
            results.append(failed(case, "an answer to each call", f"{type(exc).__name__}: {exc}"))
    results.append(model_change_events(run.rig))
    results.append(refusal_status(run.rig, run.targets))
    results.append(argument_results(run.rig))
    return results


def _no(case: Case, what: str) -> Result:
    return not_applicable(case, f"the server has no {what} on an actor with a Wiring endpoint")


async def required_replaces(case: Case, run: WriteRun) -> Result:
    """SetWiring A then B on a required capability lists B only, with the values sent."""
    target = run.targets.required
    if target is None:
        return _no(case, "required capability")
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    first, second = run.good(target)[:2]
    await run.rig.reset(target)
    await run.rig.set(target, first)
    answer, listed = await run.rig.set(target, second)
    await run.rig.reset(target)
    expected = (sent(second.values),)
    if answer.accepted and listed == expected:
        return passed(case, subject=target.name)
    return failed(
        case,
        f"only {show(expected)} listed",
        f"{answer.describe()}; {show(listed)}",
        subject=target.name,
    )


async def provided_adds(case: Case, run: WriteRun) -> Result:
    """Two consumers set on a provided capability are both listed."""
    target = run.targets.provided
    if target is None:
        return _no(case, "native provided capability that takes two consumers")
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    first, second = run.good(target)[:2]
    await run.rig.reset(target)
    await run.rig.set(target, first)
    answer, listed = await run.rig.set(target, second)
    await run.rig.reset(target)
    expected = {sent(first.values), sent(second.values)}
    if answer.accepted and set(listed) == expected and len(listed) == 2:
        return passed(case, subject=target.name)
    return failed(
        case,
        f"both listed: {show(sorted(expected))}",
        f"{answer.describe()}; {show(listed)}",
        subject=target.name,
    )


async def provided_idempotent(case: Case, run: WriteRun) -> Result:
    """The same consumer set twice on a provided capability is listed once."""
    target = run.targets.provided
    if target is None:
        return _no(case, "native provided capability that takes two consumers")
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    first = run.good(target)[0]
    await run.rig.reset(target)
    await run.rig.set(target, first)
    answer, listed = await run.rig.set(target, first)
    await run.rig.reset(target)
    if answer.accepted and listed == (sent(first.values),):
        return passed(case, subject=target.name)
    return failed(
        case,
        f"Good, one wire listed: {first.capability_id}",
        f"{answer.describe()}; {show(listed)}",
        subject=target.name,
    )


def other_form(endpoint: str) -> str:
    """``endpoint`` written another way that IM-15 calls the same: OPC.TCP, a trailing slash."""
    scheme, sep, rest = endpoint.partition("://")
    return f"{scheme.upper()}{sep}{rest.rstrip('/')}/"


async def endpoint_forms(case: Case, run: WriteRun) -> Result:
    """A wire set again with its endpoint in another form is one wire; cleared in that form."""
    target = run.targets.provided or run.targets.required
    if target is None or not target.native:
        return _no(case, "native capability")
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    first = run.good(target)[0]
    variant = Remote(first.capability_id, other_form(first.endpoint), first.node_id, first.role)
    await run.rig.reset(target)
    await run.rig.set(target, first)
    answer, listed = await run.rig.set(target, variant)
    expected = (sent(first.values),)
    if not (answer.accepted and listed == expected):
        await run.rig.reset(target)
        return failed(
            case,
            f"Good, one wire listed ({first.capability_id}) after setting it again as"
            f" {variant.endpoint}",
            f"{answer.describe()}; {show(listed)}",
            subject=target.name,
        )
    answer, listed = await run.rig.clear(target, variant)
    await run.rig.reset(target)
    if answer.accepted and not listed:
        return passed(case, subject=target.name)
    return failed(
        case,
        f"ClearWiring with {variant.endpoint}: Good, no wire listed",
        f"{answer.describe()}; {show(listed)}",
        subject=target.name,
    )


async def _refused(
    case: Case,
    run: WriteRun,
    code: str,
    remote: Remote | None = None,
    *,
    raw: Sequence[str] | None = None,
    local: str | None = None,
    at_fault: int,
    target: Target | None = None,
) -> Result:
    """Set ``remote`` (or the ``raw`` arguments) on ``target`` (the primary target by
    default): refused, nothing listed.

    ``at_fault`` is the SetWiring argument IM-21 names for this refusal (IM-29).
    """
    target = target or run.targets.primary
    if target is None:
        return _no(case, "capability")
    before = await run.rig.reset(target)
    run.rig.at_fault = at_fault
    if raw is not None:
        answer, listed = await run.rig.set_raw(target, raw)
    else:
        assert remote is not None
        answer, listed = await run.rig.set(target, remote, local=local)
    await run.rig.reset(target)
    return _judge_refusal(case, target, code, answer, before, listed)


def _judge_refusal(
    case: Case,
    target: Target,
    code: str,
    answer: Answer,
    before: tuple[WireValues, ...],
    listed: tuple[WireValues, ...],
) -> Result:
    wanted = code if target.native else "a text other than 'Wiring completed'"
    expected = f"refused ({wanted}), {show(before)}"
    right_code = not target.native or answer.code == code
    if not answer.accepted and right_code and listed == before:
        note = "answered as text (see write.refusal-status)" if answer.as_text else ""
        return passed(case, note, subject=target.name)
    return failed(case, expected, f"{answer.describe()}; {show(listed)}", subject=target.name)


def _counterparts(run: WriteRun) -> tuple[Target, Counterparts] | None:
    target = run.targets.primary
    if target is None:
        return None
    return target, run.counterparts[target.capability.node_id]


async def refuse_wrong_type(case: Case, run: WriteRun) -> Result:
    """A counterpart of another Type is refused with BadTypeMismatch."""
    found = _counterparts(run)
    if found is None:
        return _no(case, "capability")
    return await _refused(
        case, run, "BadTypeMismatch", run.reference.remote(found[1].other_type), at_fault=3
    )


async def refuse_wrong_direction(case: Case, run: WriteRun) -> Result:
    """A counterpart of the same direction is refused with BadTypeMismatch."""
    found = _counterparts(run)
    if found is None:
        return _no(case, "capability")
    remote = run.reference.remote(found[1].same_direction)
    return await _refused(case, run, "BadTypeMismatch", remote, at_fault=3)


async def refuse_wrong_id(case: Case, run: WriteRun) -> Result:
    """A good counterpart named by another Id is refused with BadTypeMismatch."""
    found = _counterparts(run)
    if found is None:
        return _no(case, "capability")
    good = run.reference.remote(found[1].good[0])
    remote = Remote("ConformanceWrongId", good.endpoint, good.node_id, good.role)
    return await _refused(case, run, "BadTypeMismatch", remote, at_fault=1)


async def refuse_not_a_capability(case: Case, run: WriteRun) -> Result:
    """An existing node that is not a capability is refused with BadTypeMismatch."""
    return await _refused(
        case, run, "BadTypeMismatch", run.reference.not_a_capability(), at_fault=3
    )


async def refuse_missing_node(case: Case, run: WriteRun) -> Result:
    """A node that does not exist is refused with BadNodeIdUnknown."""
    return await _refused(case, run, "BadNodeIdUnknown", run.reference.missing(), at_fault=3)


async def refuse_unreachable(case: Case, run: WriteRun) -> Result:
    """An endpoint where nobody listens is refused with BadCommunicationError."""
    found = _counterparts(run)
    if found is None:
        return _no(case, "capability")
    good = run.reference.remote(found[1].good[0])
    remote = Remote(good.capability_id, run.unreachable, good.node_id, good.role)
    return await _refused(case, run, "BadCommunicationError", remote, at_fault=2)


async def refuse_missing_member(case: Case, run: WriteRun) -> Result:
    """A counterpart without the members its type has is refused with BadTypeMismatch."""
    target = run.targets.required
    if target is None:
        return _no(case, "required capability (members are resolved by the required end)")
    bare = run.counterparts[target.capability.node_id].bare
    if bare is None:
        return not_applicable(
            case,
            f"the kit knows no members of {target.capability.type}: pass --remote ENDPOINT of"
            " a server providing it with ImplementedBy",
        )
    remote = run.reference.remote(bare)
    return await _refused(case, run, "BadTypeMismatch", remote, at_fault=3, target=target)


async def refuse_wrong_signature(case: Case, run: WriteRun) -> Result:
    """A counterpart whose member has another signature than the type's published one (a
    variable of another data type, a method of other arguments) is refused with
    BadTypeMismatch (IM-50)."""
    target = run.targets.required
    if target is None:
        return _no(case, "required capability (members are checked by the required end)")
    wrong = run.counterparts[target.capability.node_id].mis_signed
    if wrong is None:
        return not_applicable(
            case,
            f"wired publishes no definition of {target.capability.type}, so no member's"
            " signature is known (members learnt from a provider's ImplementedBy carry none)",
        )
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    remote = run.reference.remote(wrong)
    return await _refused(case, run, "BadTypeMismatch", remote, at_fault=3, target=target)


async def refuse_malformed(case: Case, run: WriteRun) -> Result:
    """A non-opc.tcp endpoint, and a text that is no NodeId beside an endpoint nobody answers
    at, are refused with BadInvalidArgument: the offline checks come before any connection."""
    found = _counterparts(run)
    if found is None:
        return _no(case, "capability")
    good = run.reference.remote(found[1].good[0])
    first = await _refused(
        case,
        run,
        "BadInvalidArgument",
        raw=[good.capability_id, "http://127.0.0.1:1", good.node_id, ""],
        at_fault=2,
    )
    if first.verdict.value == "fail":
        return first
    return await _refused(
        case,
        run,
        "BadInvalidArgument",
        raw=[good.capability_id, run.unreachable, "no node id", ""],
        at_fault=3,
    )


async def refuse_unknown_local(case: Case, run: WriteRun) -> Result:
    """A LocalCapabilityId the actor does not have is refused with BadInvalidArgument."""
    target = run.targets.primary
    if target is None:
        return _no(case, "capability")
    remote = run.good(target)[0]
    return await _refused(case, run, "BadInvalidArgument", remote, local=NO_SUCH_ID, at_fault=0)


async def refuse_other_actor(case: Case, run: WriteRun) -> Result:
    """A LocalCapabilityId of another actor is refused with BadInvalidArgument."""
    target, other = run.targets.primary, run.targets.other_actor
    if target is None:
        return _no(case, "capability")
    if other is None:
        return not_applicable(case, "the server has one actor only")
    remote = run.good(target)[0]
    return await _refused(case, run, "BadInvalidArgument", remote, local=other.id, at_fault=0)


def _clear_target(run: WriteRun) -> Target | None:
    return run.targets.provided or run.targets.required


async def clear_one(case: Case, run: WriteRun) -> Result:
    """ClearWiring of one of two wires leaves the other; of a required one's wire, none."""
    target = _clear_target(run)
    if target is None or not target.native:
        return _no(case, "native capability (the prototype has no ClearWiring)")
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    good = run.good(target)
    await run.rig.reset(target)
    wired = good[:2] if target.capability.provided else good[:1]
    for remote in wired:
        await run.rig.set(target, remote)
    answer, listed = await run.rig.clear(target, wired[0])
    await run.rig.reset(target)
    expected = tuple(sent(r.values) for r in wired[1:])
    if answer.accepted and listed == expected:
        return passed(case, subject=target.name)
    return failed(
        case,
        f"Good, {show(expected)}",
        f"{answer.describe()}; {show(listed)}",
        subject=target.name,
    )


async def clear_all(case: Case, run: WriteRun) -> Result:
    """ClearWiring with an empty endpoint (SET_WIRING with one) removes every wire."""
    target = _clear_target(run)
    if target is None:
        return _no(case, "capability")
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    good = run.good(target)
    await run.rig.reset(target)
    for remote in good[:2] if target.capability.provided else good[:1]:
        await run.rig.set(target, remote)
    answer, listed = await run.rig.clear(target)
    if answer.accepted and not listed:
        return passed(case, subject=target.name)
    return failed(
        case, "Good, no wire listed", f"{answer.describe()}; {show(listed)}", subject=target.name
    )


async def clear_missing(case: Case, run: WriteRun) -> Result:
    """ClearWiring of a wire that is not listed answers Good and leaves the list as it was."""
    target = _clear_target(run)
    if target is None or not target.native:
        return _no(case, "native capability (the prototype has no ClearWiring)")
    good = run.good(target)
    await run.rig.reset(target)
    kept: tuple[WireValues, ...] = ()
    if await run.usable(target) is None:
        await run.rig.set(target, good[0])
        kept = (sent(good[0].values),)
    answer, listed = await run.rig.clear(target, good[1])
    await run.rig.reset(target)
    if answer.accepted and listed == kept:
        return passed(case, subject=target.name)
    return failed(
        case,
        f"Good, {show(kept)}",
        f"{answer.describe()}; {show(listed)}",
        subject=target.name,
    )


async def max_wirings(case: Case, run: WriteRun) -> Result:
    """MaxWirings consumers are accepted, one more is refused with BadTooManyOperations."""
    target = run.targets.limited
    if target is None:
        if run.targets.limited_too_big is not None:
            return not_applicable(
                case, f"MaxWirings of {run.targets.limited_too_big.id} is above what the kit fills"
            )
        return _no(case, "native provided capability with MaxWirings")
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    limit = target.capability.max_wirings or 0
    good = run.good(target)
    await run.rig.reset(target)
    listed: tuple[WireValues, ...] = ()
    for index, remote in enumerate(good[:limit], start=1):
        answer, listed = await run.rig.set(target, remote)
        if not answer.accepted:
            await run.rig.reset(target)
            return failed(
                case,
                f"consumers 1 to {limit} accepted",
                f"consumer {index}: {answer.describe()}",
                subject=target.name,
            )
    before = listed
    run.rig.at_fault = 0
    answer, listed = await run.rig.set(target, good[limit])
    await run.rig.reset(target)
    if not answer.accepted and answer.code == "BadTooManyOperations" and listed == before:
        return passed(case, f"MaxWirings {limit}", subject=target.name)
    return failed(
        case,
        f"consumer {limit + 1} refused (BadTooManyOperations), {len(before)} listed",
        f"{answer.describe()}; {len(listed)} listed",
        subject=target.name,
    )


async def restart(case: Case, run: WriteRun) -> Result:
    """A wire set before a restart is listed after it."""
    target = run.targets.required or run.targets.provided
    if run.restart is None:
        return skipped(case, "no --restart-cmd: the kit cannot restart the server")
    if target is None:
        return _no(case, "capability")
    why = await run.usable(target)
    if why:
        return not_applicable(case, why)
    remote = run.good(target)[0]
    await run.rig.reset(target)
    _, before = await run.rig.set(target, remote)
    await run.restart()
    run.rig.forget()
    if not await run.rig.probe.reopen(within=run.restart_wait):
        return failed(
            case,
            f"the server answers within {run.restart_wait:g} s of the restart",
            "no answer",
            subject=target.name,
        )
    listed = await run.rig.listed(target)
    await run.rig.reset(target)
    if listed == before and before:
        return passed(case, subject=target.name)
    return failed(case, f"after the restart: {show(before)}", show(listed), subject=target.name)
