"""Benchmark the OSQP MPC against its cvxpy twin (thin wrapper of fwctl.bench.mpc).

Usage: python benchmarks/bench_mpc.py [--models lon lat full] [--horizons 10 30 50] [--steps 300]
       [--cvxpy-steps 60] [--cvxpy-solver OSQP|CLARABEL] [--json]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # pin BLAS before numpy is imported
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

from fwctl.bench.mpc import run_mpc_bench  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=["lon", "lat", "full"], choices=["lon", "lat", "full"])
    ap.add_argument("--horizons", nargs="+", type=int, default=[10, 30, 50])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--cvxpy-steps", type=int, default=None, help="default: all steps")
    ap.add_argument("--cvxpy-solver", default="OSQP", choices=["OSQP", "CLARABEL"])
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args(argv)
    rows = run_mpc_bench(models=tuple(args.models), horizons=tuple(args.horizons), steps=args.steps,
                         cvxpy_steps=args.cvxpy_steps, cvxpy_solver=args.cvxpy_solver)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    hdr = (f"{'model':<5} {'N':>3} {'osqp med':>10} {'osqp p99':>10} {'cvxpy med':>10} {'ratio':>7} "
           f"{'warm it':>8} {'cold it':>8} {'cold med':>10} {'fb':>3}")
    print(hdr)
    for r in rows:
        print(f"{r['model']:<5} {r['N']:>3} {r['osqp_median_s'] * 1e3:>8.3f}ms {r['osqp_p99_s'] * 1e3:>8.3f}ms "
              f"{r['cvxpy_median_s'] * 1e3:>8.3f}ms {r['ratio']:>7.1f} {r['warm_iters_median']:>8.0f} "
              f"{r['cold_iters_median']:>8.0f} {r['cold_median_s'] * 1e3:>8.3f}ms {r['fallbacks']:>3}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
