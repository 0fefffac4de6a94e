"""The desired-state file: its schema, and loading it with errors that name their place."""

from wired.spec.errors import Location, SpecError, SpecRejected
from wired.spec.load import LoadedSpec, load_spec, load_spec_bytes
from wired.spec.schema import WiringSpec, parse_duration

__all__ = [
    "LoadedSpec",
    "Location",
    "SpecError",
    "SpecRejected",
    "WiringSpec",
    "load_spec",
    "load_spec_bytes",
    "parse_duration",
]
