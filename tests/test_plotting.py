"""The plotting package (fwctl.plotting): importing fwctl never changes matplotlib's backend, and the figures are
Figure objects drawn into the caller's axes or figure, without pyplot."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[1]

_IMPORT_ALL = r"""
import importlib, json, pkgutil, sys
import matplotlib
matplotlib.use(sys.argv[1])  # a user's choice, e.g. a notebook's backend
import fwctl
names = sorted(m.name for m in pkgutil.walk_packages(fwctl.__path__, "fwctl.") if not m.name.endswith("__main__"))
for name in names:
    importlib.import_module(name)
print(json.dumps({"backend": matplotlib.get_backend(), "modules": len(names)}))
"""


@pytest.mark.parametrize("backend", ["svg", "pdf"])
def test_importing_every_module_leaves_the_backend_alone(backend):
    """Every fwctl module imported in a fresh interpreter whose user chose a backend (as a notebook does): it is
    still that backend afterwards (the modules used to switch it to Agg at import)."""
    out = subprocess.run([sys.executable, "-c", _IMPORT_ALL, backend], capture_output=True, text=True, cwd=ROOT,
                         timeout=300, check=True, env={"PYTHONPATH": str(ROOT), "PATH": ""})  # fmt: skip
    d = json.loads(out.stdout.strip().splitlines()[-1])
    assert d["backend"].lower() == backend
    assert d["modules"] > 80  # the walk found the package (submodules of every subpackage)


def _uses_pyplot_or_selects_a_backend(tree: ast.AST) -> list[int]:
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name == "matplotlib.pyplot" for a in node.names):
            lines.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and (node.module == "matplotlib.pyplot" or (
                node.module == "matplotlib" and any(a.name == "pyplot" for a in node.names))):  # fmt: skip
            lines.append(node.lineno)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "use"
              and isinstance(node.func.value, ast.Name) and node.func.value.id == "matplotlib"):  # fmt: skip
            lines.append(node.lineno)
    return lines


def test_no_module_selects_a_backend_or_uses_pyplot():
    """Source check, beside the import test (which cannot see a call inside a function): ``matplotlib.use`` only in
    :func:`fwctl.plotting.figure.use_file_backend` (called by the CLI when it writes figures), pyplot nowhere."""
    bad = []
    for path in sorted((ROOT / "fwctl").rglob("*.py")):
        for line in _uses_pyplot_or_selects_a_backend(ast.parse(path.read_text())):
            bad.append(f"{path.relative_to(ROOT)}:{line}")
    assert len(bad) == 1 and bad[0].startswith("fwctl/plotting/figure.py:"), "\n".join(bad)


def test_plots_draw_into_the_callers_axes(aerosonde):
    from fwctl.plotting.compare import plot_radar
    from fwctl.plotting.runs import plot_runs
    from fwctl.sim.harness import run
    from fwctl.sim.scenario import standard_scenario

    fig = Figure()
    ax = fig.add_subplot(projection="polar")
    got = plot_radar({"a": [1.0, 0.5, 0.25], "b": [0.5, 1.0, 1.0]}, ["x", "y", "z"], "t", ax=ax)
    assert got is fig and len(fig.axes) == 1 and len(ax.lines) == 2
    np.testing.assert_allclose(ax.lines[0].get_ydata(), [1.0, 0.5, 0.25, 1.0])  # closed polygon
    with pytest.raises(ValueError, match="3 criteria"):
        plot_radar({"a": [1.0]}, ["x", "y", "z"])
    with pytest.raises(TypeError, match="Axes"):
        plot_radar({"a": [1.0]}, ["x"], ax=fig)

    class Hold:
        dt = 0.02

        def __init__(self, u):
            self.u = u

        def reset(self, t0=0.0):
            pass

        def step(self, t, y, ref):
            return self.u

    sc = standard_scenario("altitude-step", aerosonde, duration=1.0)
    mine = Figure(figsize=(6, 6))
    got = plot_runs([run(sc, Hold(sc.trim.u))], title="mine", fig=mine)
    assert got is mine and len(mine.axes) == 10 and mine.get_suptitle() == "mine"


def test_save_figure_writes_png(tmp_path):
    from fwctl.plotting.figure import save_figure
    from fwctl.plotting.montecarlo import plot_metric_histogram

    recs = [{"status": "ok", "result": {"controllers": {"pid": {"diverged": False, "x": float(v)}}}}
            for v in range(10)] + [{"status": "error", "result": None}]  # fmt: skip
    fig = plot_metric_histogram(recs, ["pid"], "x")
    assert sum(p.get_height() for p in fig.axes[0].patches) == 10  # the error record is left out
    p = save_figure(fig, tmp_path / "sub" / "h.png", dpi=50)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
