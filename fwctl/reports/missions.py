"""The missions section of the comparison report: a table per mission of every controller x guidance law, calm and
turbulent (the study: :func:`fwctl.studies.missions.run_missions`)."""

from __future__ import annotations

import math
from typing import Any

from fwctl.studies.missions import MissionStudy

__all__ = ["missions_section"]


def _f(v: float, digits: int = 2) -> str:
    return "-" if not math.isfinite(v) else f"{v:.{digits}f}"


def missions_section(study: MissionStudy) -> list[str]:
    """The Markdown lines of the section.

    Parameters
    ----------
    study : MissionStudy

    Returns
    -------
    list of str
    """
    rows = study.rows
    if not rows:
        return []
    md = ["## Missions", "",
          f"Every guidance law x inner controller on the shipped missions ({rows[0].aircraft}), in each mission "
          "file's steady wind, calm (no turbulence) and turbulent; `fwctl mission` flies one of them. Verdicts: "
          "completed (last waypoint reached or last orbit flown), incomplete (time limit first), diverged. "
          "Cross-track error on the true position (an orbit from its capture on); feasibility: NPFG's bearing "
          "feasibility minimum.", ""]  # fmt: skip
    by_mission: dict[str, list[Any]] = {}
    for r in rows:
        by_mission.setdefault(r.mission, []).append(r)
    for m, rs in by_mission.items():
        md += [f"### Mission {m}", "",
               "| controller | guidance | turbulence | verdict | waypoints | xt RMS [m] | xt max [m] | time [s] | "
               "ground speed min [m/s] | feasibility min | throttle on a stop | peak bank [deg] |",
               "|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in rs:
            md.append(f"| {r.controller} | {r.guidance} | {r.turbulence} | {r.verdict} | {r.waypoints_reached}/"
                      f"{r.waypoints_total} | {_f(r.cross_track_rms_m)} | {_f(r.cross_track_max_m)} | "
                      f"{r.duration_s:.1f} | {r.ground_speed_min_mps:.1f} | {_f(r.bearing_feasibility_min)} | "
                      f"{100 * r.throttle_on_stop:.1f} % | {r.bank_max_deg:.1f} |")  # fmt: skip
        md.append("")
    return md
