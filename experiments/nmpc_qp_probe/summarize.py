"""Summarize ``probe`` outputs as a table: per variant and case, the spread over the passes of each median / p99.

Usage::

    python experiments/nmpc_qp_probe/summarize.py build/results/probe-fixed.txt [...]
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

_NUM = re.compile(r"[0-9][0-9.e+-]*")
#: the numbers of a pass line (probe.c's report): total, condensing, LDP, iterations' time (median, p99 each),
#: iterations (median, p99, max), first-move error (median, p99, max), plan error (max), failures, the step in the
#: thread's CPU time (median, p99; absent from outputs of earlier probe builds)
_NFIELDS = (16, 18)


def parse(path: Path) -> dict[tuple[str, str], list[list[float]]]:
    """``{(variant, case): [one list of the pass line's numbers per pass]}``."""
    out: dict[tuple[str, str], list[list[float]]] = {}
    variant = case = ""
    for line in path.read_text().splitlines():
        if line and not line.startswith((" ", "case", "columns")) and not line[0].isdigit():
            variant = line.strip()
        elif line.startswith(" case"):
            case = line.split(" ", 3)[3]
        elif line.lstrip().startswith("pass") and "total" in line:
            nums = [float(x) for x in _NUM.findall(line.split("total", 1)[1])]
            if len(nums) not in _NFIELDS:
                raise ValueError(f"{path}: not a pass line of probe.c: {line!r}")
            out.setdefault((variant, case), []).append(nums)
    return out


def spread(vals: list[float], fmt: str = "{:.0f}") -> str:
    lo, hi = min(vals), max(vals)
    return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}-{fmt.format(hi)}"


def main(argv: list[str]) -> int:
    for name in argv:
        print(f"\n{Path(name).stem} (medians [us] of each pass, the range over the passes)")
        print(
            "| variant | case | total | p99 | condensing | LDP | iterations (time) | iter. med/p99/max | "
            "first-move err. max | fails | CPU time median / p99 |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for (variant, case), rows in parse(Path(name)).items():
            col = list(zip(*rows, strict=True))
            cpu = f"{spread(col[16])} / {spread(col[17])}" if len(col) > 16 else "-"
            print(
                f"| {variant} | {case} | {spread(col[0])} | {spread(col[1])} | {spread(col[2])} | {spread(col[4])} | "
                f"{spread(col[6])} | {col[8][0]:.0f}/{col[9][0]:.0f}/{col[10][0]:.0f} | {max(col[13]):.1e} | "
                f"{int(max(col[15]))} | {cpu} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
