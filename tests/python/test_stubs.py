"""The shipped type stubs (python/servoloop/_core/*.pyi) name everything the extension binds."""

from __future__ import annotations

import ast
import types
from pathlib import Path

from servoloop import _core

STUBS = Path(__file__).resolve().parents[2] / "python" / "servoloop" / "_core"


def stub_names(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
        elif isinstance(node, ast.ImportFrom):
            names.update(a.asname or a.name for a in node.names)
    return names


def public(module: types.ModuleType) -> set[str]:
    return {n for n in dir(module) if not n.startswith("_") and not isinstance(getattr(module, n), types.ModuleType)}


def test_every_bound_name_has_a_stub():
    assert (STUBS.parent / "py.typed").exists()
    missing = public(_core) - stub_names(STUBS / "__init__.pyi")
    for sub in ("lti", "trajectory", "dynamics"):
        missing |= {f"{sub}.{n}" for n in public(getattr(_core, sub)) - stub_names(STUBS / f"{sub}.pyi")}
    assert not missing, f"regenerate with tools/gen_stubs.sh; missing: {sorted(missing)}"
