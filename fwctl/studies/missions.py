"""The missions study of the comparison report (issue 25): every guidance law x controller on the shipped missions.

:func:`run_missions` flies each shipped mission (:data:`fwctl.sim.mission_file.MISSIONS`, written for the
Aerosonde) with each inner controller and each guidance law, in the mission file's wind with turbulence off
("calm": the file's steady wind only) and at the file's turbulence level or ``light`` when the file has none,
and returns a :class:`MissionStudy` of typed rows; :mod:`fwctl.reports.missions` renders it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from fwctl.guidance import GUIDANCE_LAWS
from fwctl.model.params import load_aircraft
from fwctl.sim.mission import fly_mission
from fwctl.sim.mission_file import MISSIONS, load_mission

__all__ = ["MissionRow", "MissionStudy", "run_missions"]


@dataclass(frozen=True)
class MissionRow:
    """One flown mission's scores (SI units; NaN where a figure does not apply).

    Attributes
    ----------
    aircraft, mission, controller, guidance, turbulence, verdict : str
    cross_track_rms_m, cross_track_max_m : float
        Over the flown legs [m].
    waypoints_reached, waypoints_total : int
    duration_s : float
        Mission time [s].
    ground_speed_min_mps : float
        [m/s].
    bearing_feasibility_min : float
        NPFG's minimum (NaN for vf and l1).
    throttle_on_stop : float
        Fraction of the time the throttle is within 0.5 % of a stop.
    bank_max_deg : float
        Peak bank [deg].
    """

    aircraft: str
    mission: str
    controller: str
    guidance: str
    turbulence: str
    verdict: str
    cross_track_rms_m: float
    cross_track_max_m: float
    waypoints_reached: int
    waypoints_total: int
    duration_s: float
    ground_speed_min_mps: float
    bearing_feasibility_min: float
    throttle_on_stop: float
    bank_max_deg: float


@dataclass(frozen=True)
class MissionStudy:
    """Every row of the missions study, in the order flown."""

    rows: tuple[MissionRow, ...]

    def to_json(self) -> list[dict[str, Any]]:
        """The rows as dictionaries (NaN as None)."""
        return [{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(r).items()}
                for r in self.rows]  # fmt: skip


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def run_missions(aircraft: str = "aerosonde", controllers: Sequence[str] = ("pid", "lqr", "mpc"),
                 guidance: Sequence[str] = GUIDANCE_LAWS, missions: Sequence[str] = MISSIONS,
                 calm_and_turbulent: bool = True, seed: int = 0) -> MissionStudy:  # fmt: skip
    """Fly every mission x controller x guidance law, calm and (if asked) turbulent.

    Parameters
    ----------
    aircraft : str
        Aircraft name or file (the shipped missions are written for the Aerosonde).
    controllers : sequence of str
        Inner controllers.
    guidance : sequence of str
        Guidance laws.
    missions : sequence of str
        Mission names or files.
    calm_and_turbulent : bool
        Also fly each at the file's turbulence (``light`` when it has none); False: calm only.
    seed : int
        Turbulence seed.

    Returns
    -------
    MissionStudy
    """
    ac = load_aircraft(aircraft)
    rows = []
    for m in missions:
        spec = load_mission(m, ac)
        levels = ["none"]
        if calm_and_turbulent:
            levels.append(spec.turbulence if spec.turbulence != "none" else "light")
        for ctrl in controllers:
            for law in guidance:
                for level in levels:
                    j = fly_mission(ac, ctrl, spec, guidance=law, turbulence=level, seed=seed).to_json()
                    met = j["metrics"]
                    rows.append(MissionRow(
                        aircraft=ac.name, mission=spec.name, controller=ctrl, guidance=law, turbulence=level,
                        verdict=j["verdict"], cross_track_rms_m=_num(j["cross_track_rms_m"]),
                        cross_track_max_m=_num(j["cross_track_max_m"]), waypoints_reached=j["waypoints_reached"],
                        waypoints_total=j["waypoints_total"], duration_s=j["duration_s"],
                        ground_speed_min_mps=j["ground_speed_min_mps"],
                        bearing_feasibility_min=_num(j["bearing_feasibility_min"]),
                        throttle_on_stop=met["throttle_on_stop_fraction"],
                        bank_max_deg=math.degrees(met["envelope"]["phi_max_used"])))  # fmt: skip
    return MissionStudy(tuple(rows))
