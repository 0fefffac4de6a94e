"""Spec errors that name their place: file, line, column, field, and what is wrong in words."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Location:
    """A place in a file, 1-based as editors show it."""

    source: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.source}:{self.line}:{self.column}"


class SpecError(Exception):
    """One problem in a spec file."""

    def __init__(self, location: Location, field: str, message: str) -> None:
        super().__init__(location, field, message)
        self.location = location
        self.field = field
        self.message = message

    def __str__(self) -> str:
        where = f"{self.location}: {self.field}: " if self.field else f"{self.location}: "
        return where + self.message


class SpecRejected(Exception):
    """A spec file that cannot be used, with every problem found in it."""

    def __init__(self, source: str, errors: Sequence[SpecError]) -> None:
        super().__init__(source, tuple(errors))
        self.source = source
        self.errors = tuple(errors)

    def __str__(self) -> str:
        count = len(self.errors)
        head = f"{self.source}: {count} error{'s' if count != 1 else ''}"
        return "\n".join([head, *(f"  {error}" for error in self.errors)])
