"""Scheduled designs (issue 26 item 2): the PID's airspeed scaling and its gain table, the LQR interpolated on its
design grid, the ``--scheduled`` flag, the ``[design.schedule]`` table of the aircraft file and the comparison
report's envelope section."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from fwctl.cli import main
from fwctl.design import lqr_law, pid_law
from fwctl.design.airspeed_filter import AirspeedFilterSettings
from fwctl.design.analysis.blocks import pid_blocks
from fwctl.design.lqr import LQRController
from fwctl.design.pid import PIDController
from fwctl.design.pid_design import design_pid, pid_design_for
from fwctl.design.registry import grid_trim, make_controller
from fwctl.design.schedule import ScheduleGrid, hat_weights, schedule_grid
from fwctl.design.schedule_lqr import ScheduledLQRController, design_scheduled_lqr
from fwctl.design.schedule_pid import FrozenPIDController, design_point, design_table, violation
from fwctl.model.frames import SCALAR
from fwctl.model.linearize import linearize
from fwctl.model.params import AircraftFileError, aircraft_from_dict
from fwctl.model.state import NOBS, Obs, X
from fwctl.model.trim import trim
from fwctl.studies.envelope_margins import margin_point

RAW = AirspeedFilterSettings(omega=math.inf)  # the loops read the airspeed of the observation itself


@pytest.fixture(scope="module")
def aero_model(aerosonde):
    from fwctl.sim.harness import model_for

    return model_for(aerosonde)


@pytest.fixture(scope="module")
def cruise(aerosonde, aero_model):
    return grid_trim(aerosonde, aero_model, 25.0, 100.0)


@pytest.fixture(scope="module")
def pids(aerosonde, cruise):
    g = design_pid(aerosonde, cruise, dt=0.01)
    return (
        PIDController(aerosonde, cruise, g, 0.01, airspeed_filter=RAW, compiled=False),
        PIDController(aerosonde, cruise, g, 0.01, airspeed_filter=RAW, compiled=False, scheduled=True),
    )


@pytest.fixture(scope="module")
def sched_lqr(aerosonde, aero_model, cruise):
    return make_controller("lqr", aerosonde, cruise, model=aero_model, scheduled=True)


def _obs(tp, va=None):
    x = np.asarray(tp.x, dtype=float)
    y = np.zeros(NOBS)
    y[:12] = x
    y[Obs.VA] = float(np.linalg.norm(x[X.U : X.W + 1])) if va is None else va
    y[Obs.ALPHA] = math.atan2(x[X.W], x[X.U])
    return y


# -- PID -----------------------------------------------------------------------------------------------------------
def test_scheduled_pid_at_trim_airspeed_is_the_unscheduled_law(pids, cruise):
    """At V = V* (the airspeed read exactly V*) the scheduled law is the unscheduled one: 400 samples of perturbed
    observations and references, inputs equal to 1e-12 (they are equal to the last bit: the factors are 1.0)."""
    fixed, sched = pids
    rng = np.random.default_rng(0)
    y0 = _obs(cruise, va=cruise.Va)
    for c in (fixed, sched):
        c.reset()
    for k in range(400):
        y = y0.copy()
        y[[Obs.PHI, Obs.THETA, Obs.P, Obs.Q, Obs.R, Obs.BETA]] += rng.normal(0.0, 0.05, 6)
        y[Obs.PD] += rng.normal(0.0, 2.0)
        y[Obs.VA] = cruise.Va
        ref = np.array([100.0 + 5.0 * (k > 100), 0.3 * (k > 200), cruise.Va, 0.0])
        np.testing.assert_allclose(sched.step(k * 0.01, y, ref), fixed.step(k * 0.01, y, ref), rtol=0, atol=1e-12)


@pytest.mark.parametrize("va", [18.0, 30.0, 10.0])
def test_pid_scaling_factors(pids, cruise, aerosonde, aero_model, va):
    """The law's factors are V*/V and (V*/V)^2 (V clipped to the airspeed band [Va_min, Va_max]: 12 m/s for 10 m/s);
    linearized, every inner-loop gain of the scheduled law is the unscheduled one times (V*/V)^2, to 1e-12."""
    fixed, sched = pids
    v = min(max(va, aerosonde.limits.Va_min), aerosonde.limits.Va_max)
    k, k2 = pid_law.airspeed_scaling(va, sched.law_constants(), SCALAR)
    assert k == pytest.approx(cruise.Va / v, rel=1e-15) and k2 == pytest.approx((cruise.Va / v) ** 2, rel=1e-15)
    x = np.asarray(cruise.x, dtype=float).copy()
    x[X.U : X.W + 1] *= va / cruise.Va  # the operating point flown at va (same attitude): the law reads Va = va
    inner_f, inner_s = pid_blocks(fixed, x)[1], pid_blocks(sched, x)[1]
    for out in ("delta_e", "delta_a", "delta_r"):
        for inp in ("phi_c", "theta_c", "phi", "theta", "p", "q", "r"):
            i, j = inner_f.output_labels.index(out), inner_f.input_labels.index(inp)
            js = inner_s.input_labels.index(inp)
            assert inner_s.D[i, js] == pytest.approx(inner_f.D[i, j] * (cruise.Va / v) ** 2, rel=1e-12, abs=1e-15)
    assert "va" in inner_s.input_labels and "va" not in inner_f.input_labels  # the scaled feed-forward reads it


def test_pid_scaling_per_surface(aerosonde, cruise):
    """``scaled_surfaces=("aileron",)`` (``scale_elevator = false``, ``scale_rudder = false`` in [design.schedule])
    scales the roll loop only: at 18 m/s its gains are (25/18)^2 times the unscheduled ones, the pitch loop's and
    the yaw damper's unchanged (the rudder follows the aileron through the interconnect)."""
    g = design_pid(aerosonde, cruise, dt=0.01)
    fixed = PIDController(aerosonde, cruise, g, 0.01, airspeed_filter=RAW, compiled=False)
    roll = PIDController(aerosonde, cruise, g, 0.01, airspeed_filter=RAW, compiled=False, scheduled=True,
                         scaled_surfaces=("aileron",))  # fmt: skip
    x = np.asarray(cruise.x, dtype=float).copy()
    x[X.U : X.W + 1] *= 18.0 / 25.0
    bf, br = pid_blocks(fixed, x)[1], pid_blocks(roll, x)[1]

    def gain(b, out, inp):
        return b.D[b.output_labels.index(out), b.input_labels.index(inp)]

    assert gain(br, "delta_a", "phi_c") == pytest.approx(gain(bf, "delta_a", "phi_c") * (25.0 / 18.0) ** 2, rel=1e-12)
    assert gain(br, "delta_e", "theta_c") == gain(bf, "delta_e", "theta_c")
    yaw = [gain(b, "delta_r", "r") - g.k_ari * gain(b, "delta_a", "r") for b in (bf, br)]  # less the interconnect
    assert yaw[1] == pytest.approx(yaw[0], rel=1e-12)
    with pytest.raises(ValueError, match="unknown surface"):
        PIDController(aerosonde, cruise, g, 0.01, compiled=False, scheduled=True, scaled_surfaces=("flap",))


# -- LQR -----------------------------------------------------------------------------------------------------------
def test_lqr_at_a_grid_point_is_the_point_design(sched_lqr, aerosonde, aero_model):
    """Frozen at each grid point the schedule is that point's design (gains, trim, course loop exactly), and that
    design is the fixed LQR made at that point's trim."""
    s = sched_lqr.schedule
    assert s.grid == schedule_grid(aerosonde) and s.grid.va == (18.0, 21.5, 25.0, 30.0)
    for p, (va, h) in enumerate(s.grid.points):
        at = s.at(va, h)
        fixed = make_controller("lqr", aerosonde, grid_trim(aerosonde, aero_model, va, h), model=aero_model)
        for b, d, f in zip(at.blocks, s.designs[p].blocks, fixed.gains.blocks, strict=True):
            assert np.array_equal(b.K, d.K) and np.array_equal(b.T, d.T)
            np.testing.assert_array_equal(b.K, f.K)
        np.testing.assert_array_equal(
            lqr_law.constants(at, sched_lqr.airspeed_filter), lqr_law.constants(fixed.gains, fixed.airspeed_filter)
        )


def test_lqr_between_points_is_the_linear_interpolation(sched_lqr):
    """At 30 % of the way from 21.5 to 25 m/s the gains and trim are 0.7 / 0.3 of the two neighbours' (1e-12)."""
    s = sched_lqr.schedule
    va = 21.5 + 0.3 * 3.5
    assert hat_weights(va, s.grid.va) == pytest.approx([0.0, 0.7, 0.3, 0.0], abs=1e-14)
    at, d1, d2 = s.at(va, 100.0), s.designs[1], s.designs[2]
    for b, b1, b2 in zip(at.blocks, d1.blocks, d2.blocks, strict=True):
        np.testing.assert_allclose(b.K, 0.7 * b1.K + 0.3 * b2.K, rtol=0, atol=1e-12 * np.max(np.abs(b1.K)))
    np.testing.assert_allclose(at.u0, 0.7 * d1.u0 + 0.3 * d2.u0, rtol=0, atol=1e-12)
    assert at.course.w_chi == pytest.approx(0.7 * d1.course.w_chi + 0.3 * d2.course.w_chi, rel=1e-12)
    # outside the grid the end point's design holds
    assert np.array_equal(s.at(40.0, 100.0).blocks[0].K, s.designs[-1].blocks[0].K)


@pytest.mark.parametrize("va", [25.0, 23.05, 19.0])
def test_compiled_scheduled_law_flies_the_interpolation(sched_lqr, aero_model, va):
    """The compiled scheduled law at a condition (its scheduling variables started there) gives the inputs of the
    fixed law with the frozen gains there, over 50 samples (1e-10: the two sum the interpolation in other orders)."""
    tq = trim(aero_model, va, altitude=100.0)
    sched = ScheduledLQRController(sched_lqr.schedule, va, 100.0, compiled=True)
    y = _obs(tq)
    sched.reset()
    sched.step(0.0, y, np.array([100.0, 0.0, va, 0.0]))  # starts the scheduling variables at the observation
    vs, hs = sched.scheduling
    frozen = ScheduledLQRController(sched_lqr.schedule, va, 100.0).frozen(vs, hs)
    sched.reset()
    rng = np.random.default_rng(1)
    for k in range(50):
        yk = y.copy()
        yk[[Obs.PHI, Obs.THETA, Obs.Q, Obs.R]] += rng.normal(0.0, 0.01, 4)
        ref = np.array([102.0, 0.1, va + 1.0, 0.0])
        np.testing.assert_allclose(sched.step(k * 0.02, yk, ref), frozen.step(k * 0.02, yk, ref), rtol=0, atol=1e-10)
        if k == 0:
            assert sched.scheduling == pytest.approx((vs, hs), abs=1e-12)


def test_scheduling_variables_are_low_passed(sched_lqr, aero_model):
    """A 5 m/s jump of the airspeed (the airspeed filter off) moves the scheduling airspeed by 1 - exp(-dt / tau) of
    it per sample."""
    sched = ScheduledLQRController(sched_lqr.schedule, 25.0, 100.0, airspeed_filter=RAW)
    y = _obs(trim(aero_model, 25.0, altitude=100.0))
    ref = np.array([100.0, 0.0, 25.0, 0.0])
    sched.step(0.0, y, ref)
    v0 = sched.scheduling[0]
    y2 = y.copy()
    y2[X.U : X.W + 1] *= 30.0 / 25.0
    y2[Obs.VA] = 30.0
    sched.step(0.02, y2, ref)
    a = 1.0 - math.exp(-0.02 / sched.schedule.grid.tau)
    assert sched.scheduling[0] == pytest.approx(v0 + a * (30.0 - v0), rel=1e-9)


def test_scheduled_lqr_passes_where_the_cruise_design_fails(cessna):
    """The Cessna at 36 m/s (1524 m): the cruise LQR (55 m/s) misses the sideslip / yaw-rate damping requirement, the
    LQR scheduled on a two-point grid (38, 55 m/s) passes every requirement with a smaller Ms (measured 1.72 vs 1.31
    on the shipped grid)."""
    from fwctl.sim.harness import model_for

    m = model_for(cessna)
    cruise = grid_trim(cessna, m, 55.0, 1524.0)
    fixed = make_controller("lqr", cessna, cruise, model=m)
    grid = ScheduleGrid(va=(38.0, 55.0), altitude=(1524.0,))

    def design_at(va, h):
        tp = grid_trim(cessna, m, va, h)
        return make_controller("lqr", cessna, tp, model=m, lin=linearize(m, tp)).gains

    sched = design_scheduled_lqr(grid, design_at)
    design = (55.0, 1524.0, 0.0)
    a = margin_point(cessna, m, fixed, "lqr", 36.0, 1524.0, 0.0, design)
    b = margin_point(cessna, m, LQRController(sched.at(36.0, 1524.0), compiled=False), "lqr", 36.0, 1524.0, 0.0, design)
    assert not a.requirements_pass and any("sideslip" in f for f in a.failed)
    assert b.requirements_pass and b.Ms < a.Ms - 0.2 and b.min_disk_alpha > a.min_disk_alpha


# -- the flag and the file -----------------------------------------------------------------------------------------
def test_simulate_scheduled_airspeed_step_settles(capsys, tmp_path):
    """fwctl simulate --scheduled: the Aerosonde LQR from 18 to 30 m/s ends settled (measured: altitude RMS 0.74 m vs
    2.7 m of the LQR designed at 18 m/s, airspeed overshoot 0.4 % vs 9 %)."""
    sc = tmp_path / "step.toml"
    sc.write_text('name = "airspeed-18-30"\ndescription = "18 -> 30 m/s"\nduration = 40.0\n[wind]\n'
                  'turbulence = "none"\n[[reference]]\nchannel = "airspeed"\nkind = "step"\ntime = 1.0\n'
                  'delta = 12.0\n')  # fmt: skip
    rc = main(["simulate", "--aircraft", "aerosonde", "--controller", "lqr", "--scenario", str(sc), "--va", "18",
               "--scheduled", "--json"])  # fmt: skip
    out, err = capsys.readouterr()
    assert rc == 0, err
    d = json.loads(out)
    assert d["verdict"] == "settled", d["verdict_detail"]
    assert d["metrics"]["altitude"]["rms_error"] < 1.5


def test_scheduled_flag_rejects_a_controller_without_a_schedule(capsys):
    rc = main(["simulate", "--aircraft", "aerosonde", "--controller", "nmpc", "--scenario", "altitude-step",
               "--scheduled"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and "--scheduled" in err and "pid, lqr, mpc" in err


def _raw(name: str) -> dict:
    return tomllib.loads((resources.files("fwctl") / "data" / f"{name}.toml").read_text())


@pytest.mark.parametrize(("table", "field", "what"), [
    ({"va": [25.0, 18.0]}, "design.schedule.va", "increasing"),
    ({"altitude": "high"}, "design.schedule.altitude", "must be a list of numbers"),
    ({"tau": -1.0}, "design.schedule.tau", "positive"),
    ({"vas": [18.0]}, "design.schedule.vas", "unknown key"),
    ({"va": [0.0, 10.0]}, "design.schedule.va", "positive"),
    ({"scale_rudder": 1.0}, "design.schedule.scale_rudder", "true or false"),
    ({"pid": "tabel"}, "design.schedule.pid", "must be one of table, scaling"),
])  # fmt: skip
def test_schedule_errors_name_file_and_field(table, field, what):
    raw = _raw("aerosonde")
    raw["design"]["schedule"] = table
    with pytest.raises(AircraftFileError) as ei:
        schedule_grid(aircraft_from_dict(raw, "mine.toml"))
    assert "mine.toml" in str(ei.value) and field in str(ei.value) and what in str(ei.value)


def test_infeasible_grid_point_names_the_field(aerosonde, aero_model, cruise):
    ac = dataclasses.replace(aerosonde, design=dataclasses.replace(aerosonde.design, schedule=(("va", (12.0, 25.0)),)))
    with pytest.raises(AircraftFileError, match=r"aerosonde\.toml.*design\.schedule\.va.*va = 12 m/s"):
        make_controller("lqr", ac, cruise, model=aero_model, scheduled=True)


def test_pid_scaling_kept_by_the_schedule_table(aerosonde, aero_model, cruise):
    """``pid = "scaling"`` in ``[design.schedule]``: the scheduled PID is the cruise design with its inner loops scaled
    by the airspeed (no grid); the default is the gain table."""
    assert schedule_grid(aerosonde).pid == "table"
    ac = dataclasses.replace(aerosonde, design=dataclasses.replace(aerosonde.design, schedule=(("pid", "scaling"),)))
    c = make_controller("pid", ac, cruise, model=aero_model, scheduled=True)
    assert type(c) is PIDController and c.scheduled and c.scaled_surfaces == ("elevator", "aileron", "rudder")


def test_default_grid_without_a_schedule_table(aerosonde):
    raw = _raw("aerosonde")
    del raw["design"]["schedule"]
    g = schedule_grid(aircraft_from_dict(raw, "x.toml"))
    assert g.va == pytest.approx([18.0, 21.5, 25.0, 30.0]) and g.altitude == (100.0,) and g.tau == 1.0
    assert len(g.midpoints()) == 3


def test_analyze_envelope_side_by_side(capsys, tmp_path):
    """fwctl analyze --envelope --scheduled: the scheduled and the fixed cruise design at the grid points and the
    midpoints between the design points (Aerosonde LQR on 18, 25 and 30 m/s: 3 points and the 3 midpoints of its
    grid 18, 21.5, 25, 30 that are not on it)."""
    rc = main(["analyze", "--aircraft", "aerosonde", "--controller", "lqr", "--scheduled", "--envelope", "--va",
               "18:30:3", "--altitude", "100", "--no-sensitivity", "--workers", "1", "--json", "--plot",
               str(tmp_path)])  # fmt: skip
    out, err = capsys.readouterr()
    assert rc == 0, err
    d = json.loads(out)
    pts = d["points"]
    assert [(p["va"], p["midpoint"]) for p in pts] == [(18.0, False), (24.0, False), (30.0, False), (19.75, True),
                                                       (23.25, True), (27.5, True)]  # fmt: skip
    for p in pts:
        assert set(p) >= {"va", "altitude", "design_point", "requirements_pass", "min_disk_alpha", "Ms", "fixed"}
        assert p["requirements_pass"] and p["fixed"]["requirements_pass"]
    assert [p["design_point"] for p in pts[:3]] == [True, False, True]
    # off cruise the scheduled design keeps Ms lower than the cruise design (measured 1.27 vs 1.31 at 18 m/s with the
    # derived rudder weight, 0.121 rad; 1.27 vs 1.39 with the hand design's 0.1 rad)
    assert pts[0]["Ms"] < pts[0]["fixed"]["Ms"] - 0.03 and pts[2]["Ms"] < pts[2]["fixed"]["Ms"] - 0.03
    assert d["envelope"]["passed_scheduled"] == 6 and d["scheduled"]["analysed_at"]["va"] == 25.0
    assert sorted(p.rsplit("/", 1)[-1] for p in d["envelope"]["figures"]) == [
        "aerosonde_envelope_margins_lqr-scheduled.png",
        "aerosonde_envelope_margins_lqr.png",
    ]  # the margin maps
    rc = main(["analyze", "--aircraft", "aerosonde", "--controller", "lqr", "--va", "18:30:3"])
    assert rc == 2 and "needs --envelope" in capsys.readouterr().err


# -- MPC -----------------------------------------------------------------------------------------------------------
class _Recorder:
    """A controller flown through the harness with its active grid point recorded after every step."""

    name = "mpc"

    def __init__(self, inner):
        self.inner, self.dt, self.active, self.u = inner, inner.dt, [], []

    def reset(self, t0=0.0):
        self.inner.reset(t0)

    def step(self, t, y, ref):
        u = self.inner.step(t, y, ref)
        self.active.append(self.inner.active)
        self.u.append(u.copy())
        return u

    def stats(self):
        return self.inner.stats()


def test_scheduled_mpc_switches_bumplessly(aerosonde, aero_model, tmp_path):
    """The Aerosonde MPC from 18 to 30 m/s: the scheduled MPC moves through the grid points 18 -> 21.5 -> 25 -> 30
    m/s, its command does not jump at a switch (the blend: measured at most 0.007 rad from the sample before, where
    handing the state over alone jumped the elevator by 0.093 rad), and it ends settled with less altitude error
    than the MPC designed at 18 m/s (measured RMS 1.50 vs 4.70 m, airspeed overshoot 0.8 vs 13 %)."""
    from fwctl.sim.harness import run
    from fwctl.sim.metrics import compute_metrics
    from fwctl.sim.scenario import load_scenario
    from fwctl.sim.scenario_file import StartOverride

    sc_file = tmp_path / "step.toml"
    sc_file.write_text('name = "s"\ndescription = "18 -> 30 m/s"\nduration = 40.0\n[wind]\nturbulence = "none"\n'
                       '[[reference]]\nchannel = "airspeed"\nkind = "step"\ntime = 1.0\ndelta = 12.0\n')  # fmt: skip
    sc = load_scenario(str(sc_file), aerosonde, start=StartOverride(18.0, None, None))
    rec = _Recorder(make_controller("mpc", aerosonde, sc.trim, model=aero_model, scheduled=True))
    tr = run(sc, rec)
    fixed = run(sc, make_controller("mpc", aerosonde, sc.trim, model=aero_model))
    act = np.array(rec.active)
    assert [int(k) for k in act[np.r_[True, np.diff(act) != 0]]] == [0, 1, 2, 3]
    du = np.max(np.abs(np.diff(np.array(rec.u), axis=0)), axis=1)
    at_switch = np.flatnonzero(np.diff(act) != 0)  # du[i]: from the sample before the switch to the switch's
    assert np.all(du[at_switch] < 0.01)
    from fwctl.sim.verdict import judge

    m_s, m_f = compute_metrics(tr), compute_metrics(fixed)
    assert judge(tr).verdict == "settled"
    assert m_s["altitude"]["rms_error"] < 0.5 * m_f["altitude"]["rms_error"]


def test_scheduled_mpc_frozen_is_the_nearest_design(aerosonde, aero_model, cruise):
    s = make_controller("mpc", aerosonde, cruise, model=aero_model, scheduled=True)
    assert s.active == 2 and s.frozen(19.0, 100.0) is s.designs[0] and s.frozen(28.0, 500.0) is s.designs[3]
    assert s.frozen(23.0, 100.0) is s.designs[1] and s.frozen(23.5, 100.0) is s.designs[2]


def test_tune_evaluates_the_scheduled_lqr_at_each_grid_point(sched_lqr, aerosonde, aero_model):
    """``fwctl tune --scheduled``: a grid plant (``Plant.condition``) is flown by the schedule frozen there, and a
    re-design changes the weights at every grid point (the point's airspeed-scaled weights with the change)."""
    import dataclasses as dc

    from fwctl.design.registry import linear_weights
    from fwctl.design.tuning.objective import Plant, loop_values
    from fwctl.design.tuning.requirements import load_requirements

    tq = grid_trim(aerosonde, aero_model, 18.0, 100.0)
    lin = linearize(aero_model, tq)
    req = load_requirements(aerosonde)
    goals = [
        g
        for g in req.expand(
            {"margin": ("delta_e", "delta_a"), "actuator": ("delta_e",), "cascade": (), "reference": ()}
        )
        if g.name.startswith(("phase_margin", "gain_margin", "Ms"))
    ]
    kw = {"compute_delay": False, "steps": req.steps}
    via_plant = loop_values(sched_lqr, Plant("grid", aerosonde, lin, (18.0, 100.0)), goals, **kw)
    frozen = loop_values(sched_lqr.frozen(18.0, 100.0), Plant("grid", aerosonde, lin), goals, **kw)
    cruise_design = loop_values(sched_lqr, Plant("grid", aerosonde, lin), goals, **kw)
    assert via_plant[0]["Ms"] != cruise_design[0]["Ms"]  # (the schedule frozen at cruise differs there)
    assert via_plant == frozen
    new = sched_lqr.redesigned({"delta_e": 0.2})
    for (va, _h), d in zip(new.schedule.grid.points, new.schedule.designs, strict=True):
        assert d.weights == dc.replace(linear_weights(aerosonde, "lqr", va), delta_e=0.2)
    assert not np.array_equal(new.schedule.designs[0].blocks[0].K, sched_lqr.schedule.designs[0].blocks[0].K)


def test_a_design_file_carries_a_schedule_grid(tmp_path):
    """`--design FILE` may hold [design.schedule] with its grids (lists of numbers); a list with anything else, or a
    list in another section, is an error naming the file and the field."""
    from fwctl.design.tuning.design_file import DesignFileError, read_design_file

    good = tmp_path / "grid.toml"
    good.write_text("[design.schedule]\nva = [18.0, 25, 30.0]\naltitude = [100.0]\n")
    assert read_design_file(good)["schedule"] == {"va": [18.0, 25, 30.0], "altitude": [100.0]}
    for text, field in (("[design.schedule]\nva = [18.0, \"fast\"]\n", "design.schedule.va"),
                        ("[design.schedule]\nva = [18.0, true]\n", "design.schedule.va"),
                        ("[design.lqr]\nbank = [0.1]\n", "design.lqr.bank")):  # fmt: skip
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(DesignFileError, match=field.replace(".", r"\.")):
            read_design_file(bad)


# -- the PID gain table --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pid_table(aerosonde, aero_model):
    """The gain-table PID on a two-point grid, 21.5 and 25 m/s (both pass with the aircraft's own choices), its points
    designed in two forked processes."""
    grid = ScheduleGrid(va=(21.5, 25.0), altitude=(100.0,))
    return design_table(aerosonde, aero_model, grid, 0.01, pid_design_for(aerosonde), grid_trim, RAW, workers=2)


def test_pid_table_at_a_grid_point_is_the_point_design(pid_table, aerosonde, aero_model):
    """At each grid point the table's constants are those of the fixed PID designed at that point's trim, exactly
    (but the unused trim airspeed of the airspeed scaling, shared, and the table's climb-rate feed-forward, the
    trims' slope there), and that design meets analyze's requirements there with the aircraft's own choices (no
    back-off)."""
    from fwctl.design.climb_feedforward import climb_throttle_gain

    for p, (va, h) in zip(pid_table.points, pid_table.grid.points, strict=True):
        tp = grid_trim(aerosonde, aero_model, va, h)
        fixed = PIDController(aerosonde, tp, design_pid(aerosonde, tp, dt=0.01), 0.01, airspeed_filter=RAW,
                              compiled=False)  # fmt: skip
        assert p.requirements_pass and p.changes == {} and p.failed == ()
        c, cf = pid_table.constants_at(va, h), fixed.law_constants()
        assert c["sched_e"] == c["sched_a"] == c["sched_r"] == 0.0  # no airspeed scaling: its va_trim unused
        skip = ("va_trim", "ff_t_hdot")
        assert {k: v for k, v in c.items() if k not in skip} == {k: v for k, v in cf.items() if k not in skip}
        assert cf["ff_t_hdot"] == 0.0 and c["ff_t_hdot"] == climb_throttle_gain(aero_model, va, h) > 0.0
        assert pid_table.gains_at(va, h) == p.gains
    assert pid_table.passed() == 2


def test_pid_table_between_points_is_the_linear_interpolation(pid_table):
    """At 30 % of the way from 21.5 to 25 m/s every interpolated constant is 0.7 / 0.3 of the two points' (1e-12),
    the shared ones (limits, sample period, switches) the first point's; outside the grid the end point's hold."""
    va = 21.5 + 0.3 * 3.5
    c, (p1, p2) = pid_table.constants_at(va, 100.0), pid_table.points
    c1, c2 = p1.constants, p2.constants
    assert any(c1[k] != c2[k] for k in pid_law.INTERPOLATED)  # the two designs differ
    for k in pid_law.INTERPOLATED:
        assert c[k] == pytest.approx(0.7 * c1[k] + 0.3 * c2[k], rel=1e-12, abs=1e-15), k
    for k in pid_law.SHARED:
        assert c[k] == c1[k], k
    g = pid_table.gains_at(va, 100.0)
    assert g.kp_theta == pytest.approx(0.7 * p1.gains.kp_theta + 0.3 * p2.gains.kp_theta, rel=1e-12)
    hi, lo = pid_table.constants_at(40.0, 100.0), pid_table.constants_at(10.0, 500.0)
    assert all(hi[k] == c2[k] for k in pid_law.INTERPOLATED) and lo == c1


@pytest.mark.parametrize("va", [25.0, 23.05])
def test_compiled_pid_table_flies_the_interpolation(pid_table, aerosonde, aero_model, va):
    """The compiled gain-table law at a condition (its scheduling variables started there) gives the inputs of the
    fixed law with the constants frozen there, over 50 samples (1e-10), and a copy made mid-run continues alike."""
    import copy

    from fwctl.design.schedule_pid import ScheduledPIDController

    tq = trim(aero_model, va, altitude=100.0)
    sched = ScheduledPIDController(aerosonde, tq, pid_table, airspeed_filter=RAW, compiled=True)
    y, ref = _obs(tq), np.array([102.0, 0.1, va + 1.0, 0.0])
    sched.step(0.0, y, ref)  # starts the scheduling variables at the observation
    vs, hs = sched.scheduling
    assert (vs, hs) == pytest.approx((va, 100.0), abs=1e-9)
    frozen = sched.frozen(vs, hs)
    sched.reset()
    rng = np.random.default_rng(1)
    for k in range(50):
        yk = y.copy()
        yk[[Obs.PHI, Obs.THETA, Obs.Q, Obs.R]] += rng.normal(0.0, 0.01, 4)
        np.testing.assert_allclose(sched.step(k * 0.01, yk, ref), frozen.step(k * 0.01, yk, ref), rtol=0, atol=1e-10)
    twin = copy.deepcopy(sched)
    for k in range(50, 54):
        np.testing.assert_array_equal(twin.step(k * 0.01, y, ref), sched.step(k * 0.01, y, ref))
    assert sched.state.steps == 54 and sched.scheduling == pytest.approx((vs, hs), abs=1e-9)
    sched.set_course_prefilter(False)  # off at every point of the table, as for the fixed law
    frozen.set_course_prefilter(False)
    sched.reset()
    frozen.reset()
    for k in range(5):
        np.testing.assert_allclose(sched.step(k * 0.01, y, ref), frozen.step(k * 0.01, y, ref), rtol=0, atol=1e-10)


def test_pid_table_scheduling_variables_are_low_passed(pid_table, aerosonde, aero_model):
    """A 3 m/s jump of the airspeed (the airspeed filter off) moves the scheduling airspeed by 1 - exp(-dt / tau) of
    it per sample; a 20 m climb the scheduling altitude likewise."""
    from fwctl.design.schedule_pid import ScheduledPIDController

    tq = trim(aero_model, 22.0, altitude=100.0)
    sched = ScheduledPIDController(aerosonde, tq, pid_table, airspeed_filter=RAW, compiled=False)
    y, ref = _obs(tq), np.array([100.0, 0.0, 22.0, 0.0])
    sched.step(0.0, y, ref)
    v0, h0 = sched.scheduling
    y2 = y.copy()
    y2[Obs.VA], y2[Obs.PD] = 25.0, y[Obs.PD] - 20.0
    sched.step(0.01, y2, ref)
    a = 1.0 - math.exp(-0.01 / pid_table.grid.tau)
    assert sched.scheduling == pytest.approx((v0 + a * 3.0, h0 + a * 20.0), rel=1e-12)


def test_scheduled_pid_passes_where_the_cruise_design_fails(aerosonde, aero_model, cruise):
    """The Aerosonde at 18 m/s: the cruise PID (25 m/s) misses the phase margin at the altitude cascade's break point
    (and, before the shipped PID became its derivation's result, Ms <= 2: measured 2.15, now 1.97); the point's own
    design is re-designed with a 0.3 x pitch-error saturation
    (e_theta_max, more pitch gain near stall), which passes (measured Ms 1.63). At 30 m/s the point's own design
    needs 25 % more gain margin in the inner loops (gm_inner 2.5)."""
    tp = grid_trim(aerosonde, aero_model, 18.0, 100.0)
    pd = design_point(aerosonde, tp, linearize(aero_model, tp), 0.01, pid_design_for(aerosonde))
    assert pd.requirements_pass and pd.changes == {"e_theta_max": 0.3}
    fixed = make_controller("pid", aerosonde, cruise, model=aero_model)
    design = (25.0, 100.0, 0.0)
    a = margin_point(aerosonde, aero_model, fixed, "pid", 18.0, 100.0, 0.0, design, True)
    frozen = FrozenPIDController(aerosonde, tp, pd.gains, pd.constants, compiled=False)
    b = margin_point(aerosonde, aero_model, frozen, "pid", 18.0, 100.0, 0.0, design, True)
    assert not a.requirements_pass and set(a.failed) == {"phase_margin_deg theta_c"} and a.Ms > 1.9
    assert b.requirements_pass and b.Ms < 1.8 < a.Ms
    tp30 = grid_trim(aerosonde, aero_model, 30.0, 100.0)
    assert design_point(aerosonde, tp30, linearize(aero_model, tp30), 0.01, pid_design_for(aerosonde)).changes == {
        "gm_inner": 1.25}


def test_pitch_bandwidth_does_not_jump_with_altitude(cessna, cessna_model):
    """The altitude loop's crossover is the pitch loop's bandwidth over the separation: the Cessna's PD pitch loop at
    55 m/s tracks with a gain plateau near -3 dB (0.72 at 1524 m, 0.68 at 3000 m), where the -3 dB frequency alone
    jumped from 7.4 to 2.4 rad/s and took the altitude crossover from 1.02 to 0.40 rad/s (the 3000 m points then
    slowed their airspeed loops to pass). Measured now: 1.02 and 0.89 rad/s; the pitch crossover is 6.1 rad/s at
    both."""
    lo, hi = (design_pid(cessna, grid_trim(cessna, cessna_model, 55.0, h), dt=0.01) for h in (1524.0, 3000.0))
    assert lo.wc["theta"] == pytest.approx(hi.wc["theta"], rel=0.02)
    assert hi.wc["h"] > 0.8 * lo.wc["h"]
    assert hi.wb["theta"] > 0.6 * lo.wb["theta"]


def test_inner_bandwidth_choice_is_checked_and_changes_only_where_chosen(aerosonde, cruise):
    """``inner_bandwidth`` names its valid values; "lag-bounded" at the Aerosonde's cruise (whose -3 dB pitch
    bandwidth, 2.27 rad/s, is its plateau's start) would raise the pitch bandwidth past the crossover, so the shipped
    Aerosonde design keeps the default."""
    from fwctl.design.pid_design import PIDDesign

    with pytest.raises(ValueError, match="inner_bandwidth"):
        PIDDesign(inner_bandwidth="3dB")
    assert pid_design_for(aerosonde).inner_bandwidth == "-3dB"
    base = design_pid(aerosonde, cruise, dt=0.01)
    lag = design_pid(aerosonde, cruise, dataclasses.replace(pid_design_for(aerosonde), inner_bandwidth="lag-bounded"),
                     dt=0.01)  # fmt: skip
    assert lag.wb["theta"] > 2.0 * base.wb["theta"]
    assert lag.wb["phi"] == pytest.approx(base.wb["phi"])


def test_violation_measures_the_missed_requirements():
    """0 when all pass; |value - limit| / |limit| summed over the failed ones (an Ms of 2.5 against 2: 0.25; a phase
    margin of 30 deg against 45: 1/3)."""
    from types import SimpleNamespace as N

    assert violation([]) == 0.0
    assert violation([N(value=2.5, limit=2.0), N(value=-30.0, limit=45.0)]) == pytest.approx(0.25 + 1.0 / 3.0)
    assert violation([N(value=math.nan, limit=2.0)]) == 1.0


# -- the report's envelope section ---------------------------------------------------------------------------------
def _mp(va, h, ok, ms):
    from fwctl.studies.envelope_margins import MarginPoint

    return MarginPoint(va, h, 0.0, False, True, requirements_pass=ok, failed=() if ok else ("Ms",), Ms=ms,
                       min_disk_alpha=0.5)  # fmt: skip


def test_envelope_margin_map_shows_where_the_fixed_design_fails():
    """The map's cells hold both designs' verdicts and Ms; the summary row counts them and names where the fixed
    design fails (a hand-made two-point grid with one midpoint)."""
    from fwctl.reports.envelope import margin_map, summary_rows
    from fwctl.studies.schedule_margins import ScheduleMargins, SchedulePoint

    grid = ScheduleGrid(va=(20.0, 30.0), altitude=(100.0,))
    pts = (
        SchedulePoint(20.0, 100.0, True, False, _mp(20.0, 100.0, True, 1.61), _mp(20.0, 100.0, False, 2.12)),
        SchedulePoint(30.0, 100.0, True, False, _mp(30.0, 100.0, True, 1.87), _mp(30.0, 100.0, True, 1.95)),
        SchedulePoint(25.0, 100.0, False, True, _mp(25.0, 100.0, True, 1.7), _mp(25.0, 100.0, False, 2.03)),
    )
    sm = ScheduleMargins("plane", "pid", grid, (30.0, 100.0), pts, (20.0, 30.0), (100.0,), True)
    md = "\n".join(margin_map(sm))
    assert "| h \\ Va | 20 | 30 |" in md and "| 100 | ok 1.61 / **FAIL** 2.12 | ok 1.87 / ok 1.95 |" in md
    assert "25 / 100: ok 1.70 / **FAIL** 2.03" in md
    rows = summary_rows([sm])
    assert rows[2] == "| pid | 3 | 3 | 1 | 20 / 100, 1 midpoint | nowhere |"


def test_envelope_section_of_the_scheduled_lqr(aerosonde):
    """The section on the Aerosonde's design grid with its midpoints (4 points and 3 midpoints): the scheduled LQR
    passes at all 7 conditions (measured, README), the NMPC is named as not analysed."""
    from fwctl.reports.envelope import ENVELOPE_HEADING, envelope_section

    md = "\n".join(envelope_section([aerosonde], ("lqr", "nmpc"), workers=1, midpoints=True))
    assert f"### {ENVELOPE_HEADING}" in md and "Not analysed (no scheduled design): nmpc." in md
    assert "(Va 18, 21.5, 25, 30 m/s x h 100 m)" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| lqr |"))
    assert row.startswith("| lqr | 7 | 7 |") and row.endswith("| nowhere |")
    assert "lqr: scheduled / fixed design" in md and "| 100 | ok " in md
