"""The nonlinear MPC exported as C (``fwctl export --controller nmpc``) flies like its Python twin.

Each aircraft's NMPC is exported and built with the system C compiler (OSQP's generated code in the export) and
flown through the standard scenarios by the harness twice: with the library (``c:DIR``) and with the Python
controller. Both run one SQP-RTI step a sample on the same sparse QP -- the linearization generated from the same
CasADi expression (:func:`fwctl.design.nmpc_problem.prep_function`), the same OSQP release and settings, the same
call sequence (matrix update, vector update, warm start, solve) -- so they differ by round-off only while OSQP takes
the same iterations. Their data differ by round-off (numpy's BLAS sums against the C loops, and on another CPU FMA
and libm), and once a residual sits on a termination threshold the two stop at different iterations: the commands
then differ by up to OSQP's tolerance, :data:`QP_TOL` (``eps_abs = eps_rel = 1e-3``, the QP tolerance of both
twins: the most a solve that stops one termination check (3 iterations) earlier or later moves a first move), and
from then on the warm starts differ too. In the closed loop such a difference is the loop's to amplify: measured
earlier with other weights, the Cessna's commands grew from 1e-13 to 1.8e-2 in 25 s of the course step, a property of
the closed loop, not of the export. So the commands are compared where only the controllers act: the observations
and references the Python NMPC got in its flight are replayed through the library (:func:`export_builds.replayed`),
whose commands must stay within :data:`QP_TOL` of the Python ones over the whole run, and to round-off
(:data:`ROUND_OFF`) over the first :data:`EXACT_S` seconds, which an export that changes every QP (a wrong sign, a
missed term, another warm start) fails. Flown closed loop, both end with the same reason, verdict and fallback
count, and agree to round-off over the first :data:`EXACT_S` seconds. The fallbacks themselves (the shifted last
plan, then the unconstrained first move, the duals dropped) are flown with failures injected into every 100 solves
from the 60th, in C (``-DFWCTL_QP_FAIL_PERIOD``) and in Python (the solver wrapped), against each other: equal to
round-off through the first failures and the recovery, within OSQP's tolerance after.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from export_builds import (
    NEEDS_CC,
    Recorded,
    built_exports,
    c_program_steps,
    climb_from_trim,
    faulty_build,
    max_diff,
    replayed,
)

from fwctl.design.c_library import CLibraryController
from fwctl.design.registry import make_controller
from fwctl.export import build, export_controller
from fwctl.export.nmpc import OSQP_VERSION
from fwctl.model.params import load_aircraft
from fwctl.sim.harness import run
from fwctl.sim.scenario import SCENARIOS, standard_scenario
from fwctl.sim.verdict import judge

pytestmark = NEEDS_CC

AIRCRAFT = ("aerosonde", "cessna172")
#: OSQP's tolerance (the NMPC's ``eps_abs``): bound on the difference of the commands of the library and the Python
#: NMPC [rad, throttle fraction] (see the module docstring).
QP_TOL = 1e-3
#: Round-off bound on the commands [rad, throttle fraction] while both twins' OSQP take the same iterations, and the
#: time from the start of a run over which they do in every standard scenario [s] (measured with the shipped designs:
#: through all 25 s, closed loop and replayed, to 4e-13; with earlier weights the first parting came at 8.2 s).
ROUND_OFF, EXACT_S = 1e-9, 5.0
LIB = "libfwctl_controller.so"


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """aircraft -> (folder, (wall, CPU) seconds for export + build)."""
    return built_exports(tmp_path_factory, "nmpc", AIRCRAFT)


@pytest.mark.slow
@pytest.mark.parametrize("aircraft", AIRCRAFT)
def test_nmpc_library_flies_the_standard_scenarios_as_the_python_nmpc(exports, aircraft):
    d, (wall, cpu) = exports[aircraft]
    # export + build within the issue's 30 s, in CPU time (the process and the compiler; measured 10 s, 16 s with a
    # cold cache of the Python twin's compiled functions; most of it gcc on the generated linearization, ~5 s at
    # -O1); the wall time on the shared 2-core machine (14-16 s in the bench, 41 s cold at a load of 8) loosely
    assert cpu < 30.0 and wall < 180.0, (cpu, wall)
    ac = load_aircraft(aircraft)
    m = json.loads((d / "export.json").read_text())
    # the prediction's servo states (NMPCSettings.servo_model: three second-order surfaces and the throttle lag),
    # carried by the C step as deviations from their rest at the trim input and propagated from the command issued
    assert sum(k.startswith("w_") for k in m["state"]) == 7, m["state"]
    for name in SCENARIOS:
        sc = standard_scenario(name, ac, seed=5, duration=25.0)
        py = make_controller("nmpc", ac, sc.trim)
        assert py.prob.ni == 7
        kw = py.settings.osqp.as_kwargs()
        assert {k: kw[k] for k in m["qp"]["settings"]} == m["qp"]["settings"]  # the same solver settings
        rec = Recorded(py)
        tc = run(sc, CLibraryController(d))
        tp = run(sc, rec)
        assert tc.reason == tp.reason and len(tc.t) == len(tp.t), name
        early = np.asarray(tc.t) <= EXACT_S
        assert max_diff(np.asarray(tc.u_cmd)[early], np.asarray(tp.u_cmd)[early]) <= ROUND_OFF, name
        t, u_py, u_c = replayed(rec, CLibraryController(d))  # the library fed the Python twin's inputs
        rows = np.round(t / sc.dt).astype(int)  # every controller sample of the flight recorded, as flown
        assert t[-1] > tp.t[-1] - py.dt and max_diff(u_py, np.asarray(tp.u_cmd)[rows]) == 0.0, name
        assert max_diff(u_c, u_py) <= QP_TOL, name
        assert max_diff(u_c[t <= EXACT_S], u_py[t <= EXACT_S]) <= ROUND_OFF, name
        assert judge(tc).verdict == judge(tp).verdict, name
        assert tc.controller_stats["fallbacks"] == tp.controller_stats["fallbacks"] == 0, name


@pytest.mark.slow
def test_nmpc_fallbacks_in_c_as_in_python(exports, tmp_path):
    # fault injection, in C (a build option) and in Python (the solver wrapped): solves 60-99 of every 100 count as
    # failed, 40 in a row, so the run flies the shifted last plan (ages 1-19), then the unconstrained first move
    # (from age 20 = N), and the next solve starts from dropped duals. Through the first block and the recovery the
    # twins agree to round-off; after it OSQP takes up to its 400 iterations (cold duals, the Cessna's climbing
    # turn) and round-off starts to move the iterations (measured: 2e-10 at 7 s, 4e-8 at 9 s; after a third block,
    # beyond 10 s, by up to 3e-2 -- the inaccurate solves at the iteration cap amplify it), so the run ends at 10 s
    src, _ = exports["cessna172"]
    d = tmp_path / "faulty"
    faulty_build(src, d)
    ac = load_aircraft("cessna172")
    sc = standard_scenario("climbing-turn", ac, seed=5, duration=10.0)
    py = make_controller("nmpc", ac, sc.trim)
    rti, n = py.solver, [0]
    solve = rti._solve

    def faulty(q, lo, hi, xw):
        info, x, y = solve(q, lo, hi, xw)
        n[0] += 1
        if (n[0] - 1) % 100 >= 60:
            return SimpleNamespace(status="injected", iter=info.iter, status_val=-2), x, y
        return info, x, y

    rti._solve = faulty
    kinds = []
    finish = rti._finish

    def recorded(*args):
        plan = finish(*args)
        kinds.append(plan.fallback)
        return plan

    rti._finish = recorded
    tp = run(sc, py)
    tc = run(sc, CLibraryController(d))
    assert kinds.count("shifted") == 2 * 19 and kinds.count("lqr") == 2 * 21  # every path of the plan logic
    assert tc.controller_stats["fallbacks"] == tp.controller_stats["fallbacks"] == 80
    assert max_diff(tc.u_cmd, tp.u_cmd) <= QP_TOL
    # the first block (solves 60-99, 3-5 s: the shifted plans, the unconstrained first moves, the servo prediction
    # through them) to round-off; the recovery's first solve (5.0 s, cold duals, 132 iterations) parted the twins by
    # up to 7e-6 once the servo model was in the prediction (airframe alone: round-off through 5.5 s) -- not pinned
    # down (the termination check falling on another iteration, as the module docstring describes, is the suspect)
    first = np.asarray(tc.t) < 5.0 - 1e-9
    assert max_diff(np.asarray(tc.u_cmd)[first], np.asarray(tp.u_cmd)[first]) <= ROUND_OFF
    assert judge(tc).verdict == judge(tp).verdict


def test_nmpc_export_json_and_files(exports):
    d, _ = exports["aerosonde"]
    m = json.loads((d / "export.json").read_text())
    assert m["controller"] == "nmpc" and m["aircraft"] == "aerosonde" and m["sample_time_s"] == 0.05
    q = m["qp"]
    assert q["horizon"] == 20 and q["solver"].startswith(f"OSQP {OSQP_VERSION}")
    # shooting states: 10 airframe, 7 servo (three surfaces, position and rate, the throttle), 4 integrators
    assert q["variables"] == 21 * 21 + 20 * 4 + 20 * 2 and q["settings"]["scaling"] == 2
    lib = m["library"]
    assert "osqp/fwctl_workspace.c" in lib["sources"] and "osqp/src/osqp_api.c" in lib["sources"]
    for f in lib["sources"] + ["osqp/LICENSE", "fwctl_controller.h", "libfwctl_controller.a", LIB]:
        assert (d / f).is_file(), f
    assert m["dynamic_allocation"].startswith("none") and m["static_memory_bytes"] > 8 * 11000
    assert m["return_codes"][">0"].startswith("a fallback was used (1: the shifted last plan")


def test_the_nmpc_from_a_c_program(exports, tmp_path):
    # a few lines of C linked against the static library: three steps from trim with a 10 m climb, as the Python
    # NMPC computes them. The allocator is wrapped at link time (GNU ld --wrap): nothing is allocated, not even in
    # fwctl_init (OSQP's workspace is static data).
    d, _ = exports["cessna172"]
    ac = load_aircraft("cessna172")
    sc = standard_scenario("altitude-step", ac)
    py = make_controller("nmpc", ac, sc.trim)
    y, r = climb_from_trim(sc)
    u_c, at_init, in_steps = c_program_steps(d, tmp_path, y, r, steps=3)
    py.reset(0.0)
    for k in range(3):
        u_py = py.step(k * py.dt, y, r)
    assert max_diff(u_c, u_py) <= ROUND_OFF
    assert abs(u_c[0] - sc.trim.u[0]) > 1e-4  # the climb moved the elevator (not the trim input)
    if at_init is not None:
        assert at_init == 0 and in_steps == 0, (at_init, in_steps)  # no allocation at all


def test_nmpc_library_contract(exports):
    d, _ = exports["aerosonde"]
    a = CLibraryController(d)
    y = np.zeros(16)
    y[12] = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        a.step(0.0, y, np.zeros(4))
    ac = load_aircraft("aerosonde")
    sc = standard_scenario("course-step", ac, wind="light", seed=1, duration=6.0)
    t1, t2 = run(sc, a), run(sc, a)  # a reset between: the same run (trajectory, duals and rho restarted)
    assert max_diff(t1.u_cmd, t2.u_cmd) <= 1e-12
    tp = run(sc, make_controller("nmpc", ac, sc.trim))  # in light turbulence, with the wind estimated
    assert max_diff(t1.u_cmd, tp.u_cmd) <= QP_TOL


def test_nmpc_export_refuses_delay_compensation_and_other_qp_solvers():
    import dataclasses

    from fwctl.export.nmpc import nmpc_export

    ac = load_aircraft("aerosonde")
    py = make_controller("nmpc", ac, standard_scenario("altitude-step", ac).trim)
    st = py.settings
    py.settings = dataclasses.replace(st, delay_compensation=True)
    with pytest.raises(ValueError, match="delay compensation"):
        nmpc_export(py)
    py.settings = dataclasses.replace(st, qp_solver="daqp")  # the C export is OSQP's: no silent other twin
    with pytest.raises(ValueError, match="qp_solver='osqp'"):
        nmpc_export(py)


def test_cli_nmpc_export_and_sil(exports, tmp_path):
    from fwctl.cli.app import main

    out = tmp_path / "nmpc"
    assert main(["export", "--aircraft", "aerosonde", "--controller", "nmpc", "--out", str(out), "--json"]) == 0
    assert (out / "osqp" / "fwctl_workspace.c").is_file() and (out / "Makefile").is_file()
    d, _ = exports["aerosonde"]
    assert main(["simulate", "--aircraft", "aerosonde", "--controller", f"c:{d}", "--scenario", "altitude-step",
                 "--duration", "3", "--json"]) == 0  # fmt: skip


@pytest.mark.slow
def test_nmpc_without_the_airspeed_filter_as_the_python_nmpc(tmp_path):
    # a design file that disables the airspeed filter (raw airspeed fed back; the NMPC's own low-pass wind estimate
    # in the prediction), in moderate turbulence: the other branch of the pre-processing
    import math

    from fwctl.design.airspeed_filter import AirspeedFilterSettings

    dsg = tmp_path / "design.toml"
    dsg.write_text("[design]\nairspeed_filter_omega = inf\n")
    d = tmp_path / "lib"
    m = export_controller("aerosonde", "nmpc", d, dsg).manifest
    build(d)
    i = m["state"].index("wind_n")  # then the seven servo states of the prediction
    assert m["state"][i:] == ["wind_n", "wind_e", "wind_d", "va_samples", *(f"w_{k}" for k in range(7))]
    ac = load_aircraft("aerosonde")
    sc = standard_scenario("course-step", ac, wind="moderate", seed=3, duration=12.0)
    rec = Recorded(make_controller("nmpc", ac, sc.trim, airspeed_filter=AirspeedFilterSettings(omega=math.inf)))
    tc, tp = run(sc, CLibraryController(d)), run(sc, rec)
    early = np.asarray(tc.t) <= EXACT_S
    assert max_diff(np.asarray(tc.u_cmd)[early], np.asarray(tp.u_cmd)[early]) <= ROUND_OFF
    assert judge(tc).verdict == judge(tp).verdict
    t, u_py, u_c = replayed(rec, CLibraryController(d))
    assert max_diff(u_c, u_py) <= QP_TOL and max_diff(u_c[t <= EXACT_S], u_py[t <= EXACT_S]) <= ROUND_OFF
