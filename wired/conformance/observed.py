"""The cases judged from what the other write cases observed: events, refusals, their marks.

The rig records every change of listed wires (and whether its model-change event came)
and every native refusal (with the argument the case expected at fault); these cases read
those records once the other write cases are done. Pure.
"""

from __future__ import annotations

from wired.conformance.answers import misplaced_marks
from wired.conformance.catalogue import Cases, Result, failed, not_applicable, passed
from wired.conformance.rig import Rig
from wired.conformance.subjects import Targets


def model_change_events(rig: Rig) -> Result:
    """Each change of listed wires was followed by a GeneralModelChangeEvent naming it."""
    case = Cases.MODEL_CHANGE_EVENT
    if not rig.changes:
        return not_applicable(case, "the kit changed no wire")
    if not rig.probe.subscribed:
        return failed(
            case,
            "a subscription to the Server object's events",
            "the server refused it; wired sees changes only at its resync",
        )
    missing = [c for c in rig.changes if not c.event]
    if not missing:
        return passed(case, f"{len(rig.changes)} changes, each announced")
    where = ", ".join(sorted({f"{c.capability_id} in {c.case_id}" for c in missing})[:3])
    return failed(
        case,
        f"an event naming the capability within {1.0:g} s of each of {len(rig.changes)} changes",
        f"{len(missing)} without one ({where}); wired then depends on its resync",
    )


def refusal_status(rig: Rig, targets: Targets) -> Result:
    """Every native refusal came as a Bad status code, not as Good with a text."""
    case = Cases.REFUSAL_STATUS
    if not rig.refusals:
        if targets.primary is not None and not targets.primary.native:
            return not_applicable(case, "the prototype's SET_WIRING answers refusals as text")
        return not_applicable(case, "no native call was refused")
    texts = [r for r in rig.refusals if r.answer.as_text]
    if not texts:
        return passed(case, f"{len(rig.refusals)} refusals, each a Bad status")
    example = texts[0]
    return failed(
        case,
        "a Bad status code with InputArgumentResults",
        f"{len(texts)} of {len(rig.refusals)} refusals answered Good with a text, e.g."
        f" {example.answer.text!r} in {example.case_id}",
    )


def argument_results(rig: Rig) -> Result:
    """Each native refusal's InputArgumentResults, where given, mark only the argument at fault."""
    case = Cases.ARGUMENT_RESULTS
    judged = [
        r
        for r in rig.refusals
        if r.at_fault is not None and not r.answer.as_text and r.answer.code is not None
    ]
    if not judged:
        return not_applicable(case, "no native call was refused with an argument at fault")
    problems = [
        (r, wrong)
        for r in judged
        if (wrong := misplaced_marks(r.answer.input_results, r.arguments, r.at_fault or 0))
    ]
    given = sum(1 for r in judged if r.answer.input_results)
    if not problems:
        note = f"{given} of {len(judged)} refusals gave InputArgumentResults, each right"
        return passed(case, note)
    shown = "; ".join(f"{r.case_id} ({r.answer.code}): {wrong}" for r, wrong in problems[:3])
    return failed(
        case,
        "no InputArgumentResults, or one per argument, Bad at the argument IM-21 names only",
        f"{len(problems)} of {len(judged)} refusals: {shown}",
    )
