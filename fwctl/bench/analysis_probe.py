"""Timings of the linear analysis over the envelope and of ``fwctl tune``'s evaluations for any fwctl checkout, run as
a script in a subprocess.

:func:`fwctl.bench.analysis_speed.bench_analysis_speed` runs this file's source (``python -c``) with ``PYTHONPATH`` at
a checkout (the baseline) and at the running code, alternately, so that the two versions are measured in one sitting.
It imports only names fwctl has had since the envelope analysis (commit a28659e): ``schedule_margins`` and the
tuning ``Evaluator``.

Measured, in CPU seconds of this process (the machine may be shared):

* ``envelope``: :func:`fwctl.studies.schedule_margins.schedule_margins` of the Cessna 172's LQR over a ``va`` x
  ``altitude`` grid in this process (``workers=1``: the scheduled and the fixed cruise design at every grid point and
  midpoint), its CPU time and its number of analyses;
* ``tune``: per controller (PID, LQR, MPC of the Aerosonde, computation delay on, as ``fwctl tune`` evaluates them on
  its 200-frequency search grid), on the nominal aircraft and on the nominal and ``robust`` perturbed aircraft (every
  one evaluated): the median CPU time of the goals of one design (:class:`~fwctl.design.tuning.objective.Evaluator`)
  and of a whole evaluation of a new candidate (every parameter moved: its re-design, then the goals), and their
  rates per second.

Arguments: ``n_va n_alt repeat robust``. Prints one JSON line.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from typing import Any

__all__ = ["measure"]


def _tune(c: str, robust: int, repeat: int) -> dict[str, Any]:
    from fwctl.design.analysis.loops import ACTUATORS, loop_model
    from fwctl.design.registry import make_controller
    from fwctl.design.tuning.objective import Evaluator, Plant
    from fwctl.design.tuning.parameters import build, settings_of, tunable_parameters
    from fwctl.design.tuning.requirements import CASCADES, CHANNELS, load_requirements
    from fwctl.design.tuning.session import SEARCH_FREQUENCIES, perturbed_plants
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.params import load_aircraft
    from fwctl.model.trim import trim

    ac = load_aircraft("aerosonde")
    model = Model(ac)
    tp = trim(model, ac.cruise.Va, altitude=ac.cruise.altitude)
    lin = linearize(model, tp)
    ctrl = make_controller(c, ac, tp, model=model, lin=lin, delay_compensation=True)
    req = load_requirements(ac)
    lm = loop_model(ctrl, lin, compute_delay=True, ac=ac)
    acts = tuple(lm.actuators)
    cascades = tuple(p for p in lm.loops if p not in ACTUATORS and p in CASCADES)
    pts = {"margin": acts + cascades, "actuator": acts, "cascade": cascades, "reference": tuple(CHANNELS)}  # as tune
    params = tunable_parameters(settings_of(ctrl, ac, tp))
    nominal = [Plant("nominal", ac, lin)]
    out: dict[str, Any] = {}
    sets = ((1.0, "nominal", nominal), (-1.0, "robust", nominal + perturbed_plants(ac, tp, robust)))
    for sign, label, plants in sets:  # candidates moved up, then down: no design reused
        ev = Evaluator(plants, req, pts, compute_delay=True, n_freq=SEARCH_FREQUENCIES)
        ev(ctrl, every=True)  # warm-up: caches, compiled functions
        goals, full = [], []
        for k in range(repeat):
            c0 = time.process_time()
            ev(ctrl, every=True)
            goals.append(time.process_time() - c0)
            # a candidate as the search makes one: every parameter moved (a fresh design, no design cache hit)
            values = {p.name: min(max(p.value * (1.0 + sign * 0.01 * (k + 1)), p.lower), p.upper) for p in params}
            c0 = time.process_time()
            ev(build(ctrl, ac, tp, lin, values), every=True)
            full.append(time.process_time() - c0)
        med, med_full = statistics.median(goals), statistics.median(full)
        out[label] = {"plants": len(plants), "cpu_median_s": med, "evaluations_per_s": 1.0 / med,
                      "with_redesign_cpu_median_s": med_full, "with_redesign_per_s": 1.0 / med_full}  # fmt: skip
    return out


def measure(n_va: int, n_alt: int, repeat: int, robust: int) -> dict[str, Any]:
    """The figures of the module docstring."""
    import numpy as np

    import fwctl
    from fwctl.model.dynamics import Model
    from fwctl.model.params import load_aircraft
    from fwctl.studies.schedule_margins import schedule_margins

    ac = load_aircraft("cessna172")
    model = Model(ac)
    va = tuple(float(v) for v in np.linspace(30.0, 65.0, n_va))
    alt = tuple(float(h) for h in np.linspace(0.0, 3000.0, n_alt))
    c0, t0 = time.process_time(), time.perf_counter()
    sm = schedule_margins(ac, "lqr", va, alt, model=model, workers=1)
    env = {"aircraft": "cessna172", "controller": "lqr", "grid": [n_va, n_alt], "conditions": len(sm.points),
           "analyses": sum(1 + (p.scheduled is not None) for p in sm.points if p.fixed.analysed),
           "cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - t0}  # fmt: skip
    tune = {c: _tune(c, robust, repeat) for c in ("pid", "lqr", "mpc")}
    return {"source": os.path.dirname(os.path.abspath(fwctl.__file__)), "loadavg": os.getloadavg()[0],
            "envelope": env, "tune": tune}  # fmt: skip


if __name__ == "__main__":
    args = [int(a) for a in sys.argv[1:5]]
    print(json.dumps(measure(*args)))
