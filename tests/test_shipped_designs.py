"""The shipped LQR and MPC designs of every aircraft file pass every requirement of ``fwctl analyze`` with the
aircraft's servos and the comparison's one-sample computation delay (issue 21, "ship designs that pass").

Each design is made as ``fwctl analyze --compute-delay`` makes it (``make_controller(..., delay_compensation=True)``
at the cruise trim: the LQR designed on the servos and the delay, the MPC predicting the servos and one sample
ahead) and re-analysed through the aircraft's servo model: margins at every actuator input and cascade point,
Ms, closed-loop stability and the damping of every pole inside the bandwidth.
"""

from __future__ import annotations

import math

import pytest
from conftest import shipped_aircraft

from fwctl.design.analysis.report import analyze
from fwctl.design.registry import make_controller
from fwctl.design.servo_model import servo_dynamics
from fwctl.model.dynamics import Model
from fwctl.model.linearize import linearize
from fwctl.model.trim import trim

AIRCRAFT = ("aerosonde", "cessna172", "x8")
#: Servo natural frequency [rad/s] each aircraft file states (the Aerosonde and Cessna values are the issue's).
OMEGA0 = {"aerosonde": 40.0, "cessna172": 25.0, "x8": 100.0}


@pytest.fixture(scope="module", params=AIRCRAFT)
def plant(request):
    ac = shipped_aircraft(request.param)
    model = Model(ac)
    tp = trim(model, ac.cruise.Va, altitude=ac.cruise.altitude)
    return ac, model, tp, linearize(model, tp)


@pytest.mark.parametrize("controller", ["lqr", "mpc"])
def test_shipped_design_passes_every_requirement_with_servos_and_delay(plant, controller):
    ac, model, tp, lin = plant
    ctrl = make_controller(controller, ac, tp, model=model, lin=lin, delay_compensation=True)
    an = analyze(ac, lin, ctrl, name=controller, compute_delay=True, labels=False)
    assert an.actuator_model.startswith(f"second-order surface servos (omega0 {OMEGA0[ac.name]:g} rad/s")
    assert an.stable and an.compute_delay
    failed = [(r.name, round(r.value, 3)) for r in an.failed()]
    assert not failed, f"{ac.name} {controller}: {failed}"
    names = {r.name for r in an.requirements}
    for bp in an.model.actuators + (("phi_c",) if controller == "lqr" else ()):
        assert {f"phase_margin_deg {bp}", f"gain_margin_upper_db {bp}", f"gain_margin_lower_db {bp}"} <= names
    assert "Ms" in names


def test_the_lqr_lateral_crossovers_stay_well_below_the_servo(plant):
    """The LQR's aileron and rudder loops cross over below a quarter of the servo's bandwidth (its natural frequency,
    or its slow pole when overdamped: the X8's 32 rad/s). The default weights crossed at 15 rad/s on the Aerosonde's
    rudder and 8 rad/s on the Cessna's aileron (issue 21: 11-15 rad/s)."""
    ac, model, tp, lin = plant
    ctrl = make_controller("lqr", ac, tp, model=model, lin=lin, delay_compensation=True)
    servo = servo_dynamics(ac)
    assert ctrl.gains.servo == servo and ctrl.gains.delay
    w0, z = servo.omega0, servo.zeta
    bandwidth = w0 * (z - math.sqrt(z * z - 1.0)) if z > 1.0 else w0
    an = analyze(ac, lin, ctrl, compute_delay=True, labels=False)
    lateral = [lr for lr in an.loops if lr.break_point in ("delta_a", "delta_r")]
    assert lateral
    for lr in lateral:
        assert lr.margins.crossover_rad_s < bandwidth / 4.0, (lr.break_point, lr.margins.crossover_rad_s)


def test_design_tables_set_the_weights_and_are_checked_by_name(plant):
    """``[design.lqr]`` / ``[design.mpc]`` are BrysonWeights fields (maximum deviations) over the airspeed-scaled
    defaults; the NMPC flies the MPC's; an unknown field is named with the valid ones."""
    import dataclasses

    from fwctl.design.linear_settings import BrysonWeights
    from fwctl.design.registry import linear_weights, mpc_settings, nmpc_settings
    from fwctl.model.params import DesignChoices

    ac, model, tp, lin = plant
    for name in ("lqr", "mpc"):
        table = {k: v for k, v in ac.design.for_controller(name).items() if k != "course_separation"}
        assert table, f"{ac.name} ships no [design.{name}]"
        w = linear_weights(ac, name, tp.Va)
        assert w == BrysonWeights.for_airspeed(tp.Va, **table)
        assert all(getattr(w, k) == v for k, v in table.items())
    assert nmpc_settings(ac, lin, 0.05, 20).weights == mpc_settings(ac, lin, 0.05, 30, "full").weights
    bad = dataclasses.replace(ac, design=dataclasses.replace(ac.design, lqr=(("coarse", 0.1),)))
    assert isinstance(bad.design, DesignChoices)
    with pytest.raises(ValueError, match=r"\[design\.lqr\.coarse\] unknown key .*course_separation"):
        make_controller("lqr", bad, tp, model=model, lin=lin)


def test_design_table_numbers_may_be_toml_integers_and_nothing_else():
    """``delta_a = 1`` in ``[design.lqr]`` is 1.0 rad (a TOML integer is a number); a string or a boolean is an
    error naming the file and the field."""
    import dataclasses

    from fwctl.design.registry import linear_weights
    from fwctl.model.params import load_aircraft

    ac = load_aircraft("aerosonde")
    for value, ok in ((1, True), ("x", False), (True, False)):
        bad = dataclasses.replace(ac, design=dataclasses.replace(ac.design, lqr=(("delta_a", value),)))
        if ok:
            assert linear_weights(bad, "lqr", 25.0).delta_a == 1.0
        else:
            with pytest.raises(ValueError, match=r"aerosonde\.toml: \[design\.lqr\.delta_a\] must be a number"):
                linear_weights(bad, "lqr", 25.0)
