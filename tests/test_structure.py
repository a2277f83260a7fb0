"""The package's shape: the library never imports the console scripts, and no import cycles."""

from __future__ import annotations

import ast
from pathlib import Path

import grasp_mars

PKG = Path(grasp_mars.__file__).parent


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PKG.rglob("*.py")}


def _imports(path: Path, name: str, known: set[str]) -> set[str]:
    """grasp_mars modules imported anywhere in the file (function-level imports too)."""
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = name.split(".") if is_pkg else name.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join(pkg + ([base] if base else []))
            # `from a.b import c` imports module a.b.c when c is a module, else a.b
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                       for a in node.names]  # fmt: skip
        else:
            continue
        for t in targets:
            while t and t not in known:  # `import a.b.c` with c an attribute
                t = t.rpartition(".")[0]
            if t.startswith("grasp_mars") and t != name:
                out.add(t)
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {name: _imports(path, name, known) for name, path in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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


def test_library_never_imports_cli():
    """No module outside grasp_mars.cli imports grasp_mars.cli (the scripts sit on top)."""
    bad = {
        name: sorted(t for t in targets if t == "grasp_mars.cli" or t.startswith("grasp_mars.cli."))
        for name, targets in _graph().items()
        if not (name == "grasp_mars.cli" or name.startswith("grasp_mars.cli."))
    }
    assert {k: v for k, v in bad.items() if v} == {}


def test_import_graph_has_no_cycles():
    """The import graph of grasp_mars (function-level imports included) is acyclic."""
    assert _cycles(_graph()) == []


def test_lower_layers_do_not_import_torch_or_pybullet():
    """Nothing in sim/ imports torch; nothing in policies/, perception/ or training/ imports
    pybullet (STYLE.md's layering)."""

    def imports_of(path: Path) -> set[str]:
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                out.add(node.module.split(".")[0])
        return out

    sim_torch = [p.name for p in (PKG / "sim").glob("*.py") if "torch" in imports_of(p)]
    models_pb = [
        str(p.relative_to(PKG))
        for d in ("policies", "perception", "training")
        for p in (PKG / d).rglob("*.py")
        if "pybullet" in imports_of(p)
    ]
    assert sim_torch == [] and models_pb == []


def test_cycle_finder_finds_a_cycle():
    """The checker itself: a two-module cycle and a self-contained chain."""
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


LAYERS = (
    ("constants", "io", "geometry", "timing", "reward"),
    ("sim",),
    ("control",),
    ("perception",),
    ("cell",),
    ("rollout",),
    ("data",),
    ("envs",),
    ("policies",),
    ("training",),
    ("analysis", "apps"),
    ("experiments",),
    ("cli",),
)
"""STYLE.md's pipeline, bottom up: a module imports only its own layer and the ones below."""


def _layer(module: str) -> int:
    top = module.split(".")[1] if "." in module else ""
    for k, names in enumerate(LAYERS):
        if top in names:
            return k
    raise AssertionError(f"{module} is in no layer of LAYERS")


def test_no_layer_imports_upward():
    """Every import of every module points to its own layer or a lower one (the round loop
    under generation and evaluation, the drivers above the policies)."""
    graph = {k: v for k, v in _graph().items() if k != "grasp_mars"}
    upward = sorted(
        (name, t) for name, targets in graph.items() for t in targets if _layer(t) > _layer(name)
    )
    assert upward == []


def test_acting_code_never_imports_training_code():
    """No module outside training/, analysis/, experiments/ and cli/ imports a trainer (a
    ``*.training`` module or grasp_mars.training), except the trainers themselves."""

    def is_training(m: str) -> bool:
        return m.startswith("grasp_mars.training") or m.endswith(".training")

    allowed = (
        "grasp_mars.training",
        "grasp_mars.analysis",
        "grasp_mars.experiments",
        "grasp_mars.cli",
    )
    bad = sorted(
        (name, t)
        for name, targets in _graph().items()
        if not name.startswith(allowed) and not is_training(name)
        for t in targets
        if is_training(t)
    )
    assert bad == []


def test_the_layer_check_finds_an_upward_import():
    """The checker itself: sim importing policies is upward, policies importing sim is not."""
    assert _layer("grasp_mars.policies.scripted") > _layer("grasp_mars.sim.scene")
    assert _layer("grasp_mars.rollout.loop") < _layer("grasp_mars.data.recorder")
