"""The comparison report's envelope section: each controller's scheduled design beside its fixed cruise design,
analysed over the design grid (linear analyses only; issue 26 item 4).

:func:`envelope_section` runs :func:`fwctl.studies.schedule_margins.schedule_margins` (what ``fwctl analyze
--envelope --scheduled`` runs) for every aircraft and scheduled controller: both designs analysed with the aircraft's
servos (and the comparison's computation delay) at every point of the aircraft file's ``[design.schedule]`` grid (and,
with ``midpoints``, at every midpoint between its points). :func:`summary_rows` gives one row per controller (how
many conditions each design passes, where the fixed one fails), :func:`margin_map` a small airspeed x altitude table
of both designs' verdicts and Ms.
"""

from __future__ import annotations

from collections.abc import Sequence

from fwctl.design.registry import SCHEDULED
from fwctl.model.params import Aircraft
from fwctl.studies.envelope_margins import MarginPoint
from fwctl.studies.schedule_margins import ScheduleMargins, SchedulePoint, schedule_margins

__all__ = ["ENVELOPE_HEADING", "envelope_section", "margin_map", "summary_rows"]

#: The section's default heading.
ENVELOPE_HEADING = "across the envelope (scheduled vs fixed)"


def _ok(p: MarginPoint | None) -> bool:
    return p is not None and p.analysed and bool(p.requirements_pass)


def _where(points: Sequence[SchedulePoint]) -> str:
    """The grid points among ``points`` as ``va / h``, then how many midpoints (``nowhere`` for none)."""
    grid = [f"{p.va:g} / {p.altitude:g}" for p in points if not p.midpoint]
    n_mid = sum(p.midpoint for p in points)
    if n_mid:
        grid.append(f"{n_mid} midpoint{'s' if n_mid > 1 else ''}")
    return ", ".join(grid) or "nowhere"


def summary_rows(margins: Sequence[ScheduleMargins]) -> list[str]:
    """Markdown table lines: per controller, the conditions analysed, how many the scheduled and the fixed design
    pass, and where (grid points as airspeed [m/s] / altitude [m], then the number of midpoints) each misses a
    requirement."""
    md = ["| controller | conditions | scheduled passes | fixed (cruise design) passes | fixed fails at (Va m/s / h m) "
          "| scheduled fails at |", "|---|---|---|---|---|---|"]  # fmt: skip
    for sm in margins:
        pts = [p for p in sm.points if p.fixed.analysed]
        fixed_fail = [p for p in pts if not _ok(p.fixed)]
        sched = "-" if sm.grid is None else str(sum(_ok(p.scheduled) for p in pts))
        sched_fail = "-" if sm.grid is None else _where([p for p in pts if not _ok(p.scheduled)])
        md.append(f"| {sm.controller} | {len(pts)} | {sched} | {len(pts) - len(fixed_fail)} | {_where(fixed_fail)} "
                  f"| {sched_fail} |")  # fmt: skip
    return md


def _cell(p: SchedulePoint) -> str:
    def one(m: MarginPoint | None) -> str:
        if m is None or not m.analysed:
            return "-"
        return f"{'ok' if m.requirements_pass else '**FAIL**'} {m.Ms:.2f}"

    return f"{one(p.scheduled)} / {one(p.fixed)}"


def margin_map(sm: ScheduleMargins) -> list[str]:
    """Markdown lines: the grid as a table (one row per altitude, one column per airspeed), each cell the scheduled
    and the fixed design's verdict and Ms (``ok 1.61 / **FAIL** 2.12``), then the midpoints the same way."""
    grid = {(p.va, p.altitude): p for p in sm.points if not p.midpoint}
    md = [f"{sm.controller}: scheduled / fixed design, requirements (ok or **FAIL**) and Ms at each grid point "
          "(Va [m/s] across, h [m] down):", "",
          "| h \\ Va | " + " | ".join(f"{v:g}" for v in sm.va) + " |", "|---" * (len(sm.va) + 1) + "|"]  # fmt: skip
    for h in sm.altitude:
        md.append(f"| {h:g} | " + " | ".join(_cell(grid[(v, h)]) if (v, h) in grid else "-" for v in sm.va) + " |")
    mids = [p for p in sm.points if p.midpoint]
    if mids:
        md += ["", "Midpoints between the design points: " + "; ".join(f"{p.va:g} / {p.altitude:g}: {_cell(p)}"
                                                                       for p in mids) + "."]  # fmt: skip
    return md + [""]


def envelope_section(aircraft: Sequence[Aircraft], controllers: Sequence[str], *, compute_delay: bool = True,
                     heading: str = ENVELOPE_HEADING, workers: int | None = None,
                     midpoints: bool = False) -> list[str]:  # fmt: skip
    """Markdown lines of the report section: per aircraft, :func:`summary_rows` and each controller's
    :func:`margin_map`.

    Parameters
    ----------
    aircraft : sequence of Aircraft
        The aircraft.
    controllers : sequence of str
        The report's controllers; those with a scheduled design (:data:`fwctl.design.registry.SCHEDULED`) are
        analysed, the others named as skipped.
    compute_delay : bool
        Analyse with one sample of computation delay (as the comparison flies).
    heading : str
        The section's heading (a report names one per aircraft).
    workers : int, optional
        Processes designing the PID's gain table and analysing the points (default: the CPUs, at most 4).
    midpoints : bool
        Also the midpoints between the grid points (``fwctl analyze --envelope`` analyses them; off by default: the
        comparison's section stays within about a minute, the PID's gain table and the analyses of the grid).
    """
    shown = [c for c in controllers if c in SCHEDULED]
    skipped = [c for c in controllers if c not in SCHEDULED]
    md = [f"### {heading}", ""]
    for ac in aircraft:
        margins = [schedule_margins(ac, c, compute_delay=compute_delay, workers=workers, midpoints=midpoints)
                   for c in shown]  # fmt: skip
        g = next((sm.grid for sm in margins if sm.grid is not None), None)
        grid = "" if g is None else (f" (Va {', '.join(f'{v:g}' for v in g.va)} m/s x h "
                                     f"{', '.join(f'{h:g}' for h in g.altitude)} m)")  # fmt: skip
        md += [f"Each controller's scheduled design (`--scheduled`: designed at every point of the `[design.schedule]` "
               f"grid{grid} and interpolated) beside its fixed design made at cruise, both analysed as `fwctl analyze "
               f"--envelope --scheduled{' --compute-delay' if compute_delay else ''}` does: at every grid point"
               f"{' and every midpoint between grid points' if midpoints else ''}, with the servos, against analyze's "
               "requirements (linear analyses, no flight)"
               f"{'' if midpoints else '; `fwctl analyze --envelope` adds the midpoints between the grid points'}.",
               ""]  # fmt: skip
        if skipped:
            md += [f"Not analysed (no scheduled design): {', '.join(skipped)}.", ""]
        if not margins:
            continue
        md += summary_rows(margins) + [""]
        for sm in margins:
            md += margin_map(sm)
    return md
