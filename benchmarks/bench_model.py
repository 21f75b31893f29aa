"""Benchmark of the flight model (issue: flight model core). Run: python benchmarks/bench_model.py [--json]."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402

from fwctl.bench.model import format_model_bench, run_model_bench  # noqa: E402

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--aircraft", default="aerosonde")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = run_model_bench(a.aircraft)
    print(json.dumps(res, indent=2) if a.json else format_model_bench(res))
