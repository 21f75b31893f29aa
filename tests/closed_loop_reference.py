"""Seeded closed-loop runs whose every sample must not change when the harness or the plant is optimized.

``python tests/closed_loop_reference.py OUT.npz`` records the runs of :func:`reference_runs` with whatever
fwctl is importable (``PYTHONPATH=...`` selects a checkout): ``tests/reference/closed_loop_976e0d6.npz`` was
recorded with commit 976e0d6 (the harness before issue 16) and ``tests/test_plant_step.py`` replays the runs
against it. The controller is a fixed open-loop schedule of surface doublets (defined here, not a designed
controller), so the reference depends only on the model, the wind, the actuators and the harness.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np


class Doublets:
    """Replays trim inputs plus elevator / aileron / rudder doublets and a throttle step at sample period ``dt``."""

    name = "doublets"

    def __init__(self, u_trim: np.ndarray, dt: float, scale: float = 1.0) -> None:
        self.u0, self.dt, self.scale = np.asarray(u_trim, dtype=float), dt, scale

    def reset(self, t0: float = 0.0) -> None:
        """Nothing to clear."""

    def step(self, t: float, y: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Trim inputs plus the schedule at time ``t`` [s]."""
        s = self.scale
        u = self.u0.copy()
        u[0] += s * math.radians(3.0) * (1.0 if 0.5 <= t < 1.0 else (-1.0 if 1.0 <= t < 1.5 else 0.0))
        u[1] += s * math.radians(8.0) * math.sin(2.0 * math.pi * 0.7 * t)
        u[2] += s * math.radians(4.0) * (1.0 if 1.5 <= t < 2.0 else 0.0)
        u[3] += 0.3 if t >= 2.0 else 0.0
        return u

    def stats(self) -> dict:
        """No counters."""
        return {}


def reference_runs() -> dict[str, np.ndarray]:
    """The recorded runs: trajectories by ``"<case>_<field>"``."""
    from fwctl.model.params import load_aircraft
    from fwctl.sim.harness import run
    from fwctl.sim.scenario import standard_scenario

    out: dict[str, np.ndarray] = {}
    cases = (
        ("aerosonde", "climbing-turn", "moderate", 5, 0.05, 0.01, 1.0, 3.0),  # turbulence, lag, 100 Hz schedule
        ("cessna172", "course-step", "light", 2, 0.0, 0.03, 1.0, 3.0),  # multi-rate: 3 plant steps per sample
        ("aerosonde", "altitude-step", None, 0, 0.0, 0.01, 6.0, 3.0),  # big doublets: diverges (attitude)
    )
    for i, (name, scen, wind, seed, lag, dt, scale, dur) in enumerate(cases):
        # the airframe with the rate-limited default actuators the recording was made with (the aircraft files'
        # [actuators] second-order servos, added later, take the actuated plant path, which has no lag to set)
        ac = replace(load_aircraft(name), actuators=None)
        sc = replace(standard_scenario(scen, ac, wind=wind, seed=seed, duration=dur), actuator_lag=lag)
        tr = run(sc, Doublets(sc.trim.u, dt, scale))
        for f in ("x", "y", "u", "u_cmd"):
            out[f"{i}_{f}"] = getattr(tr, f)
        out[f"{i}_reason"] = np.array(tr.reason)
    return out


if __name__ == "__main__":
    np.savez_compressed(sys.argv[1], **reference_runs())
