"""The architecture's import rules, read from the source: what each layer may import at all.

import-linter (``make layers``) checks the order of wired's own layers; this test adds what
it cannot: allow-lists that include third-party packages (the pure core imports no
asyncua and no asyncio; the SDK and the simulator never reach into the daemon).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "wired"
STDLIB = frozenset(sys.stdlib_module_names)

# package -> (allowed top-level third-party packages, allowed wired subpackages)
RULES: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "contract": (frozenset(), frozenset()),
    # cryptography comes with asyncua; the SDK uses it for the test PKI and certificates.
    "actor": (
        frozenset({"asyncua", "cryptography"}),
        frozenset({"contract", "actor", "durable", "session_close"}),
    ),
    "sim": (
        frozenset({"asyncua", "ruamel", "pydantic"}),
        frozenset({"contract", "actor", "sim"}),
    ),
    "model": (frozenset({"pydantic"}), frozenset({"contract", "model"})),
    "durable": (frozenset(), frozenset()),
    "session_close": (frozenset({"asyncua"}), frozenset()),
}
IMPURE_STDLIB = {"model": frozenset({"asyncio", "socket", "time", "threading"})}


def imports_of(path: Path) -> set[str]:
    """Every module name imported by the file at ``path`` (absolute imports only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def modules(package: str) -> list[Path]:
    """The Python files of ``wired/<package>`` (or ``wired/<package>.py``)."""
    single = ROOT / f"{package}.py"
    if single.exists():
        return [single]
    return sorted((ROOT / package).rglob("*.py"))


def violations(package: str) -> list[str]:
    """Imports in ``package`` that its rule does not allow, as 'file: module' lines."""
    third_party, wired_parts = RULES[package]
    forbidden_stdlib = IMPURE_STDLIB.get(package, frozenset())
    found = []
    for path in modules(package):
        for name in sorted(imports_of(path)):
            top = name.split(".")[0]
            if top == "wired":
                part = name.split(".")[1] if "." in name else ""
                allowed = part in wired_parts
            elif top in STDLIB or top == "__future__":
                allowed = top not in forbidden_stdlib
            else:
                allowed = top in third_party
            if not allowed:
                found.append(f"{path.relative_to(ROOT.parent)}: {name}")
    return found


@pytest.mark.parametrize("package", sorted(RULES))
def test_package_imports_only_what_its_layer_allows(package: str) -> None:
    """Each governed package imports only the stdlib, its allowed libraries and wired layers."""
    assert violations(package) == []


def test_rule_detects_a_forbidden_import(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The checker itself flags an SDK module that imports the daemon's client package."""
    fake_root = tmp_path / "wired"
    (fake_root / "actor").mkdir(parents=True)
    (fake_root / "actor" / "bad.py").write_text("from wired.opcua import session\nimport yaml\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", fake_root)
    assert violations("actor") == ["wired/actor/bad.py: wired.opcua", "wired/actor/bad.py: yaml"]
