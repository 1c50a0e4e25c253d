"""The package's subpackages form layers (issue 17, section 3): every import, the lazy ones inside
functions included, goes down the list :data:`LAYERS` (or stays in its own subpackage); no two
modules import each other, directly or round a loop; and nothing imports another subpackage's
private (``_``) modules. ``docs/architecture.md`` draws the same layers."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import quasivel as qv

PKG = Path(qv.__file__).resolve().parent
ROOT_DOCS = PKG.parents[1] / "docs" / "architecture.md"

#: Bottom to top. A name is a subpackage, or a module of the top-level package ("errors").
LAYERS = [
    {"errors"},
    {"_config", "_version", "_cache", "features"},
    {"_cbuild"},
    {"model"},
    {"guidance"},
    {"engine"},
    {"control"},
    {"sim"},
    {"io"},
    {"interop"},
    {"studies"},
    {"codegen", "ros2"},
    {"cli", "__init__"},
    {"__main__"},
]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _modules() -> dict[str, Path]:
    mods = {}
    for p in PKG.rglob("*.py"):
        parts = p.relative_to(PKG.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = p
    return mods


MODULES = _modules()


def _imports(name: str) -> set[str]:
    """The quasivel modules ``name`` imports anywhere in its file (``from . import x`` counts x)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.add(sub if sub in MODULES else target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m in MODULES and m != name}


GRAPH = {m: _imports(m) for m in MODULES}


def _unit(module: str) -> str:
    """The layer unit of a module: its subpackage, or the top-level module's own name."""
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def test_every_unit_has_a_layer():
    assert {_unit(m) for m in MODULES} <= set(RANK), {_unit(m) for m in MODULES} - set(RANK)


def test_imports_go_down_the_layers():
    bad = [f"{a} -> {b}" for a, bs in GRAPH.items() for b in bs
           if _unit(a) != _unit(b) and RANK[_unit(b)] >= RANK[_unit(a)]]
    assert not bad, "imports that go up or sideways:\n" + "\n".join(sorted(bad))


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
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


def test_no_module_imports_itself_round_a_loop():
    assert _cycles(GRAPH) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_nothing_imports_another_subpackages_private_modules():
    bad = []
    for a, bs in GRAPH.items():
        for b in bs:
            parts = b.split(".")
            private = any(p.startswith("_") and p != "__init__" for p in parts[2:])
            if private and len(parts) > 2 and _unit(a) != _unit(b):
                bad.append(f"{a} -> {b}")
    assert not bad, bad


@pytest.mark.parametrize("layer", [sorted(layer) for layer in LAYERS[1:-1]], ids=lambda l: ",".join(l))
def test_architecture_md_draws_the_layers(layer):
    text = ROOT_DOCS.read_text()
    block = text[text.index("<!-- layers -->"):text.index("<!-- /layers -->")]
    rows = [set(re.findall(r"`(\w+)`", line)) for line in block.splitlines() if "`" in line]
    assert set(layer) in rows, f"docs/architecture.md does not draw the layer {layer}"
    order = [RANK[next(iter(r))] for r in rows if r and next(iter(r)) in RANK]
    assert order == sorted(order, reverse=True), "the picture lists the layers top to bottom"


def test_every_source_path_the_docs_name_exists():
    """README.md and docs/*.md name source files (``quasivel/sim/simulate.py``): each must exist."""
    root = PKG.parents[1]
    missing = []
    for doc in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        for path in sorted(set(re.findall(r"quasivel/[A-Za-z_/]*\.py", doc.read_text()))):
            if not (PKG.parent / path).exists():
                missing.append(f"{doc.name}: {path}")
    assert not missing, missing
