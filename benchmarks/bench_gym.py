"""Benchmark of the fixed-wing-gym protocol (issue 14): 100 scenarios with gym-pid, median of 3 passes.

Run: python benchmarks/bench_gym.py [--quick] [--json]
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402

from fwctl.bench.gym import bench_gym, format_gym_bench  # noqa: E402

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="one pass instead of three")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = bench_gym(quick=a.quick)
    print(json.dumps(res, indent=2) if a.json else format_gym_bench(res))
