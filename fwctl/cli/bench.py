"""``fwctl bench``: every performance figure, measured in one run (the sections of :mod:`fwctl.bench`)."""

from __future__ import annotations

import argparse
from typing import Any

from fwctl.cli.common import Command, add_command, names

__all__ = ["COMMANDS", "cmd_bench"]


def _add_bench(sub: Any) -> None:
    from fwctl.bench import SECTIONS

    p = add_command(sub, "bench", "performance figures: model, closed loop, MPC, EKF, campaign, NMPC")
    p.add_argument("--sections", default=",".join(SECTIONS), help=f"comma-separated subset of {', '.join(SECTIONS)}")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")


def cmd_bench(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl bench``: the requested benchmark sections."""
    from fwctl.bench import SECTIONS, run_bench

    secs = names(args.sections, SECTIONS, "bench section", "bench")
    return run_bench(secs, quick=args.quick)


def _table_bench(d: dict[str, Any]) -> str:
    from fwctl.bench import format_bench

    return format_bench(d)


COMMANDS: dict[str, Command] = {"bench": Command(_add_bench, cmd_bench, _table_bench)}
