"""The compact status of a running cell, as data and as the lines ``wired sim`` prints. Pure."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class SideView:
    """One turntable side: what it is wired to and what it is doing."""

    side: str
    wire: str
    """``machine.CapabilityId`` of the wire's remote end (empty: unwired)."""
    status: str


@dataclass(frozen=True, slots=True)
class MachineView:
    """One machine."""

    id: str
    kind: str
    running: bool
    state: str
    sides: tuple[SideView, ...] = ()


@dataclass(frozen=True, slots=True)
class CellView:
    """The whole cell at one moment."""

    name: str
    machines: tuple[MachineView, ...]
    started: int
    in_flight: int
    finished: int
    finished_per_plotter: dict[str, int]
    rejected: int
    conflicts: int
    incidents: tuple[str, ...]
    """The latest incidents, one line each."""


def render(view: CellView, *, elapsed: float | None = None) -> str:
    """The status block: one summary line, one line per machine and per turntable side."""
    per_plotter = " ".join(f"{p}={n}" for p, n in view.finished_per_plotter.items())
    clock = f"[{elapsed:6.1f}s] " if elapsed is not None else ""
    lines = [
        f"{clock}{view.name}: started {view.started}, in flight {view.in_flight}, "
        f"finished {view.finished} ({per_plotter}), rejected {view.rejected}, "
        f"conflicts {view.conflicts}"
    ]
    width = max((len(m.id) for m in view.machines), default=0)
    for machine in view.machines:
        state = machine.state if machine.running else "STOPPED"
        lines.append(f"  {machine.id:<{width}}  {state}")
        for side in machine.sides:
            wire = side.wire or "-"
            lines.append(f"  {'':<{width}}    {side.side:<5} -> {wire:<24} {side.status}")
    lines.extend(f"  ! {incident}" for incident in view.incidents)
    return "\n".join(lines)
