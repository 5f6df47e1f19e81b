"""The layers import only downward: cadgen_base < parts_catalog < solver < cadgen (read off the source)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ORDER = ("cadgen_base", "parts_catalog", "solver", "cadgen")


def _imports(path: Path) -> set[str]:
    """Top-level package names a module imports (at any depth of the module: lazy imports count too)."""
    tree = ast.parse(path.read_text(), str(path))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def _upward(package: str) -> list[tuple[str, str]]:
    above = set(ORDER[ORDER.index(package) + 1:])
    return [(str(p.relative_to(ROOT)), m) for p in sorted((ROOT / package).rglob("*.py"))
            for m in sorted(_imports(p) & above)]


@pytest.mark.parametrize("package", ORDER)
def test_nothing_imports_upward(package):
    assert _upward(package) == []


def test_the_check_sees_an_upward_import(tmp_path, monkeypatch):
    """A planted ``from solver...`` inside a function of the catalogue is caught."""
    pkg = tmp_path / "parts_catalog"
    pkg.mkdir()
    (pkg / "x.py").write_text("def f():\n    from solver.layout import solve_layout\n    return solve_layout\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert _upward("parts_catalog") == [("parts_catalog/x.py", "solver")]
