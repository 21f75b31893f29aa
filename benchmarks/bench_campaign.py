"""Throughput of the campaign runner: runs/s on 1 and 2 local Dask workers.

The task is :func:`fwctl.sim.campaign.synthetic_task`, which burns ``--cpu-s`` seconds of CPU per run (50 ms by
default) and returns seeded fake metrics. The baseline, measured in the same process and run, is a serial
loop calling the task directly (no Dask). Reported numbers are medians over ``--repeat`` repetitions:

- ``efficiency_1w = rate(1 worker) / rate(serial)``: the per-run overhead of Dask (1.0 = none);
- ``speedup_2w = rate(2 workers) / rate(1 worker)``: scaling (ideal 2.0 on 2 idle cores).

Usage::

    python benchmarks/bench_campaign.py [--runs 40] [--cpu-s 0.05] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from fwctl.sim.campaign import RunSpec, draw_specs, measure_throughput, synthetic_task


def serial_rate(specs: list[RunSpec]) -> float:
    """Runs per second of a plain in-process loop over the specs [runs/s]."""
    t0 = time.perf_counter()
    for spec in specs:
        synthetic_task(spec)
    return len(specs) / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40, help="runs per measurement")
    parser.add_argument("--cpu-s", type=float, default=0.05, help="CPU time per run [s]")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions (medians are reported)")
    args = parser.parse_args()
    specs = draw_specs(args.runs, 0, lambda rng: {"cpu_s": args.cpu_s})

    rates: dict[str, list[float]] = {"serial": [], "1 worker": [], "2 workers": []}
    for _ in range(args.repeat):
        rates["serial"].append(serial_rate(specs))
        rates["1 worker"].append(measure_throughput(synthetic_task, specs, n_workers=1))
        rates["2 workers"].append(measure_throughput(synthetic_task, specs, n_workers=2))
    med = {k: statistics.median(v) for k, v in rates.items()}

    print(f"campaign throughput: {args.runs} runs x {1e3 * args.cpu_s:.0f} ms CPU, median of {args.repeat}")
    for name, values in rates.items():
        spread = f"{min(values):7.2f} .. {max(values):7.2f}"
        print(f"  {name:<10} {med[name]:7.2f} runs/s   (range {spread})")
    print(f"  efficiency_1w = 1 worker / serial    = {med['1 worker'] / med['serial']:.3f}")
    print(f"  speedup_2w    = 2 workers / 1 worker = {med['2 workers'] / med['1 worker']:.3f}")


if __name__ == "__main__":
    main()
