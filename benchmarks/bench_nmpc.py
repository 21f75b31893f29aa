"""Benchmark the SQP-RTI NMPC against the converged IPOPT NMPC (thin wrapper of fwctl.bench.nmpc).

Usage: python benchmarks/bench_nmpc.py [--aircraft aerosonde cessna172] [--N 20] [--duration 12] [--t-ipopt 3]
       [--cpu-time] [--json]

``--cpu-time`` records every phase in process CPU time (``time.process_time``) instead of wall time: on a
shared machine it leaves out the time the process waits for a core, which dominates the wall-clock p99.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # pin BLAS before numpy is imported
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from fwctl.bench.nmpc import format_nmpc, nmpc_rows  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aircraft", nargs="+", default=["aerosonde", "cessna172"])
    ap.add_argument("--N", type=int, default=20)
    ap.add_argument("--duration", type=float, default=12.0, help="RTI flight per scenario [s]")
    ap.add_argument("--t-ipopt", type=float, default=3.0, help="IPOPT flight per scenario [s]")
    ap.add_argument("--cpu-time", action="store_true", help="time the phases in process CPU time")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args(argv)
    if args.cpu_time:  # the solvers read time.perf_counter at call time: use the process clock for this run
        time.perf_counter = time.process_time
    rows = nmpc_rows(tuple(args.aircraft), N=args.N, duration=args.duration, t_ipopt=args.t_ipopt)
    print(json.dumps({"nmpc": rows}, indent=2) if args.json else "\n".join(format_nmpc(rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
