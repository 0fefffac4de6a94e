"""Member signatures: whether a remote member's arguments and data type are its definition's.

The internal wiring client (``remote``) reads what the remote says of each resolved member
(a method's InputArguments and OutputArguments, a variable's DataType attribute), names
every data type by its built-in type (a subtype by the built-in type it derives from) and
asks here whether that is what the published definition states (docs/information-model.md,
IM-50). Nothing here does I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from wired.actor.definitions import Argument, Member, MemberKind


@dataclass(frozen=True, slots=True)
class FoundSignature:
    """What the remote says of one member, each data type by its built-in type's name.

    A data type that derives from no built-in type is given by its NodeId text. ``data_type``
    is a variable's, "" for a method; ``inputs`` and ``outputs`` a method's (empty where the
    remote has no InputArguments or OutputArguments property).
    """

    data_type: str = ""
    inputs: tuple[Argument, ...] = ()
    outputs: tuple[Argument, ...] = ()


def checks_signature(member: Member) -> bool:
    """Whether the definition states anything of ``member`` to compare with the remote."""
    if member.kind is MemberKind.VARIABLE:
        return bool(member.data_type)
    return member.kind is MemberKind.METHOD and member.signature


def mismatch(member: Member, found: FoundSignature) -> str | None:
    """Why the remote's ``found`` is not ``member``'s signature (None when it is)."""
    if member.kind is MemberKind.VARIABLE:
        if member.data_type and found.data_type != member.data_type:
            return (
                f"variable {member.browse_name} is of data type {found.data_type},"
                f" not {member.data_type}"
            )
        return None
    if member.kind is not MemberKind.METHOD or not member.signature:
        return None
    for side, wanted, there in (
        ("input", member.inputs, found.inputs),
        ("output", member.outputs, found.outputs),
    ):
        why = _arguments_mismatch(wanted, there)
        if why is not None:
            return f"method {member.browse_name}: {side} {why}"
    return None


def _arguments_mismatch(wanted: Sequence[Argument], there: Sequence[Argument]) -> str | None:
    for index, (want, have) in enumerate(zip(wanted, there, strict=False)):
        if want != have:
            return (
                f"argument {index} is {have.name} ({have.data_type}),"
                f" not {want.name} ({want.data_type})"
            )
    if len(wanted) != len(there):
        return f"arguments are {_listed(there)}, not {_listed(wanted)}"
    return None


def _listed(arguments: Sequence[Argument]) -> str:
    if not arguments:
        return "none"
    return "(" + ", ".join(f"{a.name}: {a.data_type}" for a in arguments) + ")"
