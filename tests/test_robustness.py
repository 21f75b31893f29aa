"""Robustness study and report (fwctl.studies.robustness, fwctl.reports.robustness): margins on the Monte-Carlo
perturbation set, and the linear closed loop beside the nonlinear flight."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.reports.robustness import robustness_table
from fwctl.studies.robustness import linear_vs_nonlinear, perturbed_margins

SMALL_STEP = """
name = "small-altitude-step"
duration = 20.0
[wind]
turbulence = "none"
[[reference]]
channel = "altitude"
kind = "step"
time = 1.0
delta = 1.0
"""


def test_zero_spread_reproduces_the_nominal_margins(aerosonde):
    r = perturbed_margins(aerosonde, ("lqr",), 2, seed=3, spread=0.0)
    c = r.controllers["lqr"]
    assert [x["run_id"] for x in c.runs] == ["run000000", "run000001"]
    for row in c.runs:
        for k in ("Ms", "simultaneous_alpha", "min_abs_phase_margin_deg", "min_delay_margin_s"):
            assert row[k] == pytest.approx(c.nominal[k], rel=1e-7), k
    assert c.stable_fraction == 1.0


def test_perturbed_set_summary(aerosonde):
    r = perturbed_margins(aerosonde, ("pid", "lqr", "nmpc"), 3, seed=0)
    assert set(r.controllers) == {"pid", "lqr"}  # no linear model: skipped
    assert r.perturbed[-5:] == ("mass", "inertia_Sx", "inertia_Sy", "inertia_Sz", "cg_mac_shift")
    assert "CL_alpha" in r.perturbed
    assert "force_axes" not in r.perturbed and "Cm_q_length" not in r.perturbed  # options, not coefficients
    for c in r.controllers.values():
        s = c.summary["Ms"]
        vals = [x["Ms"] for x in c.runs]
        assert s.worst == max(vals) and s.p05 <= s.median <= s.p95
        assert len({round(v, 9) for v in vals}) == 3  # each draw is a different aircraft
    lines = robustness_table(r)
    assert any(line.startswith("| lqr | Ms |") for line in lines)
    assert "the inertia (mass distribution) within +-10 %, the CG within +-5.0 % of the MAC" in lines[0]
    doc = json.loads(json.dumps(r.to_json(), allow_nan=False))
    assert doc["controllers"]["lqr"]["summary"]["Ms"]["worst"] == r.controllers["lqr"].summary["Ms"].worst
    assert list(doc) == ["aircraft", "condition", "runs", "seed", "spread", "compute_delay", "perturbed", "controllers"]


def test_linear_prediction_matches_the_nonlinear_flight_for_a_small_step(aerosonde, tmp_path):
    """A 1 m altitude step stays inside the LQR's error clip and the aircraft's linear range: the linear closed loop
    predicts the nonlinear 6-DOF flight to within 0.5 % of the step (measured 0.11 %; the 20 m standard step does
    not: the clip acts). With one sample of computation delay in the harness, the delayed linear loop predicts the
    delayed flight as well, and the delay itself moves the flight by more than that (measured 0.55 %). With the
    Aerosonde's servos in both loops the prediction is within 0.24 % without and 0.25 % with the delay (0.11 % for
    the airframe alone)."""
    f = tmp_path / "small.toml"
    f.write_text(SMALL_STEP)
    r = linear_vs_nonlinear(aerosonde, "lqr", str(f))
    alt = r.channels["altitude"]
    assert alt.step == 1.0
    assert alt.max_difference < 0.005 * alt.step
    assert r.channels["airspeed"].max_difference < 0.01
    rd = linear_vs_nonlinear(aerosonde, "lqr", str(f), compute_delay=True)
    alt_d = rd.channels["altitude"]
    assert alt_d.max_difference < 0.003
    assert np.abs(alt_d.nonlinear - alt.nonlinear).max() > 2 * alt_d.max_difference
    doc = json.loads(json.dumps(rd.to_json(), allow_nan=False))
    assert len(doc["t"]) == len(doc["channels"]["altitude"]["linear"]) == len(rd.t)
    with pytest.raises(ValueError, match="no linear model for controller 'mpc-cvxpy'"):
        linear_vs_nonlinear(aerosonde, "mpc-cvxpy")


def test_x8_loop_has_its_actuator_dynamics(tmp_path):
    """The X8's second-order elevons and throttle lag (its file's [actuators]) are part of the analysed plant: the
    airframe block is the one linearization, the actuator poles are the file's, the missing rudder is no loop,
    and the linear loop predicts the flown small step (which integrates those actuators) within 2 %."""
    import math

    from fwctl.design.analysis.loops import actuator_linearization
    from fwctl.model.linearize import linearize
    from fwctl.model.trim import trim

    ac = shipped_aircraft("x8")
    lin = linearize(ac, trim(ac, ac.cruise.Va, altitude=ac.cruise.altitude))
    A, B, names = actuator_linearization(ac, lin)
    np.testing.assert_allclose(A[:12, :12], lin.A, atol=1e-12)
    spec = ac.actuators
    w0, z = spec.omega0, spec.zeta
    expect = sorted([-z * w0 + w0 * math.sqrt(z * z - 1), -z * w0 - w0 * math.sqrt(z * z - 1)] * 2
                    + [-1.0 / spec.throttle_tau])  # fmt: skip
    np.testing.assert_allclose(sorted(np.linalg.eigvals(A[12:, 12:]).real), expect, rtol=1e-9)
    assert names == ("act_s0", "act_s1", "act_throttle", "act_s0_rate", "act_s1_rate")
    f = tmp_path / "small.toml"
    f.write_text(SMALL_STEP)
    r = linear_vs_nonlinear(ac, "lqr", str(f))
    assert not r.diverged and r.channels["altitude"].max_difference < 0.02


class _StateFeedback:
    """A user's static state feedback ``du = -K dx`` on the ten plant states (pn, pe dropped), for the analysis only."""

    name = "state-feedback"

    def __init__(self, K: np.ndarray, dt: float) -> None:
        self.K, self.dt = K, dt

    def reset(self, t0: float = 0.0) -> None:
        """Nothing to reset: no state."""

    def linear_blocks(self, x_op):
        import control

        from fwctl.design.analysis.loops import ACTUATORS, PLANT_STATES

        return control.ss(np.zeros((0, 0)), np.zeros((0, 10)), np.zeros((4, 0)), -self.K, self.dt,
                          inputs=list(PLANT_STATES), outputs=list(ACTUATORS), name="sfb")  # fmt: skip


def test_stable_fraction_counts_the_unstable_draws(aerosonde):
    """A deliberately fragile design: a discrete LQR (Q = I, R = 0.01 I, dt 0.05 s, on the ZOH model computed here
    with scipy) with its gain raised to 85 % of its upper gain margin, so that 30 % aerodynamic spread makes some
    closed loops unstable. The study's per-draw ``stable`` flags and ``stable_fraction`` must equal the count made
    here from the eigenvalues of Ad - Bd K of each perturbed aircraft (seed 1, 24 draws: measured 18 stable, the
    spectral radii of the two sets apart: < 0.991 and > 1.02, so no rounding decides a draw)."""
    aerosonde = dataclasses.replace(aerosonde, actuators=None)  # Ad - Bd K here is the airframe's, without servos
    import scipy.linalg

    from fwctl.design.analysis.loops import PLANT_STATES
    from fwctl.model.linearize import linearize
    from fwctl.model.perturb import aero_fields, perturbation, perturbed_aircraft
    from fwctl.model.state import STATE_NAMES
    from fwctl.model.trim import trim
    from fwctl.studies.campaign_run import draw_specs
    from fwctl.studies.robustness import design_point

    dt, spread, runs, seed = 0.05, 0.30, 24, 1
    keep = [STATE_NAMES.index(n) for n in PLANT_STATES]

    def zoh(lin):
        A, B = np.asarray(lin.A)[np.ix_(keep, keep)], np.asarray(lin.B)[keep]
        M = np.zeros((14, 14))
        M[:10, :10], M[:10, 10:] = A * dt, B * dt
        E = scipy.linalg.expm(M)
        return E[:10, :10], E[:10, 10:]

    def radius(Ad, Bd, K):
        return float(np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))))

    dp = design_point(aerosonde)
    Ad, Bd = zoh(dp.lin)
    R = 0.01 * np.eye(4)
    P = scipy.linalg.solve_discrete_are(Ad, Bd, np.eye(10), R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    c = np.linspace(1.0, 10.0, 361)
    c_max = c[np.argmax([radius(Ad, Bd, ci * K) >= 1.0 for ci in c])]
    K = 0.85 * c_max * K
    assert radius(Ad, Bd, K) < 0.99  # nominally stable
    expect = []
    for spec in draw_specs(runs, seed, perturbation(spread, aero_fields(aerosonde), ("aero",))):
        p = perturbed_aircraft(aerosonde, spec.params)
        rho = radius(*zoh(linearize(p, trim(p, dp.trim.Va, altitude=dp.trim.altitude))), K)
        assert abs(rho - 1.0) > 0.005, rho  # clear of the boundary
        expect.append(rho < 1.0)
    assert 0 < sum(expect) < runs  # stable and unstable draws both
    r = perturbed_margins(aerosonde, ("state-feedback",), runs, seed=seed, spread=spread, perturb=("aero",),
                          designs={"state-feedback": _StateFeedback(K, dt)})  # fmt: skip
    cm = r.controllers["state-feedback"]
    assert cm.trim_failures == 0 and cm.nominal["stable"]
    assert [row["stable"] for row in cm.runs] == expect
    assert cm.stable_fraction == sum(expect) / runs
    assert cm.requirements_fraction <= cm.stable_fraction
