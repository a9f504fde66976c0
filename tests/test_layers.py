"""The layout tells the story: core <- sources <- estimation <- kinematics <- sinks <- pipeline <- app <- cli.

A module imports only from its own layer or a lower one (docs/architecture.md); imports inside
functions count too. The top-level facade ``armtrack.myo`` sits with the sources it re-exports.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "armtrack"
RANK = {
    "core": 0,
    "sources": 1,
    "myo": 1,
    "estimation": 2,
    "kinematics": 3,
    "sinks": 4,
    "pipeline": 5,
    "app": 6,
    "cli": 7,
}


def _layer(path: Path) -> str | None:
    rel = path.relative_to(SRC)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem if rel.stem in RANK else None


def _imported_layers(tree: ast.AST, path: Path) -> list[tuple[int, str]]:
    """``(line, layer)`` of every armtrack import: absolute, ``from armtrack import X`` and relative."""
    package = ["armtrack", *path.relative_to(SRC).parent.parts]
    out = []
    for node in ast.walk(tree):
        modules: list[list[str]] = []
        if isinstance(node, ast.Import):
            modules = [a.name.split(".") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module.split(".") if node.module else []
            if node.level:  # relative: resolved against this module's package
                base = package[: len(package) - (node.level - 1)] + base
            # "from armtrack import kinematics" names the layer in the imported names
            # (a name that is no layer, such as __version__, comes from the root package: see below)
            if base == ["armtrack"]:
                modules = [[*base, a.name] for a in node.names if a.name in RANK]
            else:
                modules = [base]
        for parts in modules:
            if parts and parts[0] == "armtrack" and len(parts) > 1:
                out.append((node.lineno, parts[1]))
    return out


MODULES = sorted(p for p in SRC.rglob("*.py") if _layer(p) is not None)


def test_every_layer_is_covered():
    assert {_layer(p) for p in MODULES} == set(RANK)


def test_every_module_belongs_to_a_layer():
    """A new top-level module or package must be given its place in :data:`RANK` (and in the docs)."""
    stray = [p for p in SRC.rglob("*.py") if _layer(p) is None and p != SRC / "__init__.py"]
    assert not stray, f"not in a layer: {[str(p.relative_to(SRC)) for p in stray]}"


def test_the_root_package_imports_no_layer():
    """``from armtrack import __version__`` is safe from any layer because the root imports nothing."""
    root = SRC / "__init__.py"
    assert _imported_layers(ast.parse(root.read_text()), root) == []


def test_relative_and_package_imports_are_seen():
    src = "from ..pipeline import process\nfrom armtrack import cli\nfrom . import quat\n"
    found = _imported_layers(ast.parse(src), SRC / "core" / "quat.py")
    assert [layer for _, layer in found] == ["pipeline", "cli", "core"]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_a_lower_layer_never_imports_a_higher_one(path: Path):
    own = _layer(path)
    assert own is not None
    for line, target in _imported_layers(ast.parse(path.read_text(), filename=str(path)), path):
        assert target in RANK, f"{path.relative_to(SRC)}:{line} imports armtrack.{target}: not a known layer"
        assert RANK[target] <= RANK[own], (
            f"{path.relative_to(SRC)}:{line}: layer {own!r} imports the higher layer {target!r}"
        )
