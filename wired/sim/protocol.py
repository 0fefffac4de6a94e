"""The pallet-sync capability: its type, members, states and the messages of a handover.

A handover moves one pallet between a consumer (a turntable side, which drives it) and a
provider (a station, a plotter or another turntable's side). The provider exposes:

* ``State`` (String variable): IDLE_EMPTY, IDLE_LOADED, BUSY, READY, EXECUTE or COMPLETE;
* ``Initiate(Direction, Consumer, Pallet) -> Result``: LOAD (the consumer gives ``Pallet``),
  UNLOAD (the consumer takes; the result offers the pallet) or ABORT (``Pallet`` is the
  token of the READY handover to drop). ``Consumer`` is the consumer's physical position,
  e.g. ``turntable1/NORTH``;
* ``Start(Token, Consumer) -> Result``: performs the READY handover (the physical transfer).

Every argument and result is a String; pallets and results are JSON. Methods never raise:
a refusal is a ``REFUSED`` result with a reason. This module is pure data and encoding.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, replace
from typing import Any, Final

from wired.actor import CapabilityDefinition
from wired.actor.definitions import published_definition

SYNC_TYPE_PREFIX: Final = "urn:factory-in-a-box:capability:"
SYNC_TYPE_URI: Final = SYNC_TYPE_PREFIX + "pallet-sync:1"
SYNC: Final[CapabilityDefinition] = published_definition(SYNC_TYPE_URI)
"""The type as wired publishes it (``wired/actor/types/pallet-sync-1.capability.json``): its
members with their signatures, which a turntable's side checks at every wire (IM-50)."""
SYNC_V2_TYPE_URI: Final = SYNC_TYPE_PREFIX + "pallet-sync:2"
SYNC_V2: Final[CapabilityDefinition] = published_definition(SYNC_V2_TYPE_URI)
"""A newer variant (a new plotter head's controller), the same members; its published
document declares pallet-sync:1 compatible, so the turntables accept it."""


def sync_type_uri(variant: str) -> str:
    """The type URI of a variant written in a topology: ``pallet-sync:2`` -> its URN."""
    return SYNC_TYPE_PREFIX + variant


#: Id of the single sync capability of stations and plotters (the paper's "SyncServer").
SYNC_SERVER_ID: Final = "SyncServer"


class Side(enum.StrEnum):
    """The four sides of a turntable."""

    NORTH = "NORTH"
    EAST = "EAST"
    SOUTH = "SOUTH"
    WEST = "WEST"


def client_capability_id(side: Side) -> str:
    """Id of a turntable's required sync capability at ``side`` (it drives handovers there)."""
    return f"{side.value}_CLIENT"


def server_capability_id(side: Side) -> str:
    """Id of a turntable's provided sync capability at ``side`` (another turntable drives it)."""
    return f"{side.value}_SERVER"


class HandoverState(enum.StrEnum):
    """The provider's protocol state, shown in its ``State`` variable."""

    IDLE_EMPTY = "IDLE_EMPTY"
    """Holds no pallet it could hand out; a LOAD may be accepted."""
    IDLE_LOADED = "IDLE_LOADED"
    """Holds a pallet ready to be taken (UNLOAD)."""
    BUSY = "BUSY"
    """Working (drawing, turning, feeding paper): no handover possible right now."""
    READY = "READY"
    """A consumer initiated a handover; waiting for its Start."""
    EXECUTE = "EXECUTE"
    """The pallet is crossing."""
    COMPLETE = "COMPLETE"
    """The handover is done (shown until the machine's own logic moves on)."""


class Direction(enum.StrEnum):
    """What the consumer asks for in Initiate."""

    LOAD = "LOAD"
    """The consumer hands a pallet to the provider."""
    UNLOAD = "UNLOAD"
    """The consumer takes a pallet from the provider."""
    ABORT = "ABORT"
    """The consumer drops its READY handover."""


class ReplyStatus(enum.StrEnum):
    """The ``status`` of a result."""

    READY = "READY"
    COMPLETE = "COMPLETE"
    ABORTED = "ABORTED"
    REFUSED = "REFUSED"


class Reason(enum.StrEnum):
    """Why a provider refused. The first three are ordinary waiting; the rest are faults."""

    EMPTY = "EMPTY"
    """Nothing to unload."""
    FULL = "FULL"
    """Cannot take a pallet now."""
    BUSY = "BUSY"
    """Working, or the way beyond is not free; try again later."""
    NO_ROUTE = "NO_ROUTE"
    """The provider's route does not continue from here: the pallet came the wrong way."""
    WRONG_POSITION = "WRONG_POSITION"
    """The provider does not stand where the consumer is: the wire is wrong."""
    CONFLICT = "CONFLICT"
    """Another consumer is engaged with this provider: two robots in one machine."""
    UNKNOWN_TOKEN = "UNKNOWN_TOKEN"
    """No such READY handover (never initiated, expired or aborted)."""
    BAD_REQUEST = "BAD_REQUEST"
    """An argument does not parse."""
    PHYSICS = "PHYSICS"
    """The pallet is not where the handover says it is."""
    INTERNAL = "INTERNAL"
    """The provider failed (a bug in the simulator)."""


WAITING_REASONS: Final = frozenset({Reason.EMPTY, Reason.FULL, Reason.BUSY})
"""Refusals that mean "not now" rather than "something is wrong"."""


@dataclass(frozen=True, slots=True)
class Leg:
    """One turntable crossing of a route: enter at ``entry``, leave at ``exit``."""

    turntable: str
    entry: Side
    exit: Side


@dataclass(frozen=True, slots=True)
class Pallet:
    """The pallet record that travels with the pallet, encoded as JSON in method arguments."""

    id: str
    plotter: str
    route: tuple[Leg, ...]
    leg: int = 0
    """Index of the next leg to travel."""
    drawn: bool = False

    def next_exit(self, turntable: str, entry: Side) -> Side | None:
        """Where ``turntable`` must send this pallet that arrived at ``entry`` (None: nowhere)."""
        if self.leg >= len(self.route):
            return None
        leg = self.route[self.leg]
        if leg.turntable != turntable or leg.entry is not entry:
            return None
        return leg.exit

    def advanced(self) -> Pallet:
        """The record after the current leg is travelled."""
        return replace(self, leg=self.leg + 1)

    def to_json(self) -> dict[str, Any]:
        """The record as a JSON object."""
        return {
            "id": self.id,
            "plotter": self.plotter,
            "route": [[leg.turntable, leg.entry.value, leg.exit.value] for leg in self.route],
            "leg": self.leg,
            "drawn": self.drawn,
        }

    @classmethod
    def from_json(cls, data: Any) -> Pallet:
        """A record from its JSON object; ValueError when it is not one."""
        try:
            route = tuple(
                Leg(str(t), Side(entry), Side(exit_)) for t, entry, exit_ in data["route"]
            )
            return cls(
                id=_text(data["id"]),
                plotter=_text(data["plotter"]),
                route=route,
                leg=int(data.get("leg", 0)),
                drawn=bool(data.get("drawn", False)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"not a pallet record: {exc}") from None

    def encode(self) -> str:
        """The record as a JSON String argument."""
        return json.dumps(self.to_json(), separators=(",", ":"))

    @classmethod
    def decode(cls, text: str) -> Pallet:
        """A record from a JSON String argument; ValueError when it is not one."""
        try:
            return cls.from_json(json.loads(text))
        except json.JSONDecodeError as exc:
            raise ValueError(f"pallet is not JSON: {exc}") from None


@dataclass(frozen=True, slots=True)
class Reply:
    """The String result of Initiate and Start, as JSON."""

    status: ReplyStatus
    token: str = ""
    pallet: Pallet | None = None
    reason: Reason | None = None
    message: str = ""

    @classmethod
    def refused(cls, reason: Reason, message: str) -> Reply:
        """A refusal."""
        return cls(ReplyStatus.REFUSED, reason=reason, message=message)

    @property
    def waiting(self) -> bool:
        """Whether this is a refusal that only means "not now"."""
        return self.status is ReplyStatus.REFUSED and self.reason in WAITING_REASONS

    def encode(self) -> str:
        """The result as a JSON String."""
        data: dict[str, Any] = {"status": self.status.value}
        if self.token:
            data["token"] = self.token
        if self.pallet is not None:
            data["pallet"] = self.pallet.to_json()
        if self.reason is not None:
            data["reason"] = self.reason.value
        if self.message:
            data["message"] = self.message
        return json.dumps(data, separators=(",", ":"))

    @classmethod
    def decode(cls, text: str) -> Reply:
        """A result from its JSON String; ValueError when it is not one."""
        try:
            data = json.loads(text)
            pallet = data.get("pallet")
            reason = data.get("reason")
            return cls(
                status=ReplyStatus(data["status"]),
                token=str(data.get("token", "")),
                pallet=Pallet.from_json(pallet) if pallet is not None else None,
                reason=Reason(reason) if reason is not None else None,
                message=str(data.get("message", "")),
            )
        except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ValueError(f"not a handover result: {exc}") from None


def _text(value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ValueError(f"expected a non-empty string, got {value!r}")
    return value


def machine_of(position: str) -> str:
    """The machine part of a physical position: ``turntable1/NORTH`` -> ``turntable1``."""
    return position.split("/", 1)[0]
