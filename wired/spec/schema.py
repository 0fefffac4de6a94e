"""The desired-state wiring spec (``apiVersion: wired/v1``, ``kind: WiringSpec``) as models.

Unknown keys are refused everywhere (a typo must not be silently ignored), types are
strict (``prune: "yes"`` is an error, not True), and secrets are never part of the file:
credentials name a file or an environment variable that holds the password.
"""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

API_VERSION = "wired/v1"
KIND = "WiringSpec"

_NAME = r"[A-Za-z0-9][A-Za-z0-9_.-]*"
_DURATION = re.compile(r"^(?:(\d+(?:\.\d+)?)(ms|s|m|h))+$")
_DURATION_PART = re.compile(r"(\d+(?:\.\d+)?)(ms|s|m|h)")
_UNIT = {"ms": 0.001, "s": 1.0, "m": 60.0, "h": 3600.0}
_ENDPOINT = re.compile(r"^opc\.tcp://[^/:\s]+:\d{1,5}(/\S*)?$", re.IGNORECASE)


def parse_duration(text: str) -> float:
    """Seconds in a duration such as ``30s``, ``500ms``, ``5m`` or ``1m30s``."""
    if not _DURATION.match(text):
        raise ValueError(f"{text!r} is not a duration like 30s, 500ms, 5m or 1h")
    return sum(float(n) * _UNIT[unit] for n, unit in _DURATION_PART.findall(text))


def _duration(text: str) -> str:
    parse_duration(text)
    return text


def _endpoint(text: str) -> str:
    if not _ENDPOINT.match(text):
        raise ValueError(f"{text!r} is not an opc.tcp://host:port endpoint")
    return text


def _capability_ref(text: str) -> str:
    server, _, capability = text.partition("/")
    if not re.fullmatch(_NAME, server) or not capability:
        raise ValueError(f"{text!r} is not SERVER/CAPABILITY_ID (e.g. turntable1/NORTH_CLIENT)")
    return text


Duration = Annotated[str, AfterValidator(_duration)]
Endpoint = Annotated[str, AfterValidator(_endpoint)]
CapabilityRef = Annotated[str, AfterValidator(_capability_ref)]
ServerName = Annotated[str, Field(pattern=f"^{_NAME}$")]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, populate_by_name=True)


class Metadata(_Strict):
    """Who this spec is: a name (the cell) and free-form labels."""

    name: ServerName
    labels: dict[str, str] = Field(default_factory=dict)


SecurityPolicy = Literal["None", "Basic256Sha256", "Aes128_Sha256_RsaOaep", "Aes256_Sha256_RsaPss"]


class Security(_Strict):
    """How the daemon's session to one server is secured."""

    policy: SecurityPolicy = "None"
    mode: Literal["None", "Sign", "SignAndEncrypt"] = "None"
    certificate: str | None = None
    private_key: str | None = Field(default=None, alias="privateKey")
    server_certificate: str | None = Field(default=None, alias="serverCertificate")
    trust_list: str | None = Field(default=None, alias="trustList")
    """A folder of trusted CA or server certificates; servers presenting others are refused."""

    @model_validator(mode="after")
    def _consistent(self) -> Security:
        if (self.policy == "None") != (self.mode == "None"):
            raise ValueError("policy None goes with mode None, and only with it")
        if self.policy != "None" and not (self.certificate and self.private_key):
            raise ValueError(f"policy {self.policy} needs certificate and privateKey")
        return self


class Credentials(_Strict):
    """A user name and where its password is kept (never the password itself)."""

    username: str = Field(min_length=1)
    password_file: str | None = Field(default=None, alias="passwordFile")
    password_env: str | None = Field(default=None, alias="passwordEnv")

    @model_validator(mode="after")
    def _one_source(self) -> Credentials:
        if (self.password_file is None) == (self.password_env is None):
            raise ValueError("give exactly one of passwordFile or passwordEnv")
        return self


class Position(_Strict):
    """Where a server's part of the line stands on the hall's plan, for the page: ``row``
    from the top, ``column`` from the left, both counted from 0."""

    row: int = Field(ge=0, le=999)
    column: int = Field(ge=0, le=999)


class ServerEntry(_Strict):
    """One OPC UA server of the cell that the daemon may contact."""

    # An entry of ``servers``, named apart from the discovered ``wired.model.cell.Server``.
    # Its JSON Schema title stays "Server" (pydantic takes the ``$defs`` key from the class
    # name, with no setting to keep it; nothing publishes or compares the spec's schema).
    model_config = ConfigDict(title="Server")

    endpoint: Endpoint | None = None
    """Where the server is; None: wherever the discovery servers (``discovery.servers``)
    say the server with this ``applicationUri`` is, looked up again when it is lost."""
    suspend: bool = False
    security: Security = Field(default_factory=Security)
    credentials: Credentials | None = None
    timeout: Duration = "5s"
    group: ServerName | None = None
    """The part of the line it belongs to (a cell, a station): the page draws a group as one
    box that collapses, and lays it out together. Nothing else reads it."""
    position: Position | None = None
    """Where its group (or what its wires join) is drawn on the page: at that row and column
    of a plan of the line, the others below it. Nothing else reads it."""
    application_uri: str | None = Field(default=None, alias="applicationUri", min_length=1)
    """Who the server must be (its ApplicationUri): checked at every scan; a server at the
    endpoint that says it is another is not touched (``IdentityMismatch``)."""

    @property
    def located(self) -> str:
        """The endpoint: the given one, or where discovery placed the server
        (``wired.spec.placement``); LookupError for a server found by identity not placed."""
        if self.endpoint is None:
            raise LookupError(f"{self.application_uri} has not been looked up")
        return self.endpoint

    @model_validator(mode="after")
    def _findable(self) -> ServerEntry:
        if self.endpoint is None and self.application_uri is None:
            raise ValueError(
                "give an endpoint, or an applicationUri to find the server by through the"
                " discovery servers (discovery.servers)"
            )
        return self


class Wire(_Strict):
    """One desired wire: a required capability and the provided one it must use."""

    required: CapabilityRef
    provided: CapabilityRef
    suspend: bool = False


class CapabilityOverride(_Strict):
    """Settings of one provided capability that override what its server says."""

    max_consumers: int = Field(alias="maxConsumers", ge=1)


class Compatibility(_Strict):
    """Capability types that may be wired to each other although their URIs differ."""

    type: str = Field(min_length=1)
    compatible_with: list[str] = Field(alias="compatibleWith", min_length=1)


class Discovery(_Strict):
    """The OPC UA discovery servers (an LDS, an LDS-ME) that say where the servers given
    only by their ``applicationUri`` are."""

    servers: list[Endpoint] = Field(min_length=1)
    """Each asked with FindServers (and FindServersOnNetwork where it is an LDS-ME); what
    two of them say of one machine must agree, or the machine is not used."""
    timeout: Duration = "5s"
    """How long one discovery server may take to answer."""
    interval: Duration = "30s"
    """How often they are asked again (and at once when a server found through them is lost)."""


class Policy(_Strict):
    """How the daemon reconciles."""

    prune: bool = False
    """Remove wires of capabilities the spec does not name. Off by default: a spec that
    forgot a wire must not unwire production (see docs/spec.md, "What wired removes")."""
    resync: Duration = "30s"


class WiringSpec(_Strict):
    """The whole file."""

    api_version: Literal["wired/v1"] = Field(alias="apiVersion")
    kind: Literal["WiringSpec"]
    metadata: Metadata
    servers: dict[ServerName, ServerEntry] = Field(min_length=1)
    wires: list[Wire] = Field(default_factory=list)
    capabilities: dict[CapabilityRef, CapabilityOverride] = Field(default_factory=dict)
    compatibility: list[Compatibility] = Field(default_factory=list)
    discovery: Discovery | None = None
    policy: Policy = Field(default_factory=Policy)
