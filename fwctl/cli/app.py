"""The ``fwctl`` command line: the parser of every sub-command and the entry point.

Every command prints JSON on stdout with ``--json`` (SI units, radians) and a readable table otherwise.
Any error exits with code 2 and one line on stderr that names the problem; ``--traceback`` (before or after the
sub-command) adds the full traceback. A closed pipe (``fwctl trim ... | head -1``) ends quietly with exit 0, an
interrupt (Ctrl-C) with one line and exit 130. The shared flags (``--json``, ``--traceback``, ``--aircraft``, the
flight condition) come from the parent parsers of :mod:`fwctl.cli.common`. The commands
live one group a module: :mod:`fwctl.cli.model` (trim, linearize, modes), :mod:`fwctl.cli.envelope_map`
(envelope), :mod:`fwctl.cli.simulate`, :mod:`fwctl.cli.campaign` (compare, montecarlo), :mod:`fwctl.cli.analyze`,
:mod:`fwctl.cli.tune` and :mod:`fwctl.cli.bench`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from collections.abc import Sequence

import fwctl.cli.analyze as analyze_cmds
import fwctl.cli.bench as bench_cmds
import fwctl.cli.campaign as campaign_cmds
import fwctl.cli.envelope_map as envelope_cmds
import fwctl.cli.export as export_cmds
import fwctl.cli.gym as gym_cmds
import fwctl.cli.mission as mission_cmds
import fwctl.cli.model as model_cmds
import fwctl.cli.simulate as simulate_cmds
import fwctl.cli.tune as tune_cmds
from fwctl.cli.common import CLIError, Command, json_default, merged_source_names

__all__ = ["COMMANDS", "build_parser", "main"]

#: Every sub-command, in the order ``fwctl --help`` lists them.
COMMANDS: dict[str, Command] = {
    **model_cmds.COMMANDS,
    **envelope_cmds.COMMANDS,
    **simulate_cmds.COMMANDS,
    **mission_cmds.COMMANDS,
    **campaign_cmds.COMMANDS,
    **analyze_cmds.COMMANDS,
    **tune_cmds.COMMANDS,
    **gym_cmds.COMMANDS,
    **bench_cmds.COMMANDS,
    **export_cmds.COMMANDS,
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        raise CLIError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command (errors raise :class:`CLIError`)."""
    p = _Parser(prog="fwctl", description="Design and compare fixed-wing flight controllers. Units: text output in "
                "degrees, degrees per second and percent; --json output in SI units and radians (throttle a "
                "fraction in [0, 1]); --gamma is given in degrees.")  # fmt: skip
    p.add_argument("--traceback", action="store_true",
                   help="on an error, print its full traceback after the one-line message")  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for cmd in COMMANDS.values():
        cmd.add(sub)
    return p


def _silence_stdout() -> None:
    """Point stdout at the null device, so that the interpreter's final flush into a closed pipe stays quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout is not a file descriptor (captured in tests)
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``fwctl`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    show_traceback = "--traceback" in argv  # also when the parser itself fails
    try:
        args = build_parser().parse_args(argv)
        cmd = COMMANDS[args.command]
        from fwctl.studies.campaign_run import one_blas_thread

        with one_blas_thread():
            out = cmd.run(args)
        if getattr(args, "json", False):
            json.dump(out, sys.stdout, indent=2, default=json_default)
            sys.stdout.write("\n")
        else:
            print(cmd.table(out))
        sys.stdout.flush()
        return 0
    except BrokenPipeError:  # the reader closed the pipe: as other Unix tools, stop quietly
        _silence_stdout()
        return 0
    except KeyboardInterrupt:
        print("fwctl: interrupted", file=sys.stderr)
        return 130
    except CLIError as exc:
        print(merged_source_names(str(exc)), file=sys.stderr)
        if show_traceback:
            traceback.print_exc()
        return 2
    except Exception as exc:  # noqa: BLE001 - the contract: one line on stderr, exit 2
        name = type(exc).__name__
        print(merged_source_names(f"fwctl: {name}: {exc}".splitlines()[0]), file=sys.stderr)
        if show_traceback:
            traceback.print_exc()
        return 2


if __name__ == "__main__":
    sys.exit(main())
