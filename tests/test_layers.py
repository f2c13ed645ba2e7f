"""The package's import structure: layers as the data flows, no loops, no private names across modules.

The layers, lowest first (README, "Layout"); a module may import its own layer and the ones below::

    0  errors, units, io, codegen           base utilities
    1  model                                the finger, transmission, springs, brakes, contact, hands
    2  config                               problem files: strict, typed, SI; the problem kinds
    3  statics                              eq. 25 and the equilibrium solver
    4  analyses, export                     brakes, fields, acquisition, pullout, friction, focus; MuJoCo models
    5  verify                               finger-opt beside MuJoCo
    6  objectives                           named metrics of a design
    7  studies                              sweeps, searches, storage, decisions
    8  report                               tables, JSON, plots, the study report
    9  commands, cli, api                   the edges

Every import counts, also those inside functions (kept there for start-up time) and those only for
type checking: a dependency is a dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "finger_opt"

LAYERS = {
    "errors": 0,
    "units": 0,
    "io": 0,
    "codegen": 0,
    "": 0,
    "model": 1,
    "config": 2,
    "statics": 3,
    "analyses": 4,
    "export": 4,
    "verify": 5,
    "objectives": 6,
    "studies": 7,
    "report": 8,
    "commands": 9,
    "cli": 9,
    "api": 9,
    "__main__": 9,
}
MAX_LINES = 500
MAX_CLI_LINES = 300


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = p.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _resolve(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> tuple[set, list]:
    """``(modules it imports, private names it takes from other modules)``."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_package = path.name == "__init__.py"
    deps, private = set(), []
    aliases = {}  # local name → finger_opt module it names
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(module, node, is_package)
            if not target.startswith("finger_opt"):
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in MODULES:
                    deps.add(sub)
                    aliases[a.asname or a.name] = sub
                else:
                    deps.add(target)
                    if a.name.startswith("_") and not a.name.startswith("__") and target != module:
                        private.append(f"{module}: from {target} import {a.name}")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("finger_opt"):
                    deps.add(a.name)
                    if a.asname:
                        aliases[a.asname] = a.name
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
        ):
            private.append(f"{module}: {node.value.id}.{node.attr} ({aliases[node.value.id]})")
    deps.discard(module)
    return {d for d in deps if d in MODULES}, private


GRAPH = {m: _imports(m)[0] for m in MODULES}


def layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS[parts[1] if len(parts) > 1 else ""]


def test_every_module_has_a_layer():
    unplaced = sorted({m.split(".")[1] for m in MODULES if "." in m and m.split(".")[1] not in LAYERS})
    assert not unplaced, f"place these in LAYERS (and in the README's Layout): {unplaced}"


def test_no_import_up_a_layer():
    upward = [
        f"{m} (layer {layer(m)}) imports {d} (layer {layer(d)})"
        for m, deps in GRAPH.items()
        for d in sorted(deps)
        if layer(d) > layer(m)
    ]
    assert not upward, "\n".join(upward)


def _cycles(graph: dict) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_loops():
    loops = _cycles(GRAPH)
    assert not loops, "import loops: " + "; ".join(" <-> ".join(c) for c in loops)


def test_the_loop_finder_finds_loops():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_private_name_crosses_a_module():
    private = [p for m in MODULES for p in _imports(m)[1]]
    assert not private, "\n".join(private)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_module_size(module):
    n = len(MODULES[module].read_text(encoding="utf-8").splitlines())
    limit = MAX_CLI_LINES if module == "finger_opt.cli" else MAX_LINES
    assert n <= limit, f"{module} has {n} lines (at most {limit}): cut it at its seams"
