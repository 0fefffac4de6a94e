"""Reading the files under deploy/ that more than one test module looks at."""

from __future__ import annotations

from typing import Any

from ruamel.yaml import YAML

from tests.deploy.live import DEPLOY

CONTAINERFILE = DEPLOY / "container" / "Containerfile"
RULES = DEPLOY / "prometheus" / "rules" / "wired.rules.yml"


def instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) of the Containerfile, continuation lines joined."""
    joined: list[str] = []
    pending = ""
    for raw in CONTAINERFILE.read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        joined.append(pending + line)
        pending = ""
    assert not pending, "a continuation line at the end of the file"
    result = []
    for line in joined:
        word, _, rest = line.partition(" ")
        result.append((word.upper(), rest.strip()))
    return result


def only(name: str) -> str:
    """The arguments of the one ``name`` instruction of the final stage."""
    final = instructions()
    last_from = max(i for i, (word, _) in enumerate(final) if word == "FROM")
    found = [rest for word, rest in final[last_from:] if word == name]
    assert len(found) == 1, f"{name}: {found}"
    return found[0]


def rules() -> list[dict[str, Any]]:
    """Every alerting rule of wired.rules.yml."""
    document = YAML(typ="safe").load(RULES.read_text())
    return [rule for group in document["groups"] for rule in group["rules"] if "alert" in rule]
