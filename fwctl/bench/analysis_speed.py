"""``fwctl bench --sections analysis_speed``: the linear analysis over the envelope and ``fwctl tune``'s evaluations
(issues 26 and 21), and their speed-up over a baseline checkout measured in the same sitting.

Per run of :mod:`fwctl.bench.analysis_probe` (a subprocess with ``PYTHONPATH`` at the code measured): the CPU time of
the scheduled-and-fixed LQR analysis of the Cessna 172 over a 10 x 5 grid and its midpoints, in one process, and the
median CPU time of one tuning evaluation per controller (the goals of a design, and a new candidate's re-design with
its goals), on the nominal Aerosonde and on it with 20 perturbed ones. Beside them, the wall time and the CPU time
(user + system of the whole process tree) of issue 26's command ``fwctl analyze --aircraft A --controller C
--envelope --scheduled --compute-delay --va ... --altitude ... --json`` (:data:`RUNS`: the Cessna's 10 x 5 grid
38-65 m/s x 0-3000 m, the Aerosonde's 18-30 m/s x 100-1000 m, with their design grids' midpoints; process start-up,
the cruise analysis, the grid on the default workers) for the PID, LQR and MPC on both aircraft, against the 10 s
target of issue 26; the PID twice, first with its gain table not cached (a fresh cache directory holding the
compiled libraries of the current one: "cold table, warm compile cache"), then cached. With ``--baseline-checkout
DIR`` everything is measured for that checkout too, alternately with the running code (``rounds`` times), and the
section reports the ratios baseline / current of the medians. ``quick``: the Cessna LQR command alone.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path
from typing import Any

from fwctl.bench.registry import BenchOptions, Section

__all__ = ["SECTION", "TARGET_S", "COMMAND", "RUNS", "bench_analysis_speed", "format_analysis_speed"]

#: Issue 26's target for the analysis of a 10 x 5 grid [s] (wall time on 2 cores).
TARGET_S = 10.0
#: The grids of the timed commands: ``--va`` and ``--altitude`` per aircraft (issue 26's 10 x 5 grids).
GRIDS = {"cessna172": ("38:65:10", "0:3000:5"), "aerosonde": ("18:30:10", "100:1000:5")}
#: The timed runs (aircraft, controller); the first is the quick one.
RUNS = tuple((a, c) for a in GRIDS for c in ("lqr", "mpc", "pid"))


def command(aircraft: str, controller: str) -> tuple[str, ...]:
    """The arguments (after ``python -m fwctl``) of issue 26's command for one aircraft and controller."""
    va, alt = GRIDS[aircraft]
    return ("analyze", "--aircraft", aircraft, "--controller", controller, "--envelope", "--scheduled",
            "--compute-delay", "--va", va, "--altitude", alt, "--json")  # fmt: skip


#: The command timed against the target in a quick run (after ``python -m fwctl``).
COMMAND = command(*RUNS[0])


def _env(root: Path, cache: Path | None = None) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1"}
    if cache is not None:
        env["FWCTL_CACHE_DIR"] = str(cache)
    return env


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


def _command(root: Path, args: tuple[str, ...] = COMMAND, cache: Path | None = None) -> dict[str, Any]:
    """Wall and CPU time (user + system of the process and its workers) of ``python -m fwctl *args``."""
    with tempfile.TemporaryDirectory() as cwd:
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "fwctl", *args], env=_env(root, cache), cwd=cwd, capture_output=True,
                           text=True, check=False)  # fmt: skip
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"fwctl analyze --envelope failed on {root}: {tail}")
    doc = json.loads(r.stdout)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "envelope_s": float(doc["envelope"]["seconds"]),
            "conditions": len(doc["points"]), "loadavg": os.getloadavg()[0]}  # fmt: skip


def _commands(root: Path, runs: tuple[tuple[str, str], ...]) -> dict[str, dict[str, Any]]:
    """Every run's :func:`_command` (key ``"<aircraft> <controller>"``); the PID first with a fresh cache directory
    holding the current one's compiled libraries (``"... pid cold"``: its gain table designed), then again."""
    from fwctl.model.compile import cache_dir

    out: dict[str, dict[str, Any]] = {}
    for aircraft, controller in runs:
        key = f"{aircraft} {controller}"
        if controller != "pid":
            out[key] = _command(root, command(aircraft, controller))
            continue
        with tempfile.TemporaryDirectory() as tmp:
            cold = Path(tmp)
            src = cache_dir()
            for f in src.glob("*") if src.is_dir() else ():
                if f.is_file():
                    shutil.copy2(f, cold / f.name)
            out[f"{key} cold"] = _command(root, command(aircraft, controller), cold)
            out[key] = _command(root, command(aircraft, controller), cold)
    return out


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
        A 4 x 2 grid, 2 repetitions and 4 perturbed aircraft in the probe, the Cessna LQR command alone, one round (a
        smoke run).
    baseline : Path, optional
        A source checkout of fwctl measured alternately with the running code.
    rounds : int, optional
        Alternations (default 1 quick, 2 otherwise).

    Returns
    -------
    dict
        ``current`` (and ``baseline``): ``{"probe": [...], "command": [...]}`` per round (each command entry a dict of
        the runs); ``summary``: the medians ``envelope_cpu_s``, ``command_wall_s`` and ``command_cpu_s`` (per run),
        ``tune_cpu_s`` and ``tune_evaluations_per_s`` per controller and plant set, and with a baseline ``ratio``
        (baseline / current) of each; ``target_s``.
    """
    here = Path(__file__).resolve().parents[2]
    args = ("4", "2", "2", "4") if quick else ("10", "5", "3", "20")
    runs_timed = RUNS[:1] if quick else RUNS
    n = rounds if rounds is not None else (1 if quick else 2)
    roots = {"current": here} | ({"baseline": Path(baseline).resolve()} if baseline is not None else {})
    runs: dict[str, dict[str, list[dict[str, Any]]]] = {k: {"probe": [], "command": []} for k in roots}
    for _ in range(max(1, n)):
        for k, root in roots.items():
            runs[k]["probe"].append(_probe(root, *args))
            runs[k]["command"].append(_commands(root, runs_timed))
    summary: dict[str, Any] = {}
    for k in roots:
        p, c = runs[k]["probe"], runs[k]["command"]
        s: dict[str, Any] = {"envelope_cpu_s": _median(p, "envelope", "cpu_s"),
                             "envelope_analyses": p[0]["envelope"]["analyses"],
                             "command_wall_s": {r: _median(c, r, "wall_s") for r in c[0]},
                             "command_cpu_s": {r: _median(c, r, "cpu_s") for r in c[0]},
                             "command_envelope_s": {r: _median(c, r, "envelope_s") for r in c[0]},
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
                            "command_wall": {r: b["command_wall_s"][r] / v for r, v in c["command_wall_s"].items()},
                            "command_cpu": {r: b["command_cpu_s"][r] / v for r, v in c["command_cpu_s"].items()},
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
                     f"process) {x['envelope_cpu_s']:.1f} s; fwctl analyze --envelope --scheduled --compute-delay "
                     f"on the 10 x 5 grids (target {doc['target_s']:g} s wall):")  # fmt: skip
        for r, wall in x["command_wall_s"].items():
            lines.append(f"    {r:24s} wall {wall:5.1f} s, CPU {x['command_cpu_s'][r]:5.1f} s")
        lines.append("    tune goals evaluated per s (aerosonde, compute delay): " + ", ".join(
            f"{key} ({x['tune_plants'][key]} aircraft) {v:.2f}" for key, v in x["tune_evaluations_per_s"].items()))
        lines.append("    whole evaluations (re-design + goals) per s: " + ", ".join(
            f"{key} {1.0 / v:.2f}" for key, v in x["tune_redesign_cpu_s"].items()))
    if "ratio" in s:
        r = s["ratio"]
        lines.append(f"  baseline / current: envelope CPU {r['envelope_cpu']:.2f}x; tune goals "
                     + ", ".join(f"{k} {v:.2f}x" for k, v in r["tune_cpu"].items()))
        lines.append("    commands, wall / CPU: " + ", ".join(
            f"{k} {v:.2f}x / {r['command_cpu'][k]:.2f}x" for k, v in r["command_wall"].items()))
        lines.append("    whole evaluations " + ", ".join(f"{k} {v:.2f}x" for k, v in r["tune_redesign_cpu"].items()))
    return lines


def _run(o: BenchOptions) -> dict[str, Any]:
    return bench_analysis_speed(o.quick, o.baseline_checkout)


SECTION = Section("analysis_speed", "the envelope analysis (10 x 5 grids, PID / LQR / MPC on both aircraft) and "
                  "fwctl tune's evaluations, with the speed-up over --baseline-checkout", _run,
                  format_analysis_speed)  # fmt: skip
