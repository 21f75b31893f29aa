"""The benchmark PID's published rows (fixed-wing-gym ``gym_fixed_wing/examples/README.md``, PyFly 21f5b5c).

Four wind levels, as the README prints them: success % (roll, pitch, Va, all), rise and settling times [s]
(roll, pitch, Va; no settling time of all), overshoot % (roll, pitch, Va; rounded to whole percent) and the
control variation. The turbulence rows were flown on noise arrays that are lost (docs/x8.md
section 13.5): fwctl's rows in wind are flown on the documented noise ``RandomState(S + i)`` instead, so they can
agree with these only in aggregate, not scenario by scenario. The calm row's control variation (0.291) carries
the published script's stale first reference (docs/x8.md section 12); the turbulence rows were made by the
same script (6 workers, docs/x8.md section 13.6).

Data from fixed-wing-gym, MIT License, Copyright (c) 2019 eivindeb.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["PUBLISHED_PID_ROWS", "published_row"]

_NAN = math.nan
#: level -> (success roll, pitch, Va, all), (rise), (settling), (overshoot %), control variation
PUBLISHED_PID_ROWS: dict[str, tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], tuple[float, ...], float]]
PUBLISHED_PID_ROWS = {
    "none": ((100, 100, 100, 100), (1.337, 0.226, 1.016), (2.018, 1.294, 2.203), (3, 9, 29), 0.291),
    "light": ((100, 100, 100, 100), (1.132, 0.291, 0.967), (2.008, 1.364, 2.225), (7, 11, 38), 0.476),
    "moderate": ((100, 98, 97, 93), (0.835, 0.406, 0.739), (2.131, 1.674, 2.920), (22, 22, 82), 0.702),
    "severe": ((98, 98, 94, 83), (0.683, 0.557, 0.642), (2.463, 2.560, 4.280), (64, 51, 126), 0.826),
}


def published_row(level: str) -> dict[str, Any]:
    """The published PID row of ``level`` in the layout of ``fwctl gym --json`` (NaN where not published)."""
    if level not in PUBLISHED_PID_ROWS:
        raise ValueError(f"no published row for level {level!r}; valid: {', '.join(PUBLISHED_PID_ROWS)}")
    s, r, t, o, cv = PUBLISHED_PID_ROWS[level]
    ch = ("roll", "pitch", "Va")
    return {
        "controller": "published PID",
        "turbulence": level,
        "success_pct": dict(zip((*ch, "all"), map(float, s), strict=True)),
        "rise_time_s": dict(zip(ch, r, strict=True)),
        "settling_time_s": {**dict(zip(ch, t, strict=True)), "all": _NAN},
        "overshoot_pct": dict(zip(ch, map(float, o), strict=True)),
        "control_variation": cv,
    }
