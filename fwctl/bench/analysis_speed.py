"""``fwctl bench --sections analysis_speed``: the linear analysis over the envelope and ``fwctl tune``'s evaluations
(issues 26 and 21), and their speed-up over a baseline checkout measured in the same sitting.

Per run of :mod:`fwctl.bench.analysis_probe` (a subprocess with ``PYTHONPATH`` at the code measured): the CPU time of
the scheduled-and-fixed LQR analysis of the Cessna 172 over a 10 x 5 grid and its midpoints, in one process, and the
median CPU time of one tuning evaluation per controller (the goals of a design, and a new candidate's re-design with
its goals), on the nominal Aerosonde and on it with 20 perturbed ones. Beside them, the wall time of the whole command
``fwctl analyze --aircraft cessna172 --controller lqr --envelope --scheduled --va 30:65:10 --altitude 0:3000:5
--json`` (process start-up, the cruise analysis, the grid on the default workers), against the 10 s target of
issue 26. With ``--baseline-checkout DIR`` both are measured for that checkout too, alternately with the running code
(``rounds`` times), and the section reports the ratios baseline / current of the medians.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path
from typing import Any

from fwctl.bench.registry import BenchOptions, Section

__all__ = ["SECTION", "TARGET_S", "COMMAND", "bench_analysis_speed", "format_analysis_speed"]

#: Issue 26's target for the analysis of a 10 x 5 grid [s] (wall time on 2 cores).
TARGET_S = 10.0
#: The command timed against it (after ``python -m fwctl``).
COMMAND = ("analyze", "--aircraft", "cessna172", "--controller", "lqr", "--envelope", "--scheduled", "--va",
           "30:65:10", "--altitude", "0:3000:5", "--json")  # fmt: skip


def _env(root: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1"}


def _probe(root: Path, *args: str) -> dict[str, Any]:
    src = resources.files("fwctl.bench").joinpath("analysis_probe.py").read_text()
    with tempfile.TemporaryDirectory() as cwd:
        r = subprocess.run([sys.executable, "-c", src, *args], env=_env(root), cwd=cwd, capture_output=True,
                           text=True, check=False)  # fmt: skip
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"analysis probe failed on {root}: {tail}")
    out = dict(json.loads(r.stdout.strip().splitlines()[-1]))
    if Path(out["source"]).resolve() != root / "fwctl":
        raise RuntimeError(f"analysis probe of {root} measured the fwctl in {out['source']}")
    return out


def _command(root: Path) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as cwd:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "fwctl", *COMMAND], env=_env(root), cwd=cwd, capture_output=True,
                           text=True, check=False)  # fmt: skip
        wall = time.perf_counter() - t0
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"fwctl analyze --envelope failed on {root}: {tail}")
    doc = json.loads(r.stdout)
    return {"wall_s": wall, "envelope_s": float(doc["envelope"]["seconds"]), "conditions": len(doc["points"]),
            "loadavg": os.getloadavg()[0]}  # fmt: skip


def _median(runs: list[dict[str, Any]], *keys: str) -> float:
    vals = []
    for r in runs:
        for k in keys:
            r = r[k]
        vals.append(float(r))  # type: ignore[arg-type]
    return float(statistics.median(vals))


def bench_analysis_speed(quick: bool = False, baseline: Path | None = None, rounds: int | None = None
                         ) -> dict[str, Any]:  # fmt: skip
    """The figures of the module docstring.

    Parameters
    ----------
    quick : bool
        A 4 x 2 grid, 2 repetitions and 4 perturbed aircraft in the probe, one round (a smoke run).
    baseline : Path, optional
        A source checkout of fwctl measured alternately with the running code.
    rounds : int, optional
        Alternations (default 1 quick, 2 otherwise).

    Returns
    -------
    dict
        ``current`` (and ``baseline``): ``{"probe": [...], "command": [...]}`` per round; ``summary``: the medians
        ``envelope_cpu_s``, ``command_wall_s``, ``tune_cpu_s`` and ``tune_evaluations_per_s`` per controller and
        plant set, and with a baseline ``ratio`` (baseline / current) of each; ``target_s``.
    """
    here = Path(__file__).resolve().parents[2]
    args = ("4", "2", "2", "4") if quick else ("10", "5", "3", "20")
    n = rounds if rounds is not None else (1 if quick else 2)
    roots = {"current": here} | ({"baseline": Path(baseline).resolve()} if baseline is not None else {})
    runs: dict[str, dict[str, list[dict[str, Any]]]] = {k: {"probe": [], "command": []} for k in roots}
    for _ in range(max(1, n)):
        for k, root in roots.items():
            runs[k]["probe"].append(_probe(root, *args))
            runs[k]["command"].append(_command(root))
    summary: dict[str, Any] = {}
    for k in roots:
        p, c = runs[k]["probe"], runs[k]["command"]
        s: dict[str, Any] = {"envelope_cpu_s": _median(p, "envelope", "cpu_s"),
                             "envelope_analyses": p[0]["envelope"]["analyses"],
                             "command_wall_s": _median(c, "wall_s"), "command_envelope_s": _median(c, "envelope_s"),
                             "tune_cpu_s": {}, "tune_evaluations_per_s": {}, "tune_redesign_cpu_s": {},
                             "tune_plants": {}}  # fmt: skip
        for ctrl in p[0]["tune"]:
            for plants in ("nominal", "robust"):
                key = f"{ctrl} {plants}"
                s["tune_cpu_s"][key] = _median(p, "tune", ctrl, plants, "cpu_median_s")
                s["tune_evaluations_per_s"][key] = 1.0 / s["tune_cpu_s"][key]
                s["tune_redesign_cpu_s"][key] = _median(p, "tune", ctrl, plants, "with_redesign_cpu_median_s")
                s["tune_plants"][key] = p[0]["tune"][ctrl][plants]["plants"]
        summary[k] = s
    if "baseline" in roots:
        b, c = summary["baseline"], summary["current"]
        summary["ratio"] = {"envelope_cpu": b["envelope_cpu_s"] / c["envelope_cpu_s"],
                            "command_wall": b["command_wall_s"] / c["command_wall_s"],
                            "tune_cpu": {k: b["tune_cpu_s"][k] / v for k, v in c["tune_cpu_s"].items()},
                            "tune_redesign_cpu": {k: b["tune_redesign_cpu_s"][k] / v
                                                  for k, v in c["tune_redesign_cpu_s"].items()}}  # fmt: skip
    return {"runs": runs, "summary": summary, "target_s": TARGET_S,
            "grid": [int(args[0]), int(args[1])], "robust": int(args[3]), "rounds": max(1, n),
            "baseline_checkout": None if baseline is None else str(Path(baseline).resolve())}  # fmt: skip


def format_analysis_speed(doc: dict[str, Any]) -> list[str]:
    """Readable lines of :func:`bench_analysis_speed`'s document."""
    s, g = doc["summary"], doc["grid"]
    lines = [f"linear analysis over the envelope and tune evaluations (medians of {doc['rounds']} round(s); CPU "
             "seconds unless wall):"]  # fmt: skip
    for k in ("current", "baseline"):
        if k not in s:
            continue
        x = s[k]
        lines.append(f"  {k}: envelope {g[0]} x {g[1]} (cessna172 lqr, {x['envelope_analyses']} analyses, one "
                     f"process) {x['envelope_cpu_s']:.1f} s; fwctl analyze --envelope 10 x 5 wall "
                     f"{x['command_wall_s']:.1f} s (target {doc['target_s']:g} s)")  # fmt: skip
        lines.append("    tune goals evaluated per s (aerosonde, compute delay): " + ", ".join(
            f"{key} ({x['tune_plants'][key]} aircraft) {v:.2f}" for key, v in x["tune_evaluations_per_s"].items()))
        lines.append("    whole evaluations (re-design + goals) per s: " + ", ".join(
            f"{key} {1.0 / v:.2f}" for key, v in x["tune_redesign_cpu_s"].items()))
    if "ratio" in s:
        r = s["ratio"]
        lines.append(f"  baseline / current: envelope CPU {r['envelope_cpu']:.2f}x, command wall "
                     f"{r['command_wall']:.2f}x; tune goals "
                     + ", ".join(f"{k} {v:.2f}x" for k, v in r["tune_cpu"].items()))
        lines.append("    whole evaluations " + ", ".join(f"{k} {v:.2f}x" for k, v in r["tune_redesign_cpu"].items()))
    return lines


def _run(o: BenchOptions) -> dict[str, Any]:
    return bench_analysis_speed(o.quick, o.baseline_checkout)


SECTION = Section("analysis_speed", "the envelope analysis (10 x 5 grid) and fwctl tune's evaluations, with the "
                  "speed-up over --baseline-checkout", _run, format_analysis_speed)  # fmt: skip
