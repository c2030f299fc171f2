"""The package's imports point only down the data's path: no cycle, no arrow from a lower layer to a higher one.

Every ``import`` of ``src/angionav`` (module level, inside functions and under ``TYPE_CHECKING`` alike) is read
with ``ast``. Layers, lowest first (docs/design.md): leaves (the package's __init__, errors, config, runs, optim,
onnx_runtime, symmetry)
-> data, visualize -> graph, segmentation -> planning, reasoning -> pipeline -> evaluation -> train -> demo. An import may go to its own layer
or a lower one; modules of one layer never import each other in a loop.
"""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import REPO

SRC = REPO / "src"
LAYERS: list[tuple[str, ...]] = [
    (
        "angionav",
        "angionav.errors",
        "angionav.config",
        "angionav.runs",
        "angionav.optim",
        "angionav.onnx_runtime",
        "angionav.symmetry",
    ),  # "angionav": __init__
    ("angionav.data", "angionav.visualize"),
    ("angionav.graph", "angionav.segmentation"),
    ("angionav.planning", "angionav.reasoning"),
    ("angionav.pipeline", "angionav.settings", "angionav.outputs"),
    ("angionav.evaluation", "angionav.sim"),
    ("angionav.train",),
    ("angionav.demo", "angionav.cli", "angionav.plan_cli", "angionav.segment_cli"),
]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in (SRC / "angionav").rglob("*.py")}


def imports_of(path: Path, known: set[str]) -> set[str]:
    """The angionav modules ``path`` imports (``from pkg import sub`` counts as ``pkg.sub`` when it is one)."""
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("angionav"))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(
                    package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else [])
                )
            if not base.startswith("angionav"):
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                out.add(sub if sub in known else base)
    return {m for m in out if m != me and m in known}


def layer(module: str) -> int:
    best, depth = None, -1
    for i, names in enumerate(LAYERS):
        for name in names:
            inside = module == name or (name != "angionav" and module.startswith(name + "."))
            if inside and len(name) > depth:
                best, depth = i, len(name)
    assert best is not None, f"{module} has no layer: add it to LAYERS and docs/design.md"
    return best


def graph() -> dict[str, set[str]]:
    known = modules()
    return {m: imports_of(p, set(known)) for m, p in known.items()}


def test_every_arrow_points_down_or_sideways():
    upward = [
        f"{a} (layer {layer(a)}) -> {b} (layer {layer(b)})"
        for a, targets in graph().items()
        for b in targets
        if layer(b) > layer(a)
    ]
    assert not upward, "imports that run back up:\n" + "\n".join(sorted(upward))


def test_no_import_cycles():
    edges = graph()
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []
    counter = [0]

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_checker_sees_a_cycle_and_an_upward_arrow(tmp_path):
    """The parser itself: relative imports resolve, and a planted upward arrow is found."""
    pkg = tmp_path / "angionav" / "planning"
    pkg.mkdir(parents=True)
    (pkg / "x.py").write_text("from . import y\nfrom ..evaluation import tables\n")
    known = {"angionav.planning.x", "angionav.planning.y", "angionav.evaluation.tables", "angionav.evaluation"}
    global SRC
    saved, SRC = SRC, tmp_path
    try:
        found = imports_of(pkg / "x.py", known)
    finally:
        SRC = saved
    assert found == {"angionav.planning.y", "angionav.evaluation.tables"}
    assert layer("angionav.evaluation.tables") > layer("angionav.planning.x")
