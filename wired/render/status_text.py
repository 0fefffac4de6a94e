"""A daemon's status document as a few readable lines, like ``kubectl get`` and ``systemctl``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def status_text(document: Mapping[str, Any]) -> str:
    """The conditions, the servers (up or down), and each wire with the provider the spec
    names, the ones it uses now and its condition."""
    name = document.get("metadata", {}).get("name")
    lines = [f"{name}: generation {document.get('observedGeneration')}"]
    for condition in document.get("conditions", []):
        head = f"  {condition['type']}: {condition['status']} ({condition['reason']})"
        lines.append(f"{head} {condition['message']}")
    if document.get("specError"):
        lines.append(f"  spec rejected (the last good spec is in force): {document['specError']}")
    leadership = document.get("leadership")
    if leadership:
        lines.append(f"  {_leadership(leadership)}")
    servers = document.get("servers", {})
    if servers:
        lines += ["", "Servers:"]
        width = max(len(n) for n in servers)
        for server, info in sorted(servers.items()):
            state = "up" if info.get("up") else "DOWN"
            why = f"  ({info['error']})" if info.get("error") else ""
            lines.append(f"  {server:<{width}}  {state:<4}  {info.get('endpoint', '')}{why}")
    wires = document.get("wires", [])
    if wires:
        lines += ["", "Wires (required -> provider the spec names; what it uses if different):"]
        left = max(len(w["required"]) for w in wires)
        right = max(len(str(w.get("provider") or "-")) for w in wires)
        for wire in wires:
            wired = next(c for c in wire["conditions"] if c["type"] == "Wired")
            provider = wire.get("provider") or "-"
            mark = "ok" if wired["status"] == "True" else wired["reason"]
            line = f"  {wire['required']:<{left}} -> {provider:<{right}}  {mark}"
            uses = wire.get("uses", [])
            if wired["status"] != "True":
                line += f"  {wired['message']}"
                if uses != [provider]:
                    line += f" (uses: {', '.join(uses) if uses else 'nothing'})"
            lines.append(line)
    if document.get("lastError"):
        lines += ["", f"Last error ({document.get('lastErrorTime')}): {document['lastError']}"]
    return "\n".join(lines)


def _leadership(leadership: Mapping[str, Any]) -> str:
    """One line: who leads, who stands by, and which one this daemon is."""
    standby = ", ".join(leadership.get("standby", [])) or "none"
    member = leadership.get("member")
    if not leadership.get("coordinationUp"):
        return f"Members: etcd does not answer {member}: no member calls"
    leader = leadership.get("leader") or "none"
    return f"Members: {leader} leads, standby {standby} (this daemon: {member})"


def no_daemon(url: str, reason: str) -> str:
    """The one line said when no daemon answers at ``url``."""
    return (
        f"no wired daemon answers at {url} ({reason}): is `wired run` (or the wired service)"
        " running, and is --url its --host and --port?"
    )
