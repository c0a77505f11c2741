"""The import direction of docs/architecture.md: core <- storage <- services <- {server, web}.

Read from the source (every import statement, at any depth), so a lazy import inside a function
counts too. web never imports server; services has no FastAPI and no viser; storage only core.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

ALLOWED = {
    "core": {"core"},
    "storage": {"core", "storage"},
    "services": {"core", "storage", "services"},
    "web": {"core", "storage", "services", "web"},
    "server": {"core", "storage", "services", "server", "web"},
}
FORBIDDEN_THIRD_PARTY = {"services": {"fastapi", "starlette", "viser", "uvicorn"}, "storage": {"fastapi", "viser"}}


def _imports(path: Path) -> set[str]:
    """Top-level names imported by a module: 'nearlimits.<package>' as '<package>', others as is."""
    out = set()
    package = path.relative_to(ROOT).parts[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [package] if node.level else [node.module or ""]
        else:
            continue
        for name in names:
            parts = name.split(".")
            out.add(parts[1] if parts[0] == "nearlimits" and len(parts) > 1 else parts[0])
    return out


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_imports_go_one_way(package):
    packages = set(ALLOWED)
    for path in sorted((ROOT / package).rglob("*.py")):
        used = _imports(path)
        wrong = (used & packages) - ALLOWED[package]
        assert not wrong, f"{path.relative_to(ROOT)} imports {sorted(wrong)}"
        banned = used & FORBIDDEN_THIRD_PARTY.get(package, set())
        assert not banned, f"{path.relative_to(ROOT)} imports {sorted(banned)}"
