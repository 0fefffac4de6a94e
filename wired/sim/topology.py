"""The topology file of a simulated cell: machines, physical layout, routing, timing (YAML).

The file is YAML 1.2, read with ruamel.yaml into pydantic models that forbid unknown
fields. Every error names the field at fault (``layout.turntable1.EAST``) and, when the
text came from a file, its line. ``docs/simulator.md`` describes the format.
"""

from __future__ import annotations

import enum
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationError
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from wired.sim.protocol import Leg, Side
from wired.sim.routing import Layout, pallet_route, pallet_routes

DEFAULT_TOPOLOGY_FILE: Final = "topology-factory-in-a-box.yaml"

MachineId = Annotated[str, StringConstraints(pattern=r"^[A-Za-z][A-Za-z0-9_-]{0,62}$")]
"""Letters, digits, ``_`` and ``-``: it appears in positions (``turntable1/NORTH``) and ids."""


class Kind(enum.StrEnum):
    """What a machine is."""

    INPUT_STATION = "input_station"
    PLOTTER = "plotter"
    TURNTABLE = "turntable"
    OUTPUT_STATION = "output_station"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Timing(_Model):
    """How long things take, in seconds. Short defaults, so that tests see production fast."""

    transfer: float = Field(default=0.05, gt=0)
    """A pallet crossing between two machines."""
    rotate: float = Field(default=0.05, ge=0)
    """A turntable turning to another side."""
    plot: float = Field(default=0.2, ge=0)
    """A plotter drawing on one pallet's paper."""
    feed: float = Field(default=0.05, ge=0)
    """The input station putting paper on a pallet."""
    count: float = Field(default=0.02, ge=0)
    """The output station taking the paper off."""
    poll: float = Field(default=0.05, gt=0)
    """How often a free side reads its neighbour."""
    retry: float = Field(default=0.5, gt=0)
    """Pause of a turntable side after a fault."""
    reservation: float = Field(default=2.0, gt=0)
    """How long a READY handover awaits Start."""
    call_timeout: float = Field(default=3.0, gt=0)
    """Bound of one OPC UA call or connect."""


class Machine(_Model):
    """One machine: its own OPC UA server."""

    id: MachineId
    kind: Kind
    port: int | None = Field(default=None, ge=1, le=65535)
    """Used with fixed ports only."""
    sync: Annotated[str, StringConstraints(pattern=r"^[a-z][a-z0-9-]*:[0-9]+$")] = "pallet-sync:1"
    """The variant: the type of its sync capability, ``urn:factory-in-a-box:capability:<sync>``.

    ``pallet-sync:2`` declares itself compatible with ``pallet-sync:1`` (the turntables'
    type); any other type is one the turntables cannot use. Turntables keep ``pallet-sync:1``.
    """


class Routing(_Model):
    """Which plotter each new pallet goes to."""

    policy: Literal["round_robin"] = "round_robin"
    plotters: list[MachineId] | None = Field(
        default=None, description="Round-robin order; all plotters in file order when absent."
    )


class Topology(_Model):
    """A whole cell. ``layout`` is the physical truth: who stands at which turntable side."""

    name: str = "cell"
    host: str = "127.0.0.1"
    timing: Timing = Field(default_factory=Timing)
    machines: list[Machine] = Field(min_length=1)
    layout: dict[MachineId, dict[Side, str]] = Field(default_factory=dict)
    """Turntable id -> side -> neighbour: a machine id, or ``turntableN/SIDE``."""
    routing: Routing = Field(default_factory=Routing)

    def machine(self, machine_id: str) -> Machine:
        """The machine with this id (KeyError if there is none)."""
        for machine in self.machines:
            if machine.id == machine_id:
                return machine
        raise KeyError(machine_id)

    def of_kind(self, kind: Kind) -> list[Machine]:
        """The machines of one kind, in file order."""
        return [machine for machine in self.machines if machine.kind is kind]

    @property
    def plotter_order(self) -> list[str]:
        """The round-robin order of plotters."""
        if self.routing.plotters is not None:
            return list(self.routing.plotters)
        return [machine.id for machine in self.of_kind(Kind.PLOTTER)]


class TopologyError(ValueError):
    """A topology that cannot be used: where (field path, file, line) and why."""

    def __init__(self, problems: Sequence[tuple[str, str]], *, source: str = "") -> None:
        self.problems = tuple(problems)
        self.source = source
        super().__init__(self._text())

    def _text(self) -> str:
        lines = [f"{field}: {message}" if field else message for field, message in self.problems]
        prefix = f"{self.source}: " if self.source else ""
        if len(lines) == 1:
            return prefix + lines[0]
        return f"{prefix}{len(lines)} problems\n" + "\n".join(f"  {line}" for line in lines)


def default_topology_path() -> Path:
    """The default cell: the paper's two turntables with six machines, in ``config/``."""
    return Path(__file__).resolve().parents[2] / "config" / DEFAULT_TOPOLOGY_FILE


def load_topology(path: Path | str) -> Topology:
    """Read and check a topology file; TopologyError naming the field (and line) if bad."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TopologyError([("", f"cannot read: {exc.strerror}")], source=str(path)) from None
    return parse_topology(text, source=str(path))


def parse_topology(text: str, *, source: str = "<topology>") -> Topology:
    """Parse and check topology YAML text."""
    try:
        data = YAML(typ="rt").load(text)
    except YAMLError as exc:
        raise TopologyError([("", f"not valid YAML: {exc}")], source=source) from None
    if not isinstance(data, dict):
        raise TopologyError([("", "the top level must be a mapping")], source=source)
    return topology_from_data(data, source=source)


def topology_from_data(data: Any, *, source: str = "<topology>") -> Topology:
    """Validate already-parsed data (a mapping) into a checked Topology."""
    try:
        topology = Topology.model_validate(data)
    except ValidationError as exc:
        problems = [
            (_dotted(error["loc"]), error["msg"]) for error in exc.errors(include_url=False)
        ]
        raise TopologyError(_located(data, problems), source=source) from None
    problems = list(_consistency(topology))
    if not problems:  # routes only make sense on a consistent layout
        problems = list(_routing_problems(topology))
    if problems:
        raise TopologyError(_located(data, problems), source=source)
    return topology


def _consistency(topology: Topology) -> Iterator[tuple[str, str]]:
    """What is wrong between the parts of a well-formed topology."""
    kinds: dict[str, Kind] = {}
    ports: dict[int, str] = {}
    for index, machine in enumerate(topology.machines):
        if machine.id in kinds:
            yield f"machines[{index}].id", f"{machine.id!r} is used by two machines"
        kinds[machine.id] = machine.kind
        if machine.port is not None:
            if machine.port in ports:
                yield f"machines[{index}].port", f"{machine.port} is also {ports[machine.port]}'s"
            ports[machine.port] = machine.id
        if machine.kind is Kind.TURNTABLE and machine.sync != "pallet-sync:1":
            yield f"machines[{index}].sync", "a turntable's sides are pallet-sync:1"
    placed: dict[str, str] = {}
    for turntable, sides in topology.layout.items():
        if kinds.get(turntable) is not Kind.TURNTABLE:
            yield f"layout.{turntable}", f"{turntable!r} is not a turntable of this topology"
            continue
        for side, neighbour in sides.items():
            where = f"layout.{turntable}.{side.value}"
            yield from _neighbour_problems(topology, kinds, turntable, side, neighbour, where)
            if "/" not in neighbour and neighbour in placed:
                yield where, f"{neighbour} already stands at {placed[neighbour]}"
            placed.setdefault(neighbour, f"{turntable}/{side.value}")
    for index, machine in enumerate(topology.machines):
        if machine.kind is not Kind.TURNTABLE and machine.id not in placed:
            yield f"machines[{index}].id", f"{machine.id} stands at no turntable side in layout"
    order = topology.routing.plotters or []
    for index, plotter in enumerate(order):
        if kinds.get(plotter) is not Kind.PLOTTER:
            yield f"routing.plotters[{index}]", f"{plotter!r} is not a plotter of this topology"
        elif order.index(plotter) != index:
            yield f"routing.plotters[{index}]", f"{plotter} is listed twice"
    if topology.plotter_order:
        for kind in (Kind.INPUT_STATION, Kind.OUTPUT_STATION):
            if not topology.of_kind(kind):
                yield "machines", f"a cell with plotters needs an {kind.value.replace('_', ' ')}"


def pallet_routes_of(topology: Topology) -> dict[tuple[str, str], tuple[Leg, ...]]:
    """The route of every (input station, plotter) pair of a checked topology."""
    return pallet_routes(
        Layout.of(topology.layout),
        [machine.id for machine in topology.of_kind(Kind.INPUT_STATION)],
        topology.plotter_order,
        [machine.id for machine in topology.of_kind(Kind.OUTPUT_STATION)],
    )


def _routing_problems(topology: Topology) -> Iterator[tuple[str, str]]:
    """Each routed plotter that pallets could not reach, or not leave for an output station."""
    layout = Layout.of(topology.layout)
    outputs = [machine.id for machine in topology.of_kind(Kind.OUTPUT_STATION)]
    listed = topology.routing.plotters is not None
    for index, plotter in enumerate(topology.plotter_order):
        field = f"routing.plotters[{index}]" if listed else "layout"
        for source in topology.of_kind(Kind.INPUT_STATION):
            try:
                pallet_route(layout, source.id, plotter, outputs)
            except ValueError as exc:
                yield field, f"{plotter} from {source.id}: {exc}"


def _neighbour_problems(
    topology: Topology,
    kinds: dict[str, Kind],
    turntable: str,
    side: Side,
    neighbour: str,
    where: str,
) -> Iterator[tuple[str, str]]:
    if "/" not in neighbour:
        if neighbour not in kinds:
            yield where, f"{neighbour!r} is not a machine of this topology"
        elif kinds[neighbour] is Kind.TURNTABLE:
            yield where, f"a turntable neighbour is written {neighbour}/SIDE"
        return
    other, _, other_side_text = neighbour.partition("/")
    if kinds.get(other) is not Kind.TURNTABLE:
        yield where, f"{other!r} is not a turntable of this topology"
        return
    if other_side_text not in Side.__members__:
        yield where, f"{other_side_text!r} is not a side (NORTH, EAST, SOUTH, WEST)"
        return
    if other == turntable:
        yield where, "a turntable cannot face itself"
        return
    back = topology.layout.get(other, {}).get(Side(other_side_text))
    if back != f"{turntable}/{side.value}":
        yield where, f"{neighbour} must face {turntable}/{side.value} back (it faces {back})"


def _dotted(loc: Sequence[Any]) -> str:
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        elif part == "[key]":
            continue
        else:
            text += f".{part}" if text else str(part)
    return text


def _located(data: Any, problems: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    """Add ``(line N)`` to each problem whose field can be found in the parsed YAML."""
    located = []
    for field, message in problems:
        line = _line(data, field)
        located.append((f"{field} (line {line})" if line else field, message))
    return located


def _line(data: Any, field: str) -> int | None:
    """The 1-based line of ``field`` in ruamel round-trip data, if it carries positions."""
    node, line = data, None
    for part in _parts(field):
        try:
            lc = node.lc
            position = lc.item(part) if isinstance(part, int) else lc.key(part)
            node = node[part]
        except (AttributeError, KeyError, IndexError, TypeError):
            break
        line = position[0] + 1
    return line


def _parts(field: str) -> Iterator[str | int]:
    for chunk in field.replace("[", ".[").split("."):
        if chunk.startswith("[") and chunk.endswith("]"):
            yield int(chunk[1:-1])
        elif chunk:
            yield chunk
