"""Loading a spec file: parse, validate, cross-check, and report every error by its place.

``load_spec`` either returns a ``LoadedSpec`` or raises ``SpecRejected`` with all the
errors found, each naming file, line, column and field, in words a plant engineer reads
("unknown field 'prnue' (did you mean 'prune'?)"). It never raises anything else for a
bad file: a daemon that calls it keeps its last good spec on rejection.
"""

from __future__ import annotations

import difflib
import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

from pydantic import BaseModel, ValidationError

from wired.spec.document import Document, Path, dotted, parse
from wired.spec.errors import Location, SpecError, SpecRejected
from wired.spec.schema import WiringSpec


@dataclass(frozen=True, slots=True)
class LoadedSpec:
    """A valid spec, where it came from, and a digest of its bytes (changes mean edits)."""

    spec: WiringSpec
    source: str
    digest: str
    wire_lines: tuple[int, ...] = ()
    """The line of each entry of ``wires``, in order (for messages naming ``file:line``)."""
    raw: bytes = field(default=b"", compare=False, repr=False)
    """The bytes it was read from (what a member proposes as the cell's spec, ``wired.ha``)."""

    def wire_origin(self, index: int) -> str:
        """``file:line`` of ``wires[index]``."""
        line = self.wire_lines[index] if index < len(self.wire_lines) else 0
        return f"{self.source}:{line}" if line else self.source


def load_spec(path: FilePath) -> LoadedSpec:
    """Read and check the spec at ``path``; SpecRejected with every error if it is not usable."""
    source = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise SpecRejected(
            source, [SpecError(Location(source, 1, 1), "", f"cannot read: {reason}")]
        ) from None
    return load_spec_bytes(raw, source=source)


def load_spec_bytes(raw: bytes, *, source: str) -> LoadedSpec:
    """Check spec text given as bytes (``source`` names it in errors)."""
    try:
        document = parse(raw, source=source)
    except SpecError as error:
        raise SpecRejected(source, [error]) from None
    if not isinstance(document.data, dict):
        raise SpecRejected(
            source, [SpecError(document.locate(()), "", "the file must be a mapping (key: value)")]
        )
    try:
        spec = WiringSpec.model_validate(document.data)
    except ValidationError as exc:
        raise SpecRejected(source, _in_file_order(_explain(exc, document))) from None
    errors = list(_cross_check(spec, document))
    if errors:
        raise SpecRejected(source, _in_file_order(errors))
    return LoadedSpec(
        spec=spec,
        source=source,
        digest=hashlib.sha256(raw).hexdigest(),
        wire_lines=tuple(document.locate(("wires", i)).line for i in range(len(spec.wires))),
        raw=raw,
    )


def _in_file_order(errors: list[SpecError]) -> list[SpecError]:
    return sorted(errors, key=lambda e: (e.location.line, e.location.column))


# ----------------------------------------------------------------------- schema errors


def _explain(exc: ValidationError, document: Document) -> list[SpecError]:
    errors = []
    seen: set[tuple[Path, str]] = set()
    for item in exc.errors(include_url=False):
        path = tuple(part for part in item["loc"] if part != "[key]")
        kind = item["type"]
        if kind == "extra_forbidden":
            message = _unknown_field(path, document)
            location = document.locate(path, key=True)
        else:
            message = _in_words(kind, item)
            location = document.locate(path)
        if (path, message) in seen:
            continue
        seen.add((path, message))
        errors.append(SpecError(location, dotted(path), message))
    return errors


def _unknown_field(path: Path, document: Document) -> str:
    name = str(path[-1])
    if name in {"password", "secret", "token"}:
        return (
            f"unknown field {name!r}: secrets never go in the spec; use passwordFile or passwordEnv"
        )
    model = _model_at(path[:-1])
    known = sorted(_aliases(model)) if model else []
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    hint = (
        f" (did you mean {close[0]!r}?)"
        if close
        else (f" (known: {', '.join(known)})" if known else "")
    )
    return f"unknown field {name!r}{hint}"


def _model_at(path: Path) -> type[BaseModel] | None:
    """The pydantic model that validates the mapping at ``path`` of the spec."""
    model: type[BaseModel] = WiringSpec
    for part in path:
        if isinstance(part, int):
            continue
        field = next(
            (f for n, f in model.model_fields.items() if (f.alias or n) == part),
            None,
        )
        if field is None:
            # a dict key (server name, capability ref): the model of its values
            continue
        inner = _model_in(field.annotation)
        if inner is None:
            return None
        model = inner
    return model


def _model_in(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _aliases(model: type[BaseModel]) -> Iterable[str]:
    return ((field.alias or name) for name, field in model.model_fields.items())


_WORDS = {
    "missing": "is required but missing",
    "bool_type": "must be true or false",
    "string_type": "must be text",
    "int_type": "must be a whole number",
    "dict_type": "must be a mapping (key: value)",
    "list_type": "must be a list (- item)",
    "model_type": "must be a mapping (key: value)",
    "model_attributes_type": "must be a mapping (key: value)",
    "too_short": "must not be empty",
}


def _in_words(kind: str, item: Any) -> str:
    if kind == "literal_error":
        expected = item.get("ctx", {}).get("expected", "")
        return f"must be {expected}, not {item.get('input')!r}"
    if kind in {"value_error", "assertion_error"}:
        return str(item["msg"]).removeprefix("Value error, ")
    if kind == "string_pattern_mismatch":
        return f"{item.get('input')!r} is not a valid name (letters, digits, _ . -)"
    if kind == "greater_than_equal":
        return f"must be at least {item.get('ctx', {}).get('ge')}"
    words = _WORDS.get(kind)
    if words is None:
        return str(item["msg"])
    if kind != "missing" and "input" in item:
        return f"{words}, not {item['input']!r}"
    return words


# ----------------------------------------------------------------------- cross checks


def _cross_check(spec: WiringSpec, document: Document) -> Iterable[SpecError]:
    """What no single field can know: references between the parts of the spec."""
    names = sorted(spec.servers)
    endpoints: dict[str, str] = {}
    for name, entry in spec.servers.items():
        if entry.endpoint is None:
            if spec.discovery is None:
                yield SpecError(
                    document.locate(("servers", name)),
                    f"servers.{name}",
                    f"no endpoint, and no discovery servers to find {entry.application_uri}"
                    " through: give servers." + name + ".endpoint, or list them under"
                    " discovery.servers",
                )
            continue
        key = entry.endpoint.lower().rstrip("/")
        if key in endpoints:
            yield SpecError(
                document.locate(("servers", name, "endpoint")),
                f"servers.{name}.endpoint",
                f"same endpoint as server {endpoints[key]!r}: one server, one name",
            )
        endpoints.setdefault(key, name)
    identities: dict[str, str] = {}
    for name, entry in spec.servers.items():
        uri = entry.application_uri
        if uri is None:
            continue
        if uri in identities:
            yield SpecError(
                document.locate(("servers", name, "applicationUri")),
                f"servers.{name}.applicationUri",
                f"same applicationUri as server {identities[uri]!r}: one machine, one name",
            )
        identities.setdefault(uri, name)

    required_at: dict[str, int] = {}
    provided_by: dict[str, list[int]] = {}
    for index, wire in enumerate(spec.wires):
        for side in ("required", "provided"):
            owner = getattr(wire, side).partition("/")[0]
            if owner not in spec.servers:
                yield _unknown_server(document, ("wires", index, side), owner, names)
        if wire.required == wire.provided:
            yield SpecError(
                document.locate(("wires", index, "provided")),
                f"wires[{index}].provided",
                "a capability cannot be wired to itself",
            )
        if wire.required in required_at:
            yield SpecError(
                document.locate(("wires", index, "required")),
                f"wires[{index}].required",
                f"{wire.required} is already wired at wires[{required_at[wire.required]}]:"
                " a required capability has exactly one wire",
            )
        required_at.setdefault(wire.required, index)
        provided_by.setdefault(wire.provided, []).append(index)

    for ref, indices in provided_by.items():
        if ref in required_at:
            for index in indices:
                yield SpecError(
                    document.locate(("wires", index, "provided")),
                    f"wires[{index}].provided",
                    f"{ref} is required at wires[{required_at[ref]}]: a wire joins a required"
                    " capability to a provided one, never two required ones",
                )
        override = spec.capabilities.get(ref)
        if override is not None and len(indices) > override.max_consumers:
            index = indices[override.max_consumers]
            yield SpecError(
                document.locate(("wires", index, "provided")),
                f"wires[{index}].provided",
                f"{ref} serves at most {override.max_consumers} consumer(s)"
                f" (capabilities.{ref}.maxConsumers), but wires"
                f" {', '.join(f'[{i}]' for i in indices)} all use it",
            )

    for ref in spec.capabilities:
        owner = ref.partition("/")[0]
        if owner not in spec.servers:
            yield _unknown_server(document, ("capabilities", ref), owner, names, key=True)


def _unknown_server(
    document: Document, path: Path, server: str, names: list[str], *, key: bool = False
) -> SpecError:
    close = difflib.get_close_matches(server, names, n=1, cutoff=0.6)
    hint = f"did you mean {close[0]!r}?" if close else f"servers are: {', '.join(names)}"
    return SpecError(
        document.locate(path, key=key), dotted(path), f"unknown server {server!r} ({hint})"
    )
