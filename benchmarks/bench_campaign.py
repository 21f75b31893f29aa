"""Throughput of the campaign runner: runs/s on 1 and 2 local Dask workers (thin wrapper of fwctl.bench.campaign).

The task is :func:`fwctl.studies.campaign.synthetic_task`, which burns ``--cpu-s`` seconds of CPU per run (50 ms by
default) and returns seeded fake metrics. The baseline, measured in the same process and run, is a serial
loop calling the task directly (no Dask). Reported numbers are medians over ``--repeat`` repetitions:

- ``efficiency_1w = rate(1 worker) / rate(serial)``: the per-run overhead of Dask (1.0 = none);
- ``speedup_2w = rate(2 workers) / rate(1 worker)``: scaling (ideal 2.0 on 2 idle cores).

Usage::

    python benchmarks/bench_campaign.py [--runs 40] [--cpu-s 0.05] [--repeat 3]
"""

from __future__ import annotations

import argparse

from fwctl.bench.campaign import synthetic_throughput


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40, help="runs per measurement")
    parser.add_argument("--cpu-s", type=float, default=0.05, help="CPU time per run [s]")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions (medians are reported)")
    args = parser.parse_args()
    r = synthetic_throughput(args.runs, args.cpu_s, args.repeat)
    print(f"campaign throughput: {args.runs} runs x {1e3 * args.cpu_s:.0f} ms CPU, median of {args.repeat}")
    for name, values in r["rates"].items():
        spread = f"{min(values):7.2f} .. {max(values):7.2f}"
        print(f"  {name:<10} {r['median'][name]:7.2f} runs/s   (range {spread})")
    print(f"  efficiency_1w = 1 worker / serial    = {r['efficiency_1w']:.3f}")
    print(f"  speedup_2w    = 2 workers / 1 worker = {r['speedup_2w']:.3f}")


if __name__ == "__main__":
    main()
