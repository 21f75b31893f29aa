"""Benchmark the linear analysis of the PID, LQR and MPC designs at one trim (thin wrapper of fwctl.bench.analysis).

Usage: python benchmarks/bench_analysis.py [--quick] [--json]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # pin BLAS before numpy is imported

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

from fwctl.bench.analysis import bench_analysis, format_analysis  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 repetitions instead of 7")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args(argv)
    rows = bench_analysis(args.quick)
    print(json.dumps(rows, indent=1) if args.json else "\n".join(format_analysis(rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
