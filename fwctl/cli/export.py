"""``fwctl export``: a designed controller as a self-contained C99 library (:mod:`fwctl.export`)."""

from __future__ import annotations

import argparse
import time
from typing import Any

from fwctl.cli.common import CLIError, Command, check_name

__all__ = ["COMMANDS", "cmd_export"]


def _add_export(sub: Any) -> None:
    from fwctl.export import CONTROLLERS, DESIGN_KEYS

    p = sub.add_parser("export", help="write a controller as a self-contained C library (header, sources, Makefile, "
                                      "export.json)")  # fmt: skip
    p.add_argument("--aircraft", required=True, help="built-in name or path to a TOML file")
    p.add_argument("--controller", required=True, metavar="|".join(CONTROLLERS), help="the controller to export")
    p.add_argument("--design", default=None, metavar="FILE",
                   help=f"design file (TOML [design] table: {', '.join(DESIGN_KEYS)}); default: the controller as "
                        "fwctl simulate designs it at the aircraft's cruise trim")  # fmt: skip
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output folder (default fwctl_export_<aircraft>_<controller>)"
    )
    p.add_argument("--json", action="store_true")


def cmd_export(args: argparse.Namespace) -> dict[str, Any]:
    """``fwctl export``: write the library; its ``export.json`` plus the folder, the files and the time taken."""
    from pathlib import Path

    from fwctl.export import CONTROLLERS, export_controller

    check_name(args.controller, CONTROLLERS, "controller", "export")
    out = Path(args.out) if args.out else Path(f"fwctl_export_{Path(args.aircraft).stem}_{args.controller}")
    t0 = time.perf_counter()
    try:
        res = export_controller(args.aircraft, args.controller, out, args.design)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        raise CLIError(f"fwctl export: {exc}") from None
    return {"directory": str(res.directory), "files": list(res.files), "export_s": time.perf_counter() - t0,
            "manifest": res.manifest}  # fmt: skip


def _table_export(d: dict[str, Any]) -> str:
    m = d["manifest"]
    return (f"exported {m['controller']} for {m['aircraft']} to {d['directory']} in {d['export_s']:.1f} s "
            f"(design {m['design_hash'][:16]}, sample time {m['sample_time_s']} s, static memory "
            f"{m['static_memory_bytes']} bytes)\n  files: {', '.join(d['files'])}\n"
            f"  build: make -C {d['directory']}  (libfwctl_controller.a, libfwctl_controller.so)\n"
            f"  fly it: fwctl simulate --aircraft {m['aircraft']} --controller c:{d['directory']} --scenario "
            "altitude-step")  # fmt: skip


COMMANDS: dict[str, Command] = {"export": Command(_add_export, cmd_export, _table_export)}
