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


def _imported_layers(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        for name in names:
            parts = name.split(".")
            if parts[0] == "armtrack" and len(parts) > 1:
                out.append((node.lineno, parts[1]))
    return out


MODULES = sorted(p for p in SRC.rglob("*.py") if _layer(p) is not None)


def test_every_layer_is_covered():
    assert {_layer(p) for p in MODULES} == set(RANK)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_a_lower_layer_never_imports_a_higher_one(path: Path):
    own = _layer(path)
    assert own is not None
    for line, target in _imported_layers(ast.parse(path.read_text(), filename=str(path))):
        assert target in RANK, f"{path.relative_to(SRC)}:{line} imports armtrack.{target}: not a known layer"
        assert RANK[target] <= RANK[own], (
            f"{path.relative_to(SRC)}:{line}: layer {own!r} imports the higher layer {target!r}"
        )
