"""The shipped designs on the worst of 20 perturbed aircraft (issue 21: "at cruise and on the worst of 20 perturbed
aircraft"): every hard requirement of the shipped requirements (``fwctl/data/requirements.toml`` with the aircraft
file's overrides) holds, with the servos and the comparison's computation delay, on each of the aircraft that
``fwctl tune --robust 20`` evaluates -- the Monte-Carlo perturbation model (every aerodynamic derivative, the mass
and inertia by up to +-10 %, the CG by +-5 % of the MAC; seed 0), each re-trimmed and re-linearized at cruise.

The soft goals (overshoot, settling, Mt, actuator-rate budget, crossover windows) are minimized by ``fwctl tune``
and not asserted. The designs are those of the aircraft files, as ``fwctl analyze`` builds them; the linearization
at each perturbed aircraft's trim is the plant, the design stays the nominal one (as flown).
"""

from __future__ import annotations

import dataclasses

import pytest
from conftest import shipped_aircraft

from fwctl.design.analysis.loops import loop_model
from fwctl.design.registry import make_controller
from fwctl.design.tuning.objective import Evaluator, Plant, goal_passed
from fwctl.design.tuning.requirements import load_requirements
from fwctl.design.tuning.session import _points, perturbed_plants
from fwctl.model.dynamics import Model
from fwctl.model.linearize import linearize
from fwctl.model.trim import trim

RUNS = 20  #: perturbed aircraft, as the issue states
#: Designs that do not yet hold on the worst perturbed aircraft (measured; the README says so): strict, so that a
#: design that comes to pass makes its entry fail here and must be removed.
NOT_YET: dict[tuple[str, str], str] = {}  # every shipped design holds (Cessna / X8 PID and Cessna MPC since 2026-12-24)


@pytest.fixture(scope="module", params=["aerosonde", "cessna172", "x8"])
def plants(request):
    ac = shipped_aircraft(request.param)
    model = Model(ac)
    tp = trim(model, ac.cruise.Va, altitude=ac.cruise.altitude)
    lin = linearize(model, tp)
    perturbed = perturbed_plants(ac, tp, RUNS)
    assert len(perturbed) >= RUNS - 1, "the perturbed aircraft must trim (at most one may fail)"
    return ac, model, tp, lin, [Plant("nominal", ac, lin), *perturbed]


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pid", "lqr", "mpc"])
def test_shipped_design_holds_its_hard_requirements_on_20_perturbed_aircraft(plants, controller, request):
    ac, model, tp, lin, members = plants
    if (ac.name, controller) in NOT_YET:
        request.applymarker(pytest.mark.xfail(strict=True, reason=f"not yet robust: {NOT_YET[ac.name, controller]}"))
    ctrl = make_controller(controller, ac, tp, model=model, lin=lin, delay_compensation=True)
    req = load_requirements(ac)
    req = dataclasses.replace(req, goals=tuple(g for g in req.goals if g.hard))
    lm = loop_model(ctrl, lin, compute_delay=True, ac=ac)
    ev = Evaluator(members, req, _points(lm), compute_delay=True)(ctrl, every=True)
    assert ev.stable, f"{ac.name} {controller}: unstable on a perturbed aircraft"
    failing = {g.name: (round(ev.values[g.name], 3), g.limit, ev.worst[g.name]) for g in Evaluator(
        members[:1], req, _points(lm), compute_delay=True).goals if not goal_passed(g, ev.values[g.name], ev.stable)}
    assert not failing, f"{ac.name} {controller}: (worst value, limit, on) {failing}"
