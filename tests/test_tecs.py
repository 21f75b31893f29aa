"""TECS on the 6-DOF model (issue 25): the ideas of PX4's TECS closed-loop tests, and the gust-rejection figures.

* +-50 m altitude steps end within 0.5 m (both aircraft);
* an airspeed step follows the first-order response of the speed time constant ``tau_v`` while the throttle
  has authority (+3 m/s);
* a descent beyond the idle sink rate holds the airspeed at idle throttle (the idle glide);
* underspeed recovery: from just above the stall-side airspeed with a climb commanded, the speed is
  recovered first and never falls below the envelope's minimum;
* a climb command beyond the climb capability ends without stall;
* Cessna gust rejection in moderate turbulence: throttle on a stop <= 10 % of the time, altitude RMS <= 2.5 m.

Energy limits are checked against the trims they come from.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.envelope import envelope
from fwctl.design.protocol import Ref
from fwctl.design.tecs import TECSSettings, energy_limits, make_tecs_controller, tecs_settings
from fwctl.model.errors import AircraftFileError
from fwctl.model.params import aircraft_from_dict
from fwctl.model.state import Ctrl
from fwctl.model.trim import trim
from fwctl.sim.harness import run
from fwctl.sim.metrics import saturation
from fwctl.sim.scenario import Reference, Step, standard_scenario


@pytest.fixture(scope="module", params=["aerosonde", "cessna172"])
def ac(request):
    return shipped_aircraft(request.param)


@pytest.fixture(scope="module")
def cessna():
    return shipped_aircraft("cessna172")


def _fly(ac, steps, duration=60.0, *, va=None, settings=None):
    sc = standard_scenario("altitude-step", ac, duration=duration, va=va)
    sc = replace(sc, reference=Reference(base=sc.reference.base, steps=tuple(steps)))
    c = make_tecs_controller(ac, sc.trim)
    if settings is not None:
        c.tecs.settings = settings
    return sc, c, run(sc, c)


def test_energy_limits_are_the_trims(cessna):
    lim = energy_limits(cessna, 55.0, 1524.0)
    climb = trim(cessna, 55.0, lim.gamma_climb, altitude=1524.0, enforce_limits=False)
    glide = trim(cessna, 55.0, lim.gamma_glide, altitude=1524.0, enforce_limits=False)
    assert climb.u[Ctrl.THROTTLE] == pytest.approx(1.0, abs=1e-5)
    assert glide.u[Ctrl.THROTTLE] == pytest.approx(0.0, abs=1e-5)
    assert lim.climb_rate == pytest.approx(55.0 * math.sin(lim.gamma_climb))
    assert lim.gamma_glide < 0 < lim.gamma_climb
    # the feed-forward passes through the three trims
    assert lim.throttle_ff(0.0) == pytest.approx(lim.throttle_trim)
    assert lim.throttle_ff(lim.gamma_climb) == pytest.approx(1.0)
    assert lim.throttle_ff(lim.gamma_glide) == pytest.approx(0.0, abs=1e-12)
    # the level throttle over the band rises with the airspeed above the minimum-power speed
    assert lim.level_throttle(65.0) > lim.level_throttle(55.0)


@pytest.mark.parametrize("dh", [50.0, -50.0])
def test_altitude_steps_end_within_half_a_metre(ac, dh):
    sc, _, tr = _fly(ac, [Step(Ref.ALTITUDE, 1.0, dh)])
    assert not tr.diverged
    h_end = -tr.x[-1, 2]
    assert abs(h_end - (sc.trim.altitude + dh)) <= 0.5


@pytest.mark.parametrize("name, tol", [("cessna172", 0.10), ("aerosonde", 0.25)])
def test_airspeed_step_is_first_order(name, tol):
    """Deviation from V0 + dV (1 - exp(-t / tau_v)) at most ``tol`` of the step (measured: Cessna 5 %, Aerosonde
    18 %: the Aerosonde's throttle loop lags the first-order model by about 0.5 s)."""
    ac = shipped_aircraft(name)
    dv = 3.0
    sc, c, tr = _fly(ac, [Step(Ref.AIRSPEED, 1.0, dv)], duration=40.0)
    tau = c.tecs.settings.tau_v
    model = sc.trim.Va + dv * (1.0 - np.exp(-np.clip(tr.t - 1.0, 0.0, None) / tau))
    dev = np.abs(tr.y[:, 12] - model)
    assert dev.max() <= tol * dv
    assert abs(tr.y[-1, 12] - (sc.trim.Va + dv)) <= 0.05 * dv


def test_idle_descent_holds_airspeed(cessna):
    """Commanded 300 m down with the whole idle sink rate allowed (``sink_fraction = 1``): the throttle goes to
    idle and the airspeed stays on its set-point (PX4's glide test)."""
    st = replace(tecs_settings(cessna), sink_fraction=1.0)
    sc, c, tr = _fly(cessna, [Step(Ref.ALTITUDE, 1.0, -300.0)], duration=60.0, settings=st)
    lim = c.tecs.limits
    idle = tr.u[:, Ctrl.THROTTLE] <= lim.throttle_min + 0.03
    assert idle[(tr.t > 10) & (tr.t < 50)].mean() > 0.9
    va = tr.y[(tr.t > 10) & (tr.t < 50), 12]
    assert np.abs(va - sc.trim.Va).max() < 1.5
    hdot = -np.gradient(tr.x[:, 2], tr.t)[(tr.t > 10) & (tr.t < 50)]
    assert np.mean(hdot) == pytest.approx(-c.tecs.settings.sink_fraction * lim.sink_rate, rel=0.1)


def test_underspeed_protection_law(cessna):
    """Stepped directly at 36 m/s (inside the protection band above Va_min = 35 m/s) with a climb commanded: the
    throttle is blended towards full, the climb set-point cut by the same ratio and the speed weight raised."""
    tp = trim(cessna, 55.0, altitude=1524.0)
    slow = trim(cessna, 36.0, altitude=1524.0)
    y = np.concatenate([slow.x, [slow.Va, slow.alpha, slow.beta, 0.0]])
    law = make_tecs_controller(cessna, tp).tecs
    st, lim = law.settings, law.limits
    law.step(0.0, y, 1624.0, 55.0)
    under = law.last["underspeed"]
    v_prot = (1.0 + st.underspeed_margin) * envelope(cessna).Va_min
    assert under == pytest.approx((v_prot - 36.0) / (v_prot - 35.0), abs=0.02)  # the filter starts on the sample
    _, thr = law.step(0.01, y, 1624.0, 55.0)
    assert thr >= under * lim.throttle_max
    assert law.last["hdot_sp"] <= (1.0 - under) * st.climb_fraction * lim.climb_rate + 1e-9


def test_underspeed_recovery(cessna):
    env = envelope(cessna)
    va0 = 1.02 * env.Va_min
    sc, c, tr = _fly(cessna, [Step(Ref.AIRSPEED, 1.0, 55.0 - va0), Step(Ref.ALTITUDE, 1.0, 50.0)], duration=90.0,
                     va=va0)  # fmt: skip
    va = tr.y[:, 12]
    assert not tr.diverged
    assert c.stats()["tecs_underspeed"] > 0.0
    assert va.min() > env.Va_min
    assert abs(va[-1] - 55.0) < 0.5
    assert abs(-tr.x[-1, 2] - (sc.trim.altitude + 50.0)) < 1.0
    # the speed comes first: at the start the throttle is full and the aircraft does not climb yet
    early = tr.t < 3.0
    # the command is full throttle; the throttle itself follows it through the Cessna's 0.5 s engine lag
    assert tr.u_cmd[early, Ctrl.THROTTLE][-1] == pytest.approx(1.0) and tr.u[early, Ctrl.THROTTLE][-1] > 0.99
    assert -tr.x[early, 2].max() < sc.trim.altitude + 2.0


@pytest.mark.parametrize("fraction", [0.8, 1.0])
def test_climb_beyond_capability_without_stall(cessna, fraction):
    """An altitude reference climbing at twice the full-throttle climb rate for 40 s."""
    lim = energy_limits(cessna, 55.0, 1524.0)
    rate = 2.0 * lim.climb_rate
    st = replace(tecs_settings(cessna), climb_fraction=fraction)
    sc, c, tr = _fly(cessna, [Step(Ref.ALTITUDE, 1.0, rate * 40.0, ramp=40.0)], duration=60.0, settings=st)
    assert not tr.diverged
    assert tr.y[:, 12].min() > envelope(cessna).Va_min
    assert np.max(-tr.x[:, 2]) - sc.trim.altitude > 0.5 * lim.climb_rate * 40.0  # it does climb


def test_cessna_gust_rejection(cessna):
    sc = standard_scenario("gust-rejection", cessna)
    tr = run(sc, make_tecs_controller(cessna, sc.trim))
    assert saturation(tr)["delta_t"]["position"] <= 0.10
    h_rms = float(np.sqrt(np.mean((-tr.x[:, 2] - tr.ref[:, 0]) ** 2)))
    assert h_rms <= 2.5


def test_design_tecs_section():
    text = (resources.files("fwctl") / "data" / "aerosonde.toml").read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    raw["design"] = {"tecs": {"tau_h": 3.0, "speed_weight": 1.0}}
    ac = aircraft_from_dict(raw, "mine.toml")
    st = tecs_settings(ac)
    assert (st.tau_h, st.speed_weight) == (3.0, 1.0)
    raw["design"] = {"tecs": {"tau_hh": 3.0}}
    with pytest.raises(AircraftFileError) as exc:
        tecs_settings(aircraft_from_dict(raw, "mine.toml"))
    assert exc.value.field == "design.tecs.tau_hh"
    raw["design"] = {"tecs": {"speed_weight": 3.0}}
    with pytest.raises(AircraftFileError) as exc:
        tecs_settings(aircraft_from_dict(raw, "mine.toml"))
    assert exc.value.field == "design.tecs.speed_weight"


def test_settings_validation():
    with pytest.raises(ValueError, match="tau_v"):
        TECSSettings(tau_v=0.0)
    with pytest.raises(ValueError, match="climb_fraction"):
        TECSSettings(climb_fraction=1.5)


def test_campaign_longitudinal_flag(tmp_path, capsys):
    """``--longitudinal tecs`` on compare and montecarlo flies the PID, LQR and MPC under TECS (their factories,
    importable by the workers); with a controller without an attitude-command mode (the NMPC), or another loop
    name, it is an error."""
    from fwctl.cli.app import main

    assert main(["montecarlo", "--aircraft", "cessna172", "--controllers", "pid,nmpc", "--scenario", "altitude-step",
                 "--runs", "1", "--longitudinal", "tecs"]) == 2  # fmt: skip
    assert "'nmpc' has none: use --controllers from pid,lqr,mpc" in capsys.readouterr().err
    assert main(["compare", "--controllers", "pid", "--longitudinal", "energy"]) == 2
    assert "unknown longitudinal loop 'energy'" in capsys.readouterr().err
    from fwctl.cli.campaign import TECS_FACTORY
    from fwctl.design.registry import make_controller

    ac = shipped_aircraft("cessna172")
    c = make_controller(TECS_FACTORY, ac, trim(ac, 55.0, altitude=1524.0))  # what each campaign task builds
    assert c.name == "pid+tecs"
    from fwctl.cli.campaign import TECS_FACTORIES, _controllers

    assert _controllers("pid, lqr,mpc", "compare", "tecs") == tuple(TECS_FACTORIES[k] for k in ("pid", "lqr", "mpc"))
    for k in ("lqr", "mpc"):
        assert make_controller(TECS_FACTORIES[k], ac, trim(ac, 55.0, altitude=1524.0)).name == f"{k}+tecs"
    # the comparison flies with one sample of computation delay: the LQR and MPC under TECS are designed for it
    from fwctl.cli.campaign import TECS_DELAYED_FACTORIES

    assert _controllers("lqr,mpc", "compare", "tecs", delayed=True) == tuple(TECS_DELAYED_FACTORIES[k]
                                                                              for k in ("lqr", "mpc"))  # fmt: skip
    lqr = make_controller(TECS_DELAYED_FACTORIES["lqr"], ac, trim(ac, 55.0, altitude=1524.0))
    assert lqr.inner.inner.gains.delay  # the guard, TECS, the LQR
    mpc = make_controller(TECS_DELAYED_FACTORIES["mpc"], ac, trim(ac, 55.0, altitude=1524.0))
    assert mpc.inner.inner.settings.delay_compensation
