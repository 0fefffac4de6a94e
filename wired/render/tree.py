"""The cell as a readable tree: server > actor > capability, with wires and findings.

Each capability line says required or provided, its type and role; under it come its
wires (known from either end) and its findings. Before the summary line, when given, each
required capability that lists no wire with the providers it could use, best first (one
per line, named ``server/CapabilityId`` as a spec names them). Colour (ANSI) is for
terminals only: the caller decides, so that pipes and files get plain text.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from wired.contract import WIRING_TYPE_URI
from wired.model.addressing import normalise_endpoint, normalise_node_id
from wired.model.cell import (
    Actor,
    Capability,
    Cell,
    CompatibleProviders,
    Finding,
    ProviderChoice,
    Server,
    Wire,
)

_RESET = "\033[0m"
_STYLES = {
    "red": "\033[31m",
    "green": "\033[32m",
    "yellow": "\033[33m",
    "bold": "\033[1m",
    "dim": "\033[2m",
}


class _Painter:
    def __init__(self, colour: bool) -> None:
        self.colour = colour

    def __call__(self, text: str, style: str) -> str:
        if not self.colour:
            return text
        return f"{_STYLES[style]}{text}{_RESET}"


def _plural(count: int, word: str, words: str = "") -> str:
    return f"{count} {word if count == 1 else (words or word + 's')}"


class _Tree:
    def __init__(self, cell: Cell, colour: bool, compatible: Sequence[CompatibleProviders]) -> None:
        self.cell = cell
        self.paint = _Painter(colour)
        self.compatible = compatible
        self.lines: list[str] = []

    def finding(self, finding: Finding, prefix: str) -> None:
        mark = self.paint(f"! {finding.kind.value}", "yellow")
        self.lines.append(f"{prefix}{mark}: {finding.message}")

    def wire(self, wire: Wire, capability: Capability, server: Server, prefix: str) -> None:
        here = (normalise_endpoint(server.endpoint), normalise_node_id(capability.node_id))
        if (wire.consumer.endpoint, wire.consumer.node_id) == here:
            arrow, other = "->", wire.provider
        else:
            arrow, other = "<-", wire.consumer
        where = "" if other.endpoint == here[0] else f" @ {other.endpoint}"
        unknown = "" if other.discovered else self.paint(" (not found)", "red")
        text = f"{arrow} {other.capability_id}{where} [{other.node_id}]{unknown}"
        text += self.paint(f"  reported by {wire.reported_by.value}", "dim")
        if wire.findings:
            text += " " + self.paint("! " + ", ".join(k.value for k in wire.findings), "yellow")
        self.lines.append(prefix + text)

    def capability(self, capability: Capability, server: Server, prefix: str) -> None:
        side = (
            self.paint("provided", "green")
            if capability.provided
            else self.paint("required", "red")
        )
        text = f"{capability.id}  {side}  {capability.type}"
        if capability.role:
            text += f"  role {capability.role}"
        if capability.max_wirings is not None:
            text += f"  max {capability.max_wirings}"
        if capability.dialect.value != "native":
            text += f"  ({capability.dialect.value})"
        self.lines.append(prefix + text)
        child = prefix.replace("├─ ", "│  ").replace("└─ ", "   ")
        here = (normalise_endpoint(server.endpoint), normalise_node_id(capability.node_id))
        for wire in self.cell.wires:
            ends = {
                (wire.consumer.endpoint, wire.consumer.node_id),
                (wire.provider.endpoint, wire.provider.node_id),
            }
            if here in ends:
                self.wire(wire, capability, server, child + "   ")
        for finding in self.cell.findings_at(server.endpoint, capability.browse_path):
            self.finding(finding, child + "   ")

    def actor(self, actor: Actor, server: Server, prefix: str, last: bool) -> None:
        branch = "└─ " if last else "├─ "
        text = self.paint(actor.display_name, "bold") + f"  {actor.browse_path}"
        if actor.wiring is not None and actor.wiring.methods:
            text += f"  [wiring: {', '.join(actor.wiring.methods)}]"
        self.lines.append(prefix + branch + text)
        inner = prefix + ("   " if last else "│  ")
        for finding in self.cell.findings_at(server.endpoint, actor.browse_path):
            self.finding(finding, inner)
        items: list[Capability | Actor] = [
            c for c in actor.capabilities if c.type != WIRING_TYPE_URI
        ]
        items += list(actor.children)
        for number, item in enumerate(items):
            is_last = number == len(items) - 1
            if isinstance(item, Actor):
                self.actor(item, server, inner, is_last)
            else:
                self.capability(item, server, inner + ("└─ " if is_last else "├─ "))

    def server(self, server: Server) -> None:
        if not server.reachable:
            status = self.paint(f"UNREACHABLE: {server.error}", "red")
            self.lines.append(f"{self.paint(server.endpoint, 'bold')}  {status}")
            for finding in self.cell.findings:
                if finding.server == server.endpoint:
                    self.finding(finding, "   ")
            return
        actors = list(server.all_actors())
        count = sum(1 for a in actors for c in a.capabilities if c.type != WIRING_TYPE_URI)
        summary = f"{_plural(len(actors), 'actor')}, {_plural(count, 'capability', 'capabilities')}"
        self.lines.append(f"{self.paint(server.endpoint, 'bold')}  ({summary})")
        shown = {a.browse_path for a in actors} | {
            c.browse_path for a in actors for c in a.capabilities
        }
        for finding in self.cell.findings:
            if finding.server == server.endpoint and finding.browse_path not in shown:
                where = f" at {finding.browse_path}" if finding.browse_path else ""
                self.lines.append(
                    "   "
                    + self.paint(f"! {finding.kind.value}{where}", "yellow")
                    + f": {finding.message}"
                )
        for number, actor in enumerate(server.actors):
            self.actor(actor, server, "", number == len(server.actors) - 1)

    def render(self) -> str:
        for server in self.cell.servers:
            self.server(server)
        for finding in _unplaced(self.cell):
            self.finding(finding, "")
        self.advice()
        s = self.cell.summary
        self.lines.append(
            f"{_plural(s.servers, 'server')} ({s.reachable} reachable),"
            f" {_plural(s.actors, 'actor')},"
            f" {_plural(s.capabilities, 'capability', 'capabilities')},"
            f" {_plural(s.wires, 'wire')}, {_plural(s.findings, 'finding')}"
        )
        return "\n".join(self.lines) + "\n"

    def advice(self) -> None:
        if not self.compatible:
            return
        heading = "Unwired required capabilities and providers they could use (best first):"
        self.lines.append(self.paint(heading, "bold"))
        for entry in self.compatible:
            self.lines.append(f"  {entry.capability} @ {entry.endpoint}")
            if not entry.providers:
                self.lines.append("    " + self.paint("no compatible provider has room", "dim"))
            for choice in entry.providers:
                room = self.paint(_room(choice), "green")
                self.lines.append(f"    ? {choice.capability} @ {choice.endpoint}  {room}")


def _room(choice: ProviderChoice) -> str:
    room = "unlimited" if choice.free is None else f"{choice.free} free"
    return room if choice.exact else f"{room}, declared compatible: {choice.type}"


def _unplaced(cell: Cell) -> Iterable[Finding]:
    servers = {s.endpoint for s in cell.servers}
    return (f for f in cell.findings if f.server not in servers)


def render_tree(
    cell: Cell, *, colour: bool = False, compatible: Sequence[CompatibleProviders] | None = None
) -> str:
    """The cell as an indented tree for people; ANSI colours when ``colour``.

    ``compatible``: unwired required capabilities and their providers
    (``wired.render.cell_advice``), listed before the summary line; None: the cell's own.
    """
    return _Tree(cell, colour, cell.compatible if compatible is None else compatible).render()
