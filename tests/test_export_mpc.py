"""The linear MPC exported as C (``fwctl export --controller mpc``) flies like its Python twin.

Each aircraft's MPC is exported and built with the system C compiler (DAQP's C sources in the export) and flown
through the standard scenarios by the harness twice: with the library (``c:DIR``) and with the Python controller,
both solving the same condensed QP with DAQP 0.11.0 at its default settings (the Python twin's ``daqp.Model``
settings are checked to be the export's). The commands are compared at DAQP's primal tolerance, 1e-6 (rad,
throttle fraction): the QP tolerance, the most a solve may move a first move (measured: 6e-14 at most, closed loop
against closed loop), with the same verdicts and fallback counts. The fallbacks themselves (the shifted last plan,
the unconstrained first move, the cold restart of DAQP's working set) are flown with DAQP's iterations capped, in
C (``-DFWCTL_QP_ITER_LIMIT``) and in Python (``iter_limit``), against each other.

The comparison is closed loop against closed loop: fed the Python run's observations step by step, the library
drifts away from the Python commands at round-off growing ~1.14 a sample on the Cessna's course step (the
controller's internal loop -- the servo prediction and the previous input, with observations that do not respond
-- amplifies it), which says nothing about the export.
"""

from __future__ import annotations

import importlib.metadata
import json
import subprocess

import numpy as np
import pytest
from export_builds import CC, NEEDS_CC, built_exports, c_program_steps, climb_from_trim, faulty_build, max_diff

from fwctl.design.c_library import CLibraryController
from fwctl.design.registry import make_controller
from fwctl.export.mpc import DAQP_VERSION
from fwctl.model.params import load_aircraft
from fwctl.sim.harness import run
from fwctl.sim.scenario import SCENARIOS, standard_scenario
from fwctl.sim.verdict import judge

pytestmark = NEEDS_CC

AIRCRAFT = ("aerosonde", "cessna172")
#: DAQP's primal tolerance (its default ``primal_tol``): the QP tolerance of both twins [rad, throttle fraction].
QP_TOL = 1e-6


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """aircraft -> (folder, (wall, CPU) seconds for export + build)."""
    return built_exports(tmp_path_factory, "mpc", AIRCRAFT)


@pytest.mark.slow
@pytest.mark.parametrize("aircraft", AIRCRAFT)
def test_mpc_library_flies_the_standard_scenarios_as_the_python_mpc(exports, aircraft):
    d, (wall, cpu) = exports[aircraft]
    # export + build within the issue's 30 s, in CPU time (the process and the compiler; measured 13 s, most of
    # it DAQP at -O3): the wall time on the 2-core machine shared with other jobs was 15 s unloaded, 37 s at a
    # load average of 7.5 -- bounded loosely here
    assert cpu < 30.0 and wall < 180.0, (cpu, wall)
    ac = load_aircraft(aircraft)
    m = json.loads((d / "export.json").read_text())
    for name in SCENARIOS:
        sc = standard_scenario(name, ac, seed=5, duration=25.0)
        py = make_controller("mpc", ac, sc.trim)
        assert py.mpc.qp_backend == "daqp"
        assert py.mpc._daqp._model.settings == pytest.approx(m["qp"]["settings"])  # the same solver settings
        tc = run(sc, CLibraryController(d))
        tp = run(sc, py)
        assert tc.reason == tp.reason and len(tc.t) == len(tp.t), name
        assert max_diff(tc.u_cmd, tp.u_cmd) <= QP_TOL, name
        assert max_diff(tc.x, tp.x) <= 1e3 * QP_TOL, name  # states [m, m/s, rad]: the commands' effect
        assert judge(tc).verdict == judge(tp).verdict, name
        assert tc.controller_stats["fallbacks"] == tp.controller_stats["fallbacks"] == 0, name


@pytest.mark.slow
def test_mpc_fallbacks_in_c_as_in_python(exports, tmp_path):
    # fault injection, in C (a build option) and in Python (the solver wrapped): solves 60-99 of every 100 count as
    # failed, 40 in a row, so the run flies the shifted last plan (ages 1-29), then the unconstrained first move
    # (from age 30 = N), and DAQP's working set restarts cold after every failure
    from fwctl.design.mpc_condensed import DaqpResult

    src, _ = exports["cessna172"]
    d = tmp_path / "faulty"
    faulty_build(src, d)
    ac = load_aircraft("cessna172")
    sc = standard_scenario("climbing-turn", ac, seed=5, duration=15.0)
    py = make_controller("mpc", ac, sc.trim)
    dq, n = py.mpc._daqp, [0]
    solve = dq.solve

    def faulty(v):
        res = solve(v)
        n[0] += 1
        if (n[0] - 1) % 100 >= 60:
            return DaqpResult(w=res.w, z=res.z, exitflag=-4, iterations=res.iterations, solve_time=res.solve_time)
        return res

    dq.solve = faulty
    kinds = []
    finish = py.mpc._finish

    def recorded(*args):
        plan = finish(*args)
        kinds.append(plan.fallback)
        return plan

    py.mpc._finish = recorded
    tp = run(sc, py)
    tc = run(sc, CLibraryController(d))
    assert kinds.count("shifted") == 3 * 29 and kinds.count("lqr") == 3 * 11  # every path of the plan logic
    assert tc.controller_stats["fallbacks"] == tp.controller_stats["fallbacks"] == 120
    assert max_diff(tc.u_cmd, tp.u_cmd) <= QP_TOL
    assert judge(tc).verdict == judge(tp).verdict


def test_mpc_export_json_and_files(exports):
    d, _ = exports["aerosonde"]
    m = json.loads((d / "export.json").read_text())
    assert m["controller"] == "mpc" and m["aircraft"] == "aerosonde" and m["sample_time_s"] == 0.05
    q = m["qp"]
    assert q["variables"] == 180 and q["horizon"] == 30 and q["solver"].startswith(f"DAQP {DAQP_VERSION}")
    assert importlib.metadata.version("daqp") == DAQP_VERSION  # the Python twin solves with the same release
    lib = m["library"]
    assert lib["include_dirs"] == ["daqp/include"] and "daqp/src/daqp.c" in lib["sources"]
    for f in lib["sources"] + ["daqp/LICENSE", "fwctl_controller.h", "libfwctl_controller.a", LIB]:
        assert (d / f).is_file(), f
    assert "fwctl_init" in m["dynamic_allocation"] and m["static_memory_bytes"] > 8 * 180 * 180
    src = (d / "fwctl_controller.c").read_text() + (d / "fwctl_law.c").read_text()
    assert "malloc" not in src and "calloc" not in src  # the only allocation: DAQP's setup, in fwctl_init
    assert m["return_codes"][">0"].startswith("a fallback was used (1: the shifted last plan")


LIB = "libfwctl_controller.so"


def test_the_mpc_from_a_c_program(exports, tmp_path):
    # a few lines of C linked against the static library (DAQP's objects in it): three steps from trim with a 10 m
    # climb, as the Python MPC computes them. The allocator is wrapped at link time (GNU ld --wrap): DAQP's workspace
    # is allocated in fwctl_init, nothing in fwctl_reset or fwctl_step.
    d, _ = exports["cessna172"]
    ac = load_aircraft("cessna172")
    sc = standard_scenario("altitude-step", ac)
    py = make_controller("mpc", ac, sc.trim)
    y, r = climb_from_trim(sc)
    u_c, at_init, in_steps = c_program_steps(d, tmp_path, y, r, steps=3)
    py.reset(0.0)
    for k in range(3):
        u_py = py.step(k * py.dt, y, r)
    assert max_diff(u_c, u_py) <= QP_TOL
    assert abs(u_c[0] - sc.trim.u[0]) > 1e-4  # the climb moved the elevator (not the trim input)
    if at_init is not None:
        assert at_init > 0 and in_steps == 0, (at_init, in_steps)  # allocations in fwctl_init only


_SETTINGS = ("primal_tol", "dual_tol", "zero_tol", "pivot_tol", "progress_tol", "cycle_tol", "iter_limit",
             "fval_bound", "eps_prox", "eta_prox", "rho_soft", "rel_subopt", "abs_subopt", "sing_tol", "refactor_tol",
             "time_limit", "w_soft", "eq_reduction", "presolve")  # fmt: skip


def test_the_c_solver_has_the_python_twins_settings(exports, tmp_path):
    # DAQP's defaults as the exported C sources set them (allocate_daqp_settings in fwctl_init) against the
    # settings of the Python MPC's daqp.Model
    d, _ = exports["aerosonde"]
    ac = load_aircraft("aerosonde")
    py = make_controller("mpc", ac, standard_scenario("altitude-step", ac).trim)
    prog = tmp_path / "settings.c"
    prints = "\n".join(f'    printf("%.17g\\n", (double)s.{k});' for k in _SETTINGS)
    prog.write_text(f"""#include <stdio.h>
#include "api.h"
int main(void) {{
    DAQPSettings s;
    daqp_default_settings(&s);
{prints}
    return 0;
}}
""")
    exe = tmp_path / "settings"
    subprocess.run([CC, "-std=c99", f"-I{d / 'daqp' / 'include'}", str(prog), str(d / "libfwctl_controller.a"),
                    "-lm", "-o", str(exe)], check=True)  # fmt: skip
    out = [float(v) for v in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    assert dict(zip(_SETTINGS, out, strict=True)) == pytest.approx(py.mpc._daqp._model.settings, rel=1e-15)


def test_mpc_library_contract(exports):
    d, _ = exports["aerosonde"]
    a = CLibraryController(d)
    y = np.zeros(16)
    y[12] = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        a.step(0.0, y, np.zeros(4))
    ac = load_aircraft("aerosonde")
    sc = standard_scenario("course-step", ac, wind="light", seed=1, duration=6.0)
    t1, t2 = run(sc, a), run(sc, a)  # a reset between: the same run (the working set started cold again)
    assert max_diff(t1.u_cmd, t2.u_cmd) <= 1e-12


def test_cli_mpc_export_and_sil(exports, tmp_path):
    from fwctl.cli.app import main

    out = tmp_path / "mpc"
    assert main(["export", "--aircraft", "aerosonde", "--controller", "mpc", "--out", str(out), "--json"]) == 0
    assert (out / "daqp" / "src" / "daqp.c").is_file() and (out / "Makefile").is_file()
    d, _ = exports["aerosonde"]
    assert main(["simulate", "--aircraft", "aerosonde", "--controller", f"c:{d}", "--scenario", "altitude-step",
                 "--duration", "3", "--json"]) == 0  # fmt: skip
    assert main(["export", "--aircraft", "aerosonde", "--controller", "nmpc-ipopt", "--out", str(tmp_path / "n")]) == 2
