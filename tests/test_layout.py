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

import pytest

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


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_import_directions(module: str) -> None:
    layer = _layer(module)
    bad = []
    for target, _, line in GRAPH[module]:
        tl = _layer(target)
        if tl == "root" and target == "fwctl":
            continue  # ``import fwctl`` (version) is harmless
        if tl != layer and tl not in ALLOWED[layer]:
            bad.append(f"line {line}: {module} ({layer}) imports {target} ({tl})")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_no_private_names_across_packages(module: str) -> None:
    layer = _layer(module)
    bad = [f"line {line}: {module} takes {n} from {target}" for target, names, line in GRAPH[module]
           for n in names if n.startswith("_") and _layer(target) != layer]  # fmt: skip
    assert not bad, "\n".join(bad)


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
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in seen:
                dfs(d)
        stack.pop()
        seen[n] = 2

    for n in sorted(edges):
        if n not in seen:
            dfs(n)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)
