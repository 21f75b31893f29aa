"""The package's import directions, checked from the source with ``ast`` (issue 9).

Every ``import`` and ``from ... import`` at any depth of every module under ``fwctl/`` is read, except
those inside an ``if TYPE_CHECKING:`` block (annotations only, never executed). The layers, bottom up:

* ``model`` imports no other fwctl package;
* ``design``, ``guidance`` and ``estimation`` import only ``model`` (and not each other);
* ``sim`` imports ``model``, ``design``, ``guidance`` and ``estimation``;
* ``gym`` (attitude-benchmark protocol) sits beside ``sim`` and may import it;
* ``plotting`` (figures, :class:`matplotlib.figure.Figure` objects, no pyplot) draws objects of ``sim`` and
  below; it sits beside ``gym`` (it draws gym results, but imports their types only for annotations);
* ``studies`` (comparisons, Monte-Carlo campaigns, robustness, the gym benchmark runs: computation that
  returns typed results) imports ``sim``, ``gym``, ``plotting`` and below (``plotting`` for the figures a
  Dask worker renders where the trajectories are);
* ``reports`` (Markdown, HTML and figures of the studies' results) import ``studies`` and below;
* ``bench`` (performance figures) may import everything below the CLI;
* the CLI (``fwctl.cli``) imports everything, and nothing imports the CLI.

No module takes a private (``_name``) object from another package, and no two modules import each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "fwctl"

#: Which fwctl packages each layer may import (besides itself).
ALLOWED: dict[str, set[str]] = {
    "model": set(),
    "design": {"model"},
    "guidance": {"model"},  # lateral guidance and path management (issue 25), at the design level
    "estimation": {"model"},
    "sim": {"model", "design", "guidance", "estimation"},
    "gym": {"model", "design", "guidance", "estimation", "sim"},
    "plotting": {"model", "design", "guidance", "estimation", "sim"},
    "studies": {"model", "design", "guidance", "estimation", "sim", "gym", "plotting"},
    "reports": {"model", "design", "guidance", "estimation", "sim", "gym", "plotting", "studies"},
    "export": {"model", "design"},
    "bench": {"model", "design", "guidance", "estimation", "sim", "gym", "plotting", "studies", "reports", "export"},
    "cli": {"model", "design", "guidance", "estimation", "sim", "gym", "plotting", "studies", "reports", "bench",
            "export"},
    "root": {"cli"},  # fwctl/__init__.py, fwctl/__main__.py
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "root"
    top = parts[1]
    if top in ("__main__",):
        return "root"
    return top


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, module: str, is_pkg: bool) -> list[tuple[str, list[str], int]]:
    """(imported module, imported names, line) for every runtime import in ``tree``."""
    out: list[tuple[str, list[str], int]] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                out.extend((a.name, [], child.lineno) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = module.split(".") if is_pkg else module.split(".")[:-1]
                    base = base[: len(base) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                out.append((target, [a.name for a in child.names], child.lineno))
            visit(child)

    visit(tree)
    return out


def _graph() -> dict[str, list[tuple[str, list[str], int]]]:
    g = {}
    for path in sorted(ROOT.rglob("*.py")):
        mod = _module_name(path)
        tree = ast.parse(path.read_text(), filename=str(path))
        deps = [d for d in _imports(tree, mod, path.name == "__init__.py") if d[0].split(".")[0] == "fwctl"]
        g[mod] = deps
    return g


GRAPH = _graph()


def _resolve(target: str, names: list[str]) -> list[str]:
    """The fwctl modules an import statement loads (``from pkg import submodule`` counts the submodule)."""
    mods = [target]
    mods += [f"{target}.{n}" for n in names if f"{target}.{n}" in GRAPH]
    return mods


def test_graph_found_the_package() -> None:
    assert "fwctl.model.dynamics" in GRAPH and "fwctl.cli" in GRAPH and len(GRAPH) > 40


def direction_violations(graph: dict[str, list[tuple[str, list[str], int]]], allowed: dict[str, set[str]]) -> list[str]:
    """Every import of ``graph`` that goes against ``allowed``, one line each (module, line, target, layers)."""
    bad = []
    for module in sorted(graph):
        layer = _layer(module)
        for target, _, line in graph[module]:
            tl = _layer(target)
            if tl == "root" and target == "fwctl":
                continue  # ``import fwctl`` (version) is harmless
            if tl != layer and tl not in allowed[layer]:
                bad.append(f"{module} line {line}: ({layer}) imports {target} ({tl})")
    return bad


def private_name_violations(graph: dict[str, list[tuple[str, list[str], int]]]) -> list[str]:
    """Every ``_name`` taken by a module from another package, one line each."""
    return [f"{module} line {line}: takes {n} from {target}" for module in sorted(graph)
            for target, names, line in graph[module] for n in names
            if n.startswith("_") and _layer(target) != _layer(module)]  # fmt: skip


def test_import_directions() -> None:
    """One test over every module; a failure lists every violation at once."""
    bad = direction_violations(GRAPH, ALLOWED)
    assert not bad, f"{len(bad)} import(s) against the layers:\n" + "\n".join(bad)


def test_no_private_names_across_packages() -> None:
    bad = private_name_violations(GRAPH)
    assert not bad, f"{len(bad)} private name(s) across packages:\n" + "\n".join(bad)


def test_a_bad_import_is_listed_with_every_other() -> None:
    """The checks can fail: two deliberate bad imports (model -> sim, design -> reports) and a private name,
    added to a copy of the graph, are each listed, and nothing else is."""
    g = {m: list(d) for m, d in GRAPH.items()}
    g["fwctl.model.dynamics"].append(("fwctl.sim.harness", ["Harness"], 9001))
    g["fwctl.design.pid"].append(("fwctl.reports", ["_private"], 9002))
    bad = direction_violations(g, ALLOWED)
    assert bad == ["fwctl.design.pid line 9002: (design) imports fwctl.reports (reports)",
                   "fwctl.model.dynamics line 9001: (model) imports fwctl.sim.harness (sim)"]  # fmt: skip
    assert private_name_violations(g) == ["fwctl.design.pid line 9002: takes _private from fwctl.reports"]
    # and a layer whose table row is narrowed is caught on the real graph
    narrowed = {**ALLOWED, "sim": {"model"}}
    assert any("(sim) imports fwctl.design" in b for b in direction_violations(GRAPH, narrowed))


def test_no_import_cycles() -> None:
    edges = {m: {d for t, names, _ in deps for d in _resolve(t, names) if d in GRAPH and d != m}
             for m, deps in GRAPH.items()}  # fmt: skip
    seen: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def dfs(n: str) -> None:
        seen[n] = 1
        stack.append(n)
        for d in sorted(edges[n]):
            if seen.get(d) == 1:
                cycles.append(stack[stack.index(d) :] + [d])
            elif d not in seen:
                dfs(d)
        stack.pop()
        seen[n] = 2

    for n in sorted(edges):
        if n not in seen:
            dfs(n)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)
