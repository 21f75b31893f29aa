"""``fwctl bench``: every performance figure, measured in one run (the sections of :mod:`fwctl.bench`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from fwctl.cli.common import CLIError, Command, add_command, names

__all__ = ["COMMANDS", "cmd_bench"]


def _add_bench(sub: Any) -> None:
    from fwctl.bench import SECTIONS

    p = add_command(sub, "bench", "performance figures (BLAS on one thread): model, closed loop, MPC, EKF, campaign, "
                    "NMPC, gym, analysis")  # fmt: skip
    p.add_argument("--sections", default=",".join(SECTIONS), help=f"comma-separated subset of {', '.join(SECTIONS)}")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--cpu-time", action="store_true", help="time the NMPC section in process CPU time")
    p.add_argument("--baseline-checkout", metavar="DIR", default=None,
                   help="closed_loop: also measure this fwctl source checkout alternately with this code")  # fmt: skip


def cmd_bench(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl bench``: the requested benchmark sections."""
    from fwctl.bench import SECTIONS, BenchOptions, run_bench

    secs = names(args.sections, SECTIONS, "bench section", "bench")
    checkout = None if args.baseline_checkout is None else Path(args.baseline_checkout)
    try:
        opts = BenchOptions(quick=args.quick, cpu_time=args.cpu_time, baseline_checkout=checkout)
    except ValueError as exc:
        raise CLIError(f"fwctl bench: {exc}") from None
    return run_bench(secs, opts)


def _table_bench(d: dict[str, Any]) -> str:
    from fwctl.bench import format_bench

    return format_bench(d)


COMMANDS: dict[str, Command] = {"bench": Command(_add_bench, cmd_bench, _table_bench)}
