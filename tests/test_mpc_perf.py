"""Performance gates of the OSQP MPC: a time ratio measured in the same run, and iteration counts.

The gates replay one recorded closed-loop transient of the linear Cessna (altitude + course + airspeed step,
full model, N = 30), so every solver sees the same sequence of problems. Only the OSQP / cvxpy gate reads a
clock (marked ``perf``: the two solvers alternate problem by problem, so a load burst hits both alike, and the
ratio's margin is 2.5x; ~4 s, kept in the default suite); the iteration counts are deterministic.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from fwctl.bench.mpc import default_settings, record_transient, replay, replay_lockstep
from fwctl.design.linear_common import load_seed001_plant
from fwctl.design.mpc import LinearMPC
from fwctl.design.mpc_cvxpy import CvxpyMPC

TABLE = Path(__file__).parent / "reference" / "cessna172_seed001_AB.toml"


@pytest.fixture(scope="module")
def transient():
    lin = load_seed001_plant(TABLE)
    st = dataclasses.replace(default_settings(lin), model="full", N=30, qp_solver="osqp")  # OSQP's warm start
    return lin, st, record_transient(lin, st, steps=160)


@pytest.mark.perf
def test_osqp_mpc_is_5x_faster_than_cvxpy_twin(transient):
    lin, st, problems = transient
    o = st.osqp
    twin = CvxpyMPC(lin, st, solver="OSQP",
                    solver_options={"eps_abs": o.eps_abs, "eps_rel": o.eps_rel, "max_iter": o.max_iter})
    replay(twin, problems[:1])  # one-off compilation of the parametrized problem is not a per-step cost
    # interleaved solves of the same problems, so that load bursts hit both alike
    (t_osqp, _, fb), (t_cvx, _, _) = replay_lockstep([LinearMPC(lin, st), twin], problems)
    # the cvxpy time includes its per-solve parameter canonicalization (what a cvxpy user pays);
    # measured ratio ~12-15, the gate asks for 5 to stay robust against load on a shared machine
    ratio = float(np.median(t_cvx)) / float(np.median(t_osqp))
    assert ratio >= 5.0, f"OSQP {np.median(t_osqp) * 1e3:.3f} ms vs cvxpy {np.median(t_cvx) * 1e3:.3f} ms"
    assert fb == 0


def test_warm_start_needs_fewer_iterations_than_cold(transient):
    lin, st, problems = transient
    _, it_warm, _ = replay(LinearMPC(lin, st), problems)
    cold = dataclasses.replace(st, osqp=dataclasses.replace(st.osqp, warm_start=False))
    _, it_cold, _ = replay(LinearMPC(lin, cold), problems)
    # iteration counts are deterministic (fixed adaptive-rho interval); measured median 3 vs 30.
    # check_termination = 3 is what lets warm starting show: with OSQP's default 25 a warm solve still
    # costs at least 25 iterations.
    assert np.median(it_warm) < np.median(it_cold)
    assert np.median(it_warm) <= 0.5 * np.median(it_cold)


def test_warm_solves_have_a_short_tail(transient):
    # the p99 solve time is set by the longest warm solves (the reference step and the manoeuvre after
    # it): their iterations, deterministic, against a cold solve of the same problems. Measured p99 9
    # and max 33 warm vs median 30 cold (rho 0.1, alpha 1.4, no duality-gap check) with the former generic
    # +-25 deg limits; with the Cessna's own envelope (aileron 20 deg, rudder 17 deg, throttle 0.5 /s, soft
    # bank limit 30 deg) p99 23 / max 54 warm vs median 33 cold. The former solver settings (rho 0.3,
    # alpha 1.6, duality-gap check) had p99 20 / max 105 warm on the generic limits. With the airspeed
    # filter's states in the prediction model (issue 11) and the envelope's bank back-off (issue 10):
    # warm iterations 3 before the step, 39 / 12 / 48 on the three samples after it, 9-15 while the
    # manoeuvre lasts, then 3 again; p99 26.6 / max 48 warm vs median 27 cold. The solves right after a
    # reference step cannot be warm-started from a plan made for the old reference: the gate asks that
    # warm p99 stays within the cold median (it is the bench's 1 ms p99 target that bounds their time).
    lin, st, problems = transient
    _, it_warm, _ = replay(LinearMPC(lin, st), problems)
    cold = dataclasses.replace(st, osqp=dataclasses.replace(st.osqp, warm_start=False))
    _, it_cold, _ = replay(LinearMPC(lin, cold), problems)
    assert np.percentile(it_warm, 99) <= 1.0 * np.median(it_cold)
    assert np.max(it_warm) <= 2.5 * np.median(it_cold)
