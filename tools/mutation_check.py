"""The project's own mutation check: deliberate faults, one at a time, in a temporary copy of the source.

Each mutation in :data:`MUTATIONS` replaces one exact snippet of one module (a sign, a factor, a dropped row, a
wrong choice) and names the test files that ought to catch it. For each, the script copies the repository to a
temporary folder, applies the fault, runs those tests there (``python -m pytest -x -q``, the copy first on the
import path) and records whether any test failed (the mutant is *killed*) or all passed (it *survived*).
The kill rate is printed and written as JSON::

    python tools/mutation_check.py                 # every mutation (about 15-25 min on 2 cores)
    python tools/mutation_check.py --only margins  # the mutations whose name contains "margins"
    python tools/mutation_check.py --list          # the list, without running anything

A snippet that is not found exactly once is an error (the list has gone stale: fix the entry, do not drop it);
``tests/test_mutation_list.py`` checks that in the default test suite, so the list stays applicable.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutation:
    """One deliberate fault: in ``path``, ``old`` (found exactly once) becomes ``new``; ``tests`` should fail."""

    name: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]
    why: str


# fmt: off
MUTATIONS: tuple[Mutation, ...] = (
    # -- margins ----------------------------------------------------------------------------------------------
    Mutation("margins: delay margin x1.05", "fwctl/design/analysis/margins.py",
             "dm = (min(delays) if delays else math.inf) if stable else 0.0",
             "dm = (1.05 * min(delays) if delays else math.inf) if stable else 0.0",
             ("tests/test_analysis.py",), "the delay margin must be right to 1 %"),
    Mutation("margins: gain margin at the least limiting crossover", "fwctl/design/analysis/margins.py",
             "        if abs(g) < abs(gm_db):\n            gm_db, w_pc = g, x",
             "        if abs(g) > abs(gm_db) or not math.isfinite(gm_db):\n            gm_db, w_pc = g, x",
             ("tests/test_analysis.py",), "the reported gain margin is the one closest to 0 dB"),
    Mutation("margins: phase margin sign", "fwctl/design/analysis/margins.py",
             "p = (math.degrees(np.angle(resp(x))) % 360.0) - 180.0",
             "p = 180.0 - (math.degrees(np.angle(resp(x))) % 360.0)",
             ("tests/test_analysis.py",), "phase margins against python-control"),
    # -- trim and linearization -------------------------------------------------------------------------------
    Mutation("trim: residual tolerance x1e6", "fwctl/model/trim.py",
             "RESIDUAL_TOL = 1e-9", "RESIDUAL_TOL = 1e-3",
             ("tests/test_trim.py",), "an equilibrium stays put"),
    Mutation("aerosonde: Cn_r 5 % off", "fwctl/data/aerosonde.toml",
             "Cn_r = -0.095", "Cn_r = -0.09975",
             ("tests/test_linearize.py", "tests/test_params.py"), "the published lateral derivatives"),
    Mutation("aerosonde: CY_beta 5 % off", "fwctl/data/aerosonde.toml",
             "CY_beta = -0.98", "CY_beta = -1.029",
             ("tests/test_linearize.py", "tests/test_params.py"), "the published lateral derivatives"),
    # -- estimation -------------------------------------------------------------------------------------------
    Mutation("ekf: process noise x4", "fwctl/estimation/ekf.py",
             "return np.concatenate([np.full(n, s * s) for s, n in blocks])\n\n    def initial_std",
             "return 4.0 * np.concatenate([np.full(n, s * s) for s, n in blocks])\n\n    def initial_std",
             ("tests/test_ekf.py",), "the NEES test with an independently drawn truth"),
    Mutation("sensors: GPS course from the heading", "fwctl/estimation/sensors.py",
             "course=wrap_pi(math.atan2(ve, vn) + course_std * e[1]),",
             "course=wrap_pi(x[X.PSI] + course_std * e[1]),",
             ("tests/test_sensors.py",), "course is the ground track, not the heading"),
    # -- Monte-Carlo perturbations and robustness ----------------------------------------------------------------
    Mutation("perturb: inertia factors never applied", "fwctl/model/perturb.py",
             "    if any(k in factors for k in INERTIA_KEYS):\n        mass = perturbed_inertia(",
             "    if False:\n        mass = perturbed_inertia(",
             ("tests/test_perturbation.py",), "each draw's inertia factors reach the aircraft"),
    Mutation("perturb: CG shift over the full spread", "fwctl/model/perturb.py",
             "rng.uniform(-spread / 2, spread / 2) if n == CG_KEY", "rng.uniform(-spread, spread) if n == CG_KEY",
             ("tests/test_perturbation.py",), "the CG shift is uniform within +-s/2 of the MAC"),
    Mutation("perturb: normal factors of the same standard deviation", "fwctl/model/perturb.py",
             "else rng.uniform(1 - spread, 1 + spread))", "else rng.normal(1.0, spread / math.sqrt(3.0)))",
             ("tests/test_perturbation.py",), "the factors are uniform on [1 - s, 1 + s], not just of that spread"),
    Mutation("perturb: mass factor dropped", "fwctl/model/perturb.py",
             "m=ac.mass.m * factors.get(\"mass\", 1.0)", "m=ac.mass.m",
             ("tests/test_perturbation.py",), "the mass group is applied"),
    Mutation("perturb: Jxz not stretched", "fwctl/model/perturb.py",
             "Jxz=mass.Jxz * math.sqrt(fx * fz)", "Jxz=mass.Jxz",
             ("tests/test_perturbation.py",), "the product of inertia follows the stretched body"),
    Mutation("robustness: stable_fraction fixed at 1.0", "fwctl/studies/robustness.py",
             "stable_fraction=(sum(r[\"stable\"] for r in ok) / len(ok)) if ok else math.nan,",
             "stable_fraction=1.0,",
             ("tests/test_robustness.py",), "unstable draws are counted"),
    Mutation("robustness: draws analysed on the nominal linearization", "fwctl/studies/robustness.py",
             "            an = analyze(true_ac, lin, designs[c], labels=False, name=c, compute_delay=compute_delay)",
             "            an = analyze(true_ac, dp.lin, designs[c], labels=False, name=c, compute_delay=compute_delay)",
             ("tests/test_robustness.py",), "each draw's own closed loop decides its stability"),
    # -- modes, trims and figures against outside references ---------------------------------------------------
    Mutation("cessna: Cl_p 5 % off", "fwctl/data/cessna172.toml",
             "Cl_p = -0.47", "Cl_p = -0.4935",
             ("tests/test_linearize.py",), "the roll mode against seed 001's printed A"),
    Mutation("excite: doublet's second half of the same sign", "fwctl/model/excite.py",
             "du[(t >= t0 + exc.width) & (t < t0 + 2 * exc.width), exc.channel] = -exc.amplitude",
             "du[(t >= t0 + exc.width) & (t < t0 + 2 * exc.width), exc.channel] = exc.amplitude",
             ("tests/test_reports.py",), "the mode figures show the excitation"),
    Mutation("plotting: run inputs in radians on degree axes", "fwctl/plotting/runs.py",
             "            scale = 1.0 if i == 3 else 180 / math.pi\n            ax.plot(tr.t, tr.u[:, i] * scale",
             "            scale = 1.0\n            ax.plot(tr.t, tr.u[:, i] * scale",
             ("tests/test_harness.py",), "the run figure holds the trajectory in its axes' units"),
    Mutation("plotting: pole map without the conjugates", "fwctl/plotting/analysis.py",
             "ax.plot([p.real, p.real], [p.imag, -p.imag], \"x\"", "ax.plot([p.real, p.real], [p.imag, p.imag], \"x\"",
             ("tests/test_analyze_cli.py",), "the pole map holds both members of each pair"),
    Mutation("layout: model imports sim", "fwctl/model/perturb.py",
             "from fwctl.model.params import Aircraft, MassProperties, validate\n",
             "from fwctl.model.params import Aircraft, MassProperties, validate\nimport fwctl.sim.metrics  # noqa\n",
             ("tests/test_layout.py",), "one test lists every import against the layers"),
    # -- MPC constraints and verdicts ----------------------------------------------------------------------------
    Mutation("mpc: the angle-of-attack rows dropped", "fwctl/design/mpc_qp.py",
             "    if \"alpha\" in names:\n        c = np.asarray(lin.C, dtype=float)[names.index(\"alpha\")]",
             "    if False:\n        c = np.asarray(lin.C, dtype=float)[names.index(\"alpha\")]",
             ("tests/test_mpc.py",), "the alpha band is a row of the QP"),
    Mutation("mpc: the input-rate rows unbounded", "fwctl/design/mpc_qp.py",
             "np.tile(-(rate_step - mg), N), np.tile(rate_step - mg, N)",
             "np.tile(-(rate_step - mg), N) - 1e9, np.tile(rate_step - mg, N) + 1e9",
             ("tests/test_mpc.py",), "the plan meets the rate limits before any projection"),
    Mutation("verdict: always settled", "fwctl/sim/verdict.py",
             "    if not found:\n        return Verdict(\"settled\"",
             "    if True:\n        return Verdict(\"settled\"",
             ("tests/test_verdict_findings.py",), "chatter, ringing and wander are verdicts"),
    Mutation("runs: estimation errors recomputed without wrapping", "fwctl/sim/runs.py",
             "out = {k: np.asarray(wrap_pi(yhat[:, i] - y[:, i]), dtype=float) for k, i in _EST_ANGLES.items()}",
             "out = {k: np.asarray(yhat[:, i] - y[:, i], dtype=float) for k, i in _EST_ANGLES.items()}",
             ("tests/test_runs_compact.py",), "a saved run's errors are those flown, heading wrap included"),
    # -- harness, guard and inputs ----------------------------------------------------------------------------
    Mutation("guard: non-finite outputs accepted", "fwctl/design/guard.py",
             "        if not np.all(np.isfinite(arr)):\n            raise self._fail(",
             "        if False:\n            raise self._fail(",
             ("tests/test_controller_guard.py",), "a controller returning NaN is named as the cause"),
    Mutation("params: wing-loading guard off", "fwctl/model/params.py",
             "    if not WING_LOADING[0] <= loading <= WING_LOADING[1]:",
             "    if False:",
             ("tests/test_hostile_inputs.py",), "absurd geometry is a file error"),
    # -- envelope map (fwctl envelope) ------------------------------------------------------------------------
    Mutation("envelope: boundary bisection returns the infeasible end", "fwctl/studies/envelope_map.py",
             "    return good, limit", "    return bad, limit",
             ("tests/test_envelope_map.py",), "the stall speed against the fixed-alpha balance"),
    Mutation("envelope: feasibility ignores the limits", "fwctl/studies/envelope_map.py",
             '"feasible": not exceeded,', '"feasible": True,',
             ("tests/test_envelope_map.py",), "feasibility flips with the limits"),
    Mutation("envelope: climb optimised the wrong way", "fwctl/studies/envelope_map.py",
             "        return -va * math.sin(g)", "        return va * math.sin(g)",
             ("tests/test_envelope_map.py",), "the best climb at full throttle beats every sampled speed"),
    Mutation("flying qualities: n/alpha without the lift slope", "fwctl/model/flying_qualities.py",
             "    return qbar * ac.geometry.S * lift_slope(ac, alpha) / (ac.mass.m * ac.mass.g)",
             "    return qbar * ac.geometry.S / (ac.mass.m * ac.mass.g)",
             ("tests/test_envelope_map.py",), "CAP recomputed from the aircraft file"),
    Mutation("flying qualities: CAP level 1 band open at its floor", "fwctl/model/flying_qualities.py",
             "    if l1_lo <= value <= l1_hi:", "    if l1_lo < value <= l1_hi:",
             ("tests/test_envelope_map.py",), "the MIL-STD-1797A bands are closed"),
)
# fmt: on


def _copy_tree(dst: Path) -> None:
    """Copy the repository without its caches and its top-level ``reports/`` output folder (``fwctl/reports``, the
    package, is copied: leaving it out made every test importing it fail to collect, a false kill)."""
    patterns = shutil.ignore_patterns(".git", "__pycache__", "*.pyc", ".pytest_cache", "*.egg-info")

    def ignore(folder: str, names: list[str]) -> set[str]:
        out = set(patterns(folder, names))
        if Path(folder).resolve() == ROOT:
            out |= {"reports"} & set(names)
        return out

    shutil.copytree(ROOT, dst, ignore=ignore, dirs_exist_ok=True)


def check_applicable(m: Mutation, root: Path = ROOT) -> str | None:
    """None if the mutation's snippet occurs exactly once in its file, else why not."""
    p = root / m.path
    if not p.is_file():
        return f"{m.path}: no such file"
    n = p.read_text().count(m.old)
    return None if n == 1 else f"{m.path}: the snippet occurs {n} times (expected once)"


def run_one(m: Mutation, workdir: Path, timeout_s: float) -> dict[str, object]:
    """Apply ``m`` in a fresh copy under ``workdir``, run its tests there; the outcome as a record."""
    copy = workdir / "src"
    if copy.exists():
        shutil.rmtree(copy)
    _copy_tree(copy)
    p = copy / m.path
    p.write_text(p.read_text().replace(m.old, m.new, 1))
    env = dict(os.environ, PYTHONPATH=str(copy), OPENBLAS_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-p", "no:randomly", *m.tests]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout_s)
        killed, tail = proc.returncode != 0, (proc.stdout.strip().splitlines() or [""])[-1]
    except subprocess.TimeoutExpired:
        killed, tail = True, f"timed out after {timeout_s:g} s (counted as killed)"
    return {**asdict(m), "killed": killed, "summary": tail, "seconds": round(time.perf_counter() - t0, 1)}


def main(argv: list[str] | None = None) -> int:
    """Run the mutation check; exit 0 when it ran (whatever the kill rate), 2 when the list is stale."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", default="", help="run the mutations whose name contains this text")
    ap.add_argument("--list", action="store_true", help="list the mutations and check they apply; run nothing")
    ap.add_argument("--out", default="reports/mutation_check.json", help="JSON record of the run")
    ap.add_argument("--timeout", type=float, default=900.0, help="per mutation [s]")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTATIONS if args.only in m.name]
    stale = [(m.name, why) for m in chosen if (why := check_applicable(m))]
    for name, why in stale:
        print(f"stale mutation {name!r}: {why}", file=sys.stderr)
    if stale:
        return 2
    if args.list:
        for m in chosen:
            print(f"{m.name:55s} {m.path}  ->  {', '.join(m.tests)}")
        return 0
    out = []
    with tempfile.TemporaryDirectory(prefix="fwctl-mutants-") as tmp:
        for i, m in enumerate(chosen, 1):
            rec = run_one(m, Path(tmp), args.timeout)
            out.append(rec)
            state = "killed  " if rec["killed"] else "SURVIVED"
            print(f"[{i}/{len(chosen)}] {state} {m.name} ({rec['seconds']} s): {rec['summary']}", flush=True)
    killed = sum(bool(r["killed"]) for r in out)
    rate = killed / len(out) if out else 1.0
    print(f"kill rate {killed}/{len(out)} = {100 * rate:.0f} %")
    dst = Path(args.out)
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(json.dumps({"killed": killed, "total": len(out), "kill_rate": rate, "mutations": out}, indent=2))
    print(f"wrote {dst}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
