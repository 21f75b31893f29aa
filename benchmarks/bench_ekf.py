"""Benchmark: median wall time of one EKF step (predict + update) per IMU period.

Usage: ``python benchmarks/bench_ekf.py [--aircraft aerosonde|cessna172] [--steps N] [--rounds R]``.
Prints the median per filter and its speed-up over the filterpy reference (filterpy's
ExtendedKalmanFilter with per-step CasADi Jacobian calls) measured in the same run.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # pin BLAS before numpy is imported

import argparse  # noqa: E402

from fwctl.bench.ekf import measure_ekf_step  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aircraft", default="aerosonde", choices=("aerosonde", "cessna172"))
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-compiled", action="store_true", help="skip the compiled backend")
    a = ap.parse_args()
    r = measure_ekf_step(a.aircraft, a.steps, a.rounds, compiled=not a.no_compiled)
    print(f"EKF step, {r['aircraft']}, {r['n_steps']} steps x {r['rounds']} rounds (100 Hz, GPS 5 Hz)")
    print(f"{'filter':<10} {'median [us]':>12} {'mean [us]':>10} {'speed-up vs filterpy':>22}")
    for k, med in r["median_us"].items():
        print(f"{k:<10} {med:12.1f} {r['mean_us'][k]:10.1f} {r['ratio_vs_filterpy'][k]:22.2f}")


if __name__ == "__main__":
    main()
