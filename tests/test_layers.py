"""The subpackages import one way: each imports only the layers above it (no circles)."""

from __future__ import annotations

import ast
from pathlib import Path

import arm5_pin

ROOT = Path(arm5_pin.__file__).resolve().parent

#: The data path, top to bottom; a package may import only packages of a lower rank.
RANK = {
    "description": 0,
    "kinematics": 1,
    "dynamics": 1.5,  # between the kinematics and the planners that check torque
    "ik": 2,
    "trajectory": 2,
    "calibration": 2,
    "motion": 3,
    "collision": 3,
    "planning": 4,
    "viz": 5,
    "hardware": 5,
    "hands_on": 5.5,  # the loops a person drives: above the board's API, beside the panel
    "panel": 6,
    "paper": 6,
    "cli": 7,
}


def _imports() -> dict[str, set[str]]:
    """Subpackage -> the other subpackages its modules import (relative imports)."""
    edges: dict[str, set[str]] = {}
    for f in ROOT.rglob("*.py"):
        rel = f.relative_to(ROOT)
        if len(rel.parts) < 2 or "firmware" in rel.parts:
            continue  # top-level modules (exceptions, _validate, _numba, __init__, __main__)
        pkg = rel.parts[0]
        for node in ast.walk(ast.parse(f.read_text())):
            if not (isinstance(node, ast.ImportFrom) and node.level):
                continue
            here = list(rel.parts[:-1])
            base = here[: len(here) - (node.level - 1)]
            target = [*base, *(node.module.split(".") if node.module else [])]
            if target and target[0] in RANK and target[0] != pkg:
                edges.setdefault(pkg, set()).add(target[0])
    return edges


def test_every_subpackage_has_a_rank() -> None:
    folders = {p.name for p in ROOT.iterdir() if (p / "__init__.py").exists()}
    assert folders == set(RANK)


def test_imports_run_one_way() -> None:
    edges = _imports()
    assert edges, "no imports found: the walk is broken"
    upward = sorted((a, b) for a, targets in edges.items() for b in targets if RANK[b] >= RANK[a])
    assert not upward, f"imports against the data path: {upward}"
