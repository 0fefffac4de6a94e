"""The cell as a readable tree: server > actor > capability, with wires and findings.

Each server is named (``Server.name``: the spec's, else the one ``wired export`` makes,
else host:port) before its endpoint. Each capability line says required or provided, its
type and role; under it come its wires (known from either end), each naming its far end
``server/CapabilityId`` and which end lists it, and its findings. A far end that was not
found also gets its endpoint and NodeId, on a line of its own. Before the summary line,
when given, each required capability that lists no wire with the providers it could use,
best first (one per line, named ``server/CapabilityId`` as a spec names them).

Rules it keeps: a line is at most ``WIDTH`` characters, folded at spaces (only a single
longer word, such as a long endpoint, goes over); the summary line counts what the
servers' lines count (actors, and capabilities without the Wiring one, which shows as
``[wiring: ...]`` on its actor). Colour (ANSI) is for terminals only: the caller decides,
so that pipes and files get plain text.
"""

from __future__ import annotations

import re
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
from wired.render.names import LISTED_BY, server_labels

WIDTH = 100
"""Characters per line at most, unless one word is longer."""
_ANSI = re.compile(r"\033\[[0-9;]*m")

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


def _width(text: str) -> int:
    return len(_ANSI.sub("", text))


def _fold(prefix: str, body: str, rest: str) -> list[str]:
    """``prefix + body`` as lines of at most ``WIDTH``, folded at spaces, continued at ``rest``."""
    lines: list[str] = []
    line, empty = prefix, True
    for word in body.split(" "):
        if empty:
            line += word
            empty = not word
        elif word and _width(f"{line} {word}") > WIDTH:
            lines.append(line.rstrip())
            line = rest + word
        else:
            line = f"{line} {word}"
    lines.append(line.rstrip())
    return lines


def _join(prefix: str, pieces: Sequence[str], rest: str) -> list[str]:
    """``pieces`` two spaces apart, lines of at most ``WIDTH``; one that does not fit: ``rest``."""
    lines: list[str] = []
    line = prefix + pieces[0]
    for piece in pieces[1:]:
        if _width(f"{line}  {piece}") > WIDTH:
            lines.append(line)
            line = rest + piece
        else:
            line = f"{line}  {piece}"
    lines.append(line)
    return lines


def _shown(actor: Actor) -> int:
    """The capabilities the tree lists for ``actor``: all but the Wiring one."""
    return sum(1 for c in actor.capabilities if c.type != WIRING_TYPE_URI)


class _Tree:
    def __init__(self, cell: Cell, colour: bool, compatible: Sequence[CompatibleProviders]) -> None:
        self.cell = cell
        self.paint = _Painter(colour)
        self.compatible = compatible
        self.names = server_labels(cell)
        self.lines: list[str] = []

    def add(self, prefix: str, body: str, rest: str | None = None) -> None:
        self.lines += _fold(prefix, body, prefix if rest is None else rest)

    def finding(self, finding: Finding, prefix: str) -> None:
        mark = self.paint(f"! {finding.kind.value}", "yellow")
        self.add(prefix, f"{mark}: {finding.message}", prefix + "  ")

    def wire(self, wire: Wire, capability: Capability, server: Server, prefix: str) -> None:
        here = (normalise_endpoint(server.endpoint), normalise_node_id(capability.node_id))
        if (wire.consumer.endpoint, wire.consumer.node_id) == here:
            arrow, other = "->", wire.provider
        else:
            arrow, other = "<-", wire.consumer
        name = self.names.get(other.endpoint)
        head = f"{arrow} {name}/{other.capability_id}" if name else f"{arrow} {other.capability_id}"
        if not other.discovered:
            head += self.paint(" (not found)", "red")
        pieces = [head, self.paint(LISTED_BY[wire.reported_by], "dim")]
        if wire.findings:
            pieces.append(self.paint("! " + ", ".join(k.value for k in wire.findings), "yellow"))
        self.lines += _join(prefix, pieces, prefix + "   ")
        if not other.discovered:  # no name says where it is: the address it was named by
            where = [f"at {other.endpoint}", f"node {other.node_id}"]
            self.lines += _join(prefix + "   ", where, prefix + "   ")

    def capability(self, capability: Capability, server: Server, prefix: str) -> None:
        side = (
            self.paint("provided", "green")
            if capability.provided
            else self.paint("required", "red")
        )
        pieces = [f"{capability.id}  {side}", capability.type]
        if capability.role:
            pieces.append(f"role {capability.role}")
        if capability.max_wirings is not None:
            pieces.append(f"max {capability.max_wirings}")
        if capability.dialect.value != "native":
            pieces.append(f"({capability.dialect.value})")
        child = prefix.replace("├─ ", "│  ").replace("└─ ", "   ")
        self.lines += _join(prefix, pieces, child + "     ")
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
        inner = prefix + ("   " if last else "│  ")
        text = self.paint(actor.display_name, "bold") + f"  {actor.browse_path}"
        if actor.wiring is not None and actor.wiring.methods:
            text += f"  [wiring: {', '.join(actor.wiring.methods)}]"
        self.add(prefix + branch, text, inner + "   ")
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

    def title(self, server: Server) -> str:
        """The server's name (bold) and endpoint; the endpoint alone when it has no name."""
        if server.name is None:
            return self.paint(server.endpoint, "bold")
        return f"{self.paint(server.name, 'bold')}  {server.endpoint}"

    def server(self, server: Server) -> None:
        if not server.reachable:
            status = self.paint(f"UNREACHABLE: {server.error}", "red")
            self.add("", f"{self.title(server)}  {status}", "   ")
            for finding in self.cell.findings:
                if finding.server == server.endpoint:
                    self.finding(finding, "   ")
            return
        actors = list(server.all_actors())
        count = sum(_shown(a) for a in actors)
        summary = f"{_plural(len(actors), 'actor')}, {_plural(count, 'capability', 'capabilities')}"
        self.add("", f"{self.title(server)}  ({summary})", "   ")
        shown = {a.browse_path for a in actors} | {
            c.browse_path for a in actors for c in a.capabilities
        }
        for finding in self.cell.findings:
            if finding.server == server.endpoint and finding.browse_path not in shown:
                where = f" at {finding.browse_path}" if finding.browse_path else ""
                mark = self.paint(f"! {finding.kind.value}{where}", "yellow")
                self.add("   ", f"{mark}: {finding.message}", "     ")
        for number, actor in enumerate(server.actors):
            self.actor(actor, server, "", number == len(server.actors) - 1)

    def render(self) -> str:
        for server in self.cell.servers:
            self.server(server)
        for finding in _unplaced(self.cell):
            self.finding(finding, "")
        self.advice()
        s = self.cell.summary
        actors = [a for server in self.cell.servers for a in server.all_actors()]
        capabilities = sum(_shown(a) for a in actors)
        self.add(
            "",
            f"{_plural(s.servers, 'server')} ({s.reachable} reachable),"
            f" {_plural(len(actors), 'actor')},"
            f" {_plural(capabilities, 'capability', 'capabilities')},"
            f" {_plural(s.wires, 'wire')}, {_plural(s.findings, 'finding')}",
        )
        return "\n".join(self.lines) + "\n"

    def advice(self) -> None:
        if not self.compatible:
            return
        heading = "Unwired required capabilities and providers they could use (best first):"
        self.lines.append(self.paint(heading, "bold"))
        for entry in self.compatible:
            self.add("  ", f"{entry.capability} @ {entry.endpoint}", "      ")
            if not entry.providers:
                self.lines.append("    " + self.paint("no compatible provider has room", "dim"))
            for choice in entry.providers:
                room = self.paint(_room(choice), "green")
                self.add("    ", f"? {choice.capability} @ {choice.endpoint}  {room}", "        ")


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
