"""The engine's layers, read from the import graph (function-level imports included): every
module imports only from its own layer or below, the graph has no circle, and no private name
of one module is used by another (nor by the notebooks).  The checker is shown to fail on a
deliberately inserted upward import."""

import ast
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "anm"

#: bottom to top; a module may import from its own layer and the ones below
LAYERS = [
    ("records", ["anm.version", "anm.jaxconfig", "anm.errors", "anm.status", "anm.options",
                 "anm.interrupt"]),
    ("fourier layout", ["anm.fourier"]),
    ("input", ["anm.system", "anm.units"]),
    ("elementary functions", ["anm.functions", "anm.functions.*"]),
    ("recast", ["anm.recast"]),
    ("quadratic system", ["anm.quadratic", "anm.natural", "anm.torus"]),
    ("harmonic balance", ["anm.hbm"]),
    ("jacobian structure", ["anm.sparse"]),
    ("problem", ["anm.problem", "anm.monodromy", "anm.floquet"]),
    ("linear solvers", ["anm.linsolve"]),
    ("anm step", ["anm.taylor", "anm.series", "anm.newton"]),
    ("events", ["anm.events", "anm.bifurcations"]),
    ("natural equations", ["anm.timeint", "anm.accuracy"]),
    ("branch", ["anm.writer", "anm.branch", "anm.iterate", "anm.continuation"]),
    ("analysis", ["anm.stability", "anm.switching", "anm.twoparam", "anm.quasiperiodic"]),
    ("subsystems", ["anm.gears", "anm.gears.*", "anm.pump"]),
    ("applications", ["anm.io", "anm.export", "anm.plot", "anm.sweep", "anm.cli", "anm.__main__", "anm"]),
]


def layer_of(module: str) -> int:
    for i, (_, names) in enumerate(LAYERS):
        for n in names:
            if module == n or (n.endswith(".*") and module.startswith(n[:-1])):
                return i
    raise KeyError(f"{module} is in no layer of tests/test_layers.py: give it one")


def modules() -> dict[str, str]:
    """Module name -> source, for every module of the package."""
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(p.relative_to(ROOT).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = p.read_text()
    return out


def imports(name: str, source: str, known) -> list[tuple[str, str, int]]:
    """(imported module, imported name or "", line) of every import of the package in
    `source`, at any depth (function-level imports too)."""
    is_pkg = name == "anm" or f"{name}.__init__" in known or any(k.startswith(name + ".")
                                                                  for k in known)
    pkg = name if is_pkg else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[:len(pkg.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod != "anm" and not mod.startswith("anm."):
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                if sub in known:                          # `from . import timeint`
                    out.append((sub, "", node.lineno))
                else:
                    out.append((mod, a.name, node.lineno))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "anm" or a.name.startswith("anm."):
                    out.append((a.name, "", node.lineno))
    return out


def dotted(node) -> str | None:
    """`a.b.c` of a Name/Attribute chain, else None."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = dotted(node.value)
        return f"{head}.{node.attr}" if head else None
    return None


def module_names(name: str, source: str, known) -> dict[str, str]:
    """Local names bound to modules of the package by the imports of `source`."""
    bound = {}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "anm":
                    bound[a.asname or "anm"] = a.name if a.asname else "anm"
        elif isinstance(node, ast.ImportFrom):
            for mod, imported, _ in imports(name, ast.unparse(node), known):
                if not imported:                         # a module itself
                    alias = next(a for a in node.names if mod.endswith("." + a.name))
                    bound[alias.asname or alias.name] = mod
    return bound


def violations(sources: dict[str, str]) -> list[str]:
    """Upward imports, circles and private names used across modules, in words."""
    known = set(sources)
    found, graph = [], {}
    for name, src in sources.items():
        mine = layer_of(name)
        graph[name] = set()
        for mod, imported, line in imports(name, src, known):
            if mod == name:
                continue
            graph[name].add(mod)
            theirs = layer_of(mod)
            if theirs > mine:
                found.append(f"{name} (layer {LAYERS[mine][0]!r}) imports {mod} (layer "
                             f"{LAYERS[theirs][0]!r}, above it) at line {line}")
            if imported.startswith("_") and not imported.startswith("__"):
                found.append(f"{name} imports the private name {mod}.{imported} at line {line}")
        # attribute access of a private name of an anm module: `timeint._vmapped`
        bound = module_names(name, src, known)
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") \
                    and not node.attr.startswith("__"):
                owner = dotted(node.value)
                head, _, rest = (owner or "").partition(".")
                target = bound.get(head)
                if target and (f"{target}.{rest}" if rest else target) in known:
                    found.append(f"{name} uses the private name {owner}.{node.attr} at line "
                                 f"{node.lineno}")
    # circles (depth-first search)
    state = {}

    def visit(n, path):
        state[n] = 1
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                found.append("import circle: " + " -> ".join(path[path.index(m):] + [m]))
            elif m in graph and not state.get(m):
                visit(m, path + [m])
        state[n] = 2

    for n in sorted(graph):
        if not state.get(n):
            visit(n, [n])
    return found


def test_every_module_has_a_layer():
    for name in modules():
        layer_of(name)


def test_the_package_is_layered_without_circles_or_private_names():
    assert violations(modules()) == []


def test_the_checker_finds_an_upward_import_and_a_circle():
    # the harmonic balance importing the branch (two layers up): reported with its line
    sources = modules()
    sources["anm.hbm"] = sources["anm.hbm"] + "\n\ndef _probe():\n    from .branch import Branch\n"
    found = violations(sources)
    assert any(v.startswith("anm.hbm (layer 'harmonic balance') imports anm.branch (layer "
                            "'branch', above it)") for v in found), found
    assert any(v.startswith("import circle:") and "anm.hbm" in v and "anm.branch" in v
               for v in found), found
    sources = modules()
    sources["anm.cli"] += "\nfrom .system import _private_helper\n"
    assert any("private name anm.system._private_helper" in v for v in violations(sources))
    sources = modules()
    sources["anm.plot"] += "\nfrom . import timeint as ti\nx = ti._hidden\n"
    assert any(v.startswith("anm.plot uses the private name ti._hidden") for v in
               violations(sources))


@pytest.mark.parametrize("nb", sorted((ROOT / "notebooks").glob("*.ipynb")),
                         ids=lambda p: p.name)
def test_notebooks_use_public_names(nb):
    cells = json.loads(nb.read_text())["cells"]
    code = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
    private = re.findall(r"\b(?:anm|ti|timeint|hbm|stability|gears|pump|io|system)"
                         r"(?:\.\w+)*\._[a-z]\w*", code)
    private += re.findall(r"from anm[\w.]* import [^\n]*\b_[a-z]\w*", code)
    assert private == [], f"{nb.name} uses private names: {private}"
