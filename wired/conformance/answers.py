"""What a wiring call's answer means, in either dialect, and how a listed wire compares.

Native: Good without outputs accepts; a Bad status refuses with that code; Good with a
text output is a refusal said the prototype's way (the code, if any, read from the text).
Prototype: "Wiring completed" accepts; any other text refuses. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

from wired.contract import Prototype
from wired.model.addressing import normalise_endpoint
from wired.model.cell import ListedWire


@dataclass(frozen=True, slots=True)
class Answer:
    """A call's answer as the cases judge it."""

    accepted: bool
    code: str | None
    """The refusal's status code (from the status or the text); None when not known."""
    text: str | None = None
    as_text: bool = False
    """The refusal came as Good with a text output instead of a Bad status."""
    input_results: tuple[str, ...] = ()
    """The InputArgumentResults of a refusal, one status name per argument (maybe none)."""

    def describe(self) -> str:
        """The answer for a failure message."""
        if self.accepted:
            return "Good (accepted)"
        if self.as_text:
            return f"Good with the text {self.text!r}"
        if self.text is not None and self.code is None:
            return repr(self.text)
        return self.code or "a refusal"


def _code_in(text: str) -> str | None:
    name = text.partition(":")[0].strip()
    return name if name.startswith("Bad") and name.isidentifier() else None


def judge_answer(
    status: str, text: str | None, *, native: bool, input_results: tuple[str, ...] = ()
) -> Answer:
    """The meaning of an answer (status name, first text output) to a wiring method."""
    if status != "Good":
        return Answer(False, status, text, input_results=input_results)
    if native:
        if text:
            return Answer(False, _code_in(text), text, as_text=True)
        return Answer(True, None)
    if text == Prototype.WIRING_COMPLETED:
        return Answer(True, None, text)
    return Answer(False, _code_in(text or ""), text)


WireValues = tuple[str, str, str, str]


def values_of(wire: ListedWire) -> WireValues:
    """A listed wire's four values, the endpoint normalised."""
    return (
        wire.remote_capability_id,
        normalise_endpoint(wire.remote_endpoint),
        wire.remote_node_id,
        wire.remote_role,
    )


def sent(values: WireValues) -> WireValues:
    """Values as sent, the endpoint normalised like a listed wire's."""
    capability_id, endpoint, node_id, role = values
    return (capability_id, normalise_endpoint(endpoint), node_id, role)


def show(wires: tuple[WireValues, ...] | list[WireValues]) -> str:
    """Listed wires for a message: each as Id@endpoint."""
    if not wires:
        return "no wire listed"
    return ", ".join(f"{w[0]}@{w[1]}" for w in wires)


def misplaced_marks(input_results: tuple[str, ...], count: int, at_fault: int) -> str | None:
    """What is wrong with a refusal's InputArgumentResults (IM-29), or None if nothing is.

    None given is allowed; given, there is one per argument, Bad at ``at_fault`` only.
    """
    if not input_results:
        return None
    if len(input_results) != count:
        return f"{len(input_results)} InputArgumentResults for {count} arguments"
    bad = [i for i, code in enumerate(input_results) if code != "Good"]
    if bad != [at_fault]:
        shown = ", ".join(f"{i}: {code}" for i, code in enumerate(input_results))
        return f"argument {at_fault} at fault, marked [{shown}]"
    return None
