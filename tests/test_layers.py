"""The layering rule of docs/ARCHITECTURE.md, checked on every import of trocar/ — those inside
functions included — and no cycle between its parts."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

LAYERS = [
    ["errors", "validate", "run_schema"],
    ["robot"],
    ["instrument"],
    ["trocar_motion"],
    ["paths"],
    ["scenario"],
    ["control"],
    ["sim"],
    ["symbolic"],
    ["fast"],
    ["identification"],
    ["experiment", "run_config"],
    ["report", "sweep", "teleop", "bench"],
    ["cli", "__main__"],
]
"""Lowest first; a part may import its own layer's modules and any lower layer's, never a higher
one. The root package ``trocar`` (its ``__version__`` and ``load_robot``) may be imported from
anywhere."""

ROOT = Path(__file__).resolve().parents[1] / "trocar"
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _imports():
    """(importing part, imported part, 'file:line') for every import of a trocar part."""
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT)
        part = rel.parts[0].removesuffix(".py")
        if part == "__init__":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                bits = name.split(".")
                if bits[0] == "trocar" and len(bits) > 1:
                    yield part, bits[1], f"trocar/{rel}:{node.lineno}"


def test_every_part_is_in_a_layer():
    parts = {p.relative_to(ROOT).parts[0].removesuffix(".py") for p in ROOT.rglob("*.py")}
    missing = sorted(parts - set(RANK) - {"__init__", "py.typed"})
    assert not missing, f"add {missing} to LAYERS (and to docs/ARCHITECTURE.md)"


def test_no_import_goes_up_a_layer():
    upward = [
        f"{where}: {part} imports {target}"
        for part, target, where in _imports()
        if target in RANK and part in RANK and RANK[target] > RANK[part]
    ]
    assert not upward, "\n".join(upward)


def test_no_cycle_between_parts():
    graph = defaultdict(set)
    for part, target, _ in _imports():
        if part != target:
            graph[part].add(target)
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        for nxt in graph[node]:
            if state.get(nxt) == 1:
                raise AssertionError(f"import cycle: {' -> '.join(stack + [node, nxt])}")
            if nxt not in state:
                visit(nxt, stack + [node])
        state[node] = 2

    for node in list(graph):
        if node not in state:
            visit(node, [])
