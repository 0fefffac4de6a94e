"""A wire as an actor records it, and the checks of SetWiring's arguments that need no network.

A ``Refused`` travels back to the caller as an OPC UA status code (and, for the prototype
dialect, as text); it also names the input argument at fault so that the Wiring endpoint
can mark it in InputArgumentResults.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any
from urllib.parse import urlsplit

from asyncua import ua

from wired.contract import ENDPOINT_SCHEME, Refusal


@dataclass(frozen=True, slots=True)
class Wire:
    """One wire of a local capability: where its counterpart capability lives."""

    remote_capability_id: str
    remote_endpoint: str
    remote_node_id: str
    remote_role: str = ""

    @property
    def key(self) -> tuple[str, str]:
        """What identifies a wire among a capability's wires: endpoint and remote node."""
        return (normalise_endpoint(self.remote_endpoint), self.remote_node_id)

    def to_json(self) -> dict[str, str]:
        """The wire as a JSON object (the store's format)."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: Any) -> Wire:
        """A wire from the store's JSON object; ValueError when it is not one."""
        if not isinstance(data, dict):
            raise ValueError(f"a wire must be an object, not {type(data).__name__}")
        fields = ("remote_capability_id", "remote_endpoint", "remote_node_id", "remote_role")
        unknown = set(data) - set(fields)
        if unknown:
            raise ValueError(f"unknown wire fields: {', '.join(sorted(unknown))}")
        values = {name: data.get(name, "") for name in fields}
        for name, value in values.items():
            if not isinstance(value, str):
                raise ValueError(f"wire field {name} must be a string")
        return cls(**values)


class Refused(Exception):
    """A wiring call refused: the status code, a message for people, the argument at fault."""

    def __init__(self, refusal: Refusal, message: str, argument: int | None = None) -> None:
        super().__init__(refusal, message, argument)
        self.refusal = refusal
        self.message = message
        self.argument = argument

    def __str__(self) -> str:
        return f"{self.refusal}: {self.message}"

    @property
    def status(self) -> ua.StatusCode:
        """The OPC UA status code the method returns."""
        return ua.StatusCode(getattr(ua.StatusCodes, self.refusal.value))


def normalise_endpoint(url: str) -> str:
    """An endpoint URL in the form used for comparing: lower-case host, no trailing slash."""
    parts = urlsplit(url.strip())
    host = (parts.hostname or "").lower()
    netloc = f"{host}:{parts.port}" if parts.port else host
    path = parts.path.rstrip("/")
    return f"{parts.scheme.lower()}://{netloc}{path}"


def check_endpoint(url: str, *, argument: int) -> str:
    """``url`` if it is an opc.tcp URL with a host and port, else Refused(BadInvalidArgument)."""
    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError as exc:
        raise Refused(Refusal.INVALID_ARGUMENT, f"endpoint {url!r}: {exc}", argument) from None
    if parts.scheme.lower() != ENDPOINT_SCHEME or not parts.hostname or port is None:
        raise Refused(
            Refusal.INVALID_ARGUMENT,
            f"endpoint {url!r} is not an {ENDPOINT_SCHEME}://host:port URL",
            argument,
        )
    return url


def check_node_id(text: str, *, argument: int) -> ua.NodeId:
    """The NodeId written in ``text`` (e.g. ``ns=1;s=Capability1``), else Refused."""
    try:
        return ua.NodeId.from_string(text)
    except Exception:
        raise Refused(
            Refusal.INVALID_ARGUMENT, f"remote node id {text!r} is not a NodeId", argument
        ) from None


def check_wire_arguments(
    remote_capability_id: str, remote_endpoint: str, remote_node_id: str, remote_role: str
) -> Wire:
    """A Wire from SetWiring's remote arguments (positions 1 to 4), each checked offline."""
    if not remote_capability_id:
        raise Refused(Refusal.INVALID_ARGUMENT, "remote capability id is empty", 1)
    check_endpoint(remote_endpoint, argument=2)
    check_node_id(remote_node_id, argument=3)
    return Wire(remote_capability_id, remote_endpoint, remote_node_id, remote_role)
