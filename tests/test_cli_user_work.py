"""Issue 12 on the command line: start conditions, scenario files, own controllers in simulate / compare /
montecarlo (Dask workers import them), saved runs, --ignore-limits, units in messages, one seed and one
turbulence flag, and the EKF's first-compilation notice."""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

import fwctl.sim
from fwctl.cli import main
from fwctl.sim.runs import load_run_metadata
from tests.test_readme import _files


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture()
def user_files(tmp_path, monkeypatch):
    """The README's scenario file and controller, written to a temporary folder that is the working directory."""
    for name, body in _files().items():
        (tmp_path / name).write_text(body)
    short = (tmp_path / "climb_and_turn.toml").read_text().replace("duration = 60.0", "duration = 8.0")
    # an 8 s version keeps only the first reference change: the later ones (25 s, 40 s) would come after its end,
    # which a scenario file may not say (fwctl.sim.scenario_file)
    first, second = short.index("[[reference]]"), short.index("[[reference]]", short.index("[[reference]]") + 1)
    short = short[:first] + short[first:second].replace("until = 20.0", "until = 7.0")
    (tmp_path / "short.toml").write_text(short)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_trim_ignore_limits_json_and_warning(capsys):
    argv = ("trim", "--aircraft", "aerosonde", "--va", "17", "--radius", "150")
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and "limit: elevator" in err and out == ""
    for cmd in ("trim", "linearize", "modes"):
        rc, out, err = run(capsys, cmd, *argv[1:], "--ignore-limits", "--json")
        d = json.loads(out)
        assert rc == 0 and list(d["limits_exceeded"]) == ["delta_e"]
        assert 0 < d["limits_exceeded"]["delta_e"] < math.radians(0.2)
        assert err.count("\n") == 1 and "warning: the equilibrium exceeds delta_e by 0.11 deg" in err


@pytest.mark.parametrize(("argv", "needle"), [
    (["trim", "--aircraft", "aerosonde", "--va", "25", "--gamma", "90"],
     "--gamma must be within (-90, 90) deg, got 90"),
    (["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "altitude-step", "--gamma", "95"],
     "--gamma must be within (-90, 90) deg, got 95"),
    (["trim", "--aircraft", "aerosonde", "--va", "nan"], "a non-finite value"),
    (["trim", "--aircraft", "aerosonde", "--va", "25", "--altitude", "-20000"], "[-500, 20000] m"),
    (["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "nope.toml"],
     "or the path of a scenario file"),
    (["simulate", "--aircraft", "aerosonde", "--controller", "pdi", "--scenario", "altitude-step"],
     "valid: pid, lqr, mpc, mpc-cvxpy"),
    (["compare", "--aircraft", "aerosonde", "--controllers", "pid,nosuchmod_xyz:make", "--out", "/nonexistent/x"],
     "fwctl compare: controller 'nosuchmod_xyz:make': cannot import module 'nosuchmod_xyz'"),
])
def test_input_errors_in_the_users_units(capsys, argv, needle):
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and needle in err and "nan" not in err.lower() and len(err.strip().splitlines()) == 1


def test_linearize_json_has_its_trim_and_tables_print_zeros(capsys):
    rc, out, _ = run(capsys, "linearize", "--aircraft", "cessna172", "--va", "55", "--json")
    d = json.loads(out)
    assert rc == 0 and d["trim"]["condition"] == d["condition"] and d["condition"]["altitude"] == 1524.0
    assert list(d["trim"]["states"])[:3] == ["pn", "pe", "pd"] and d["trim"]["inputs"]["delta_t"] > 0
    rc, out, _ = run(capsys, "linearize", "--aircraft", "cessna172", "--va", "55")
    entries = [t for line in out.splitlines() if line.startswith("  ") and "a_" not in line for t in line.split()[1:]]
    tiny = [t for t in entries if "e-" in t and abs(float(t)) < 1e-9]
    assert not tiny and "0" in entries


def _beard_mclain_lateral_eigenvalues(tp):
    """Eigenvalues (numpy) of the lateral model (v, p, r, phi) of Beard & McLain's Table 5.2 with their published
    Aerosonde coefficients (``tests/test_linearize.py``'s ``_BM_AEROSONDE``) at the trim's u*, w*, theta* (wings
    level, no sideslip, no rates: the trim-rate terms vanish); psi is left out (no force depends on it)."""
    from fwctl.model.state import X
    from tests.test_linearize import _BM_AEROSONDE as p

    u, w, th, Va = tp.x[X.U], tp.x[X.W], tp.x[X.THETA], tp.Va
    gam = p["Jx"] * p["Jz"] - p["Jxz"] ** 2
    g3, g4, g8 = p["Jz"] / gam, p["Jxz"] / gam, p["Jx"] / gam
    cp = {k: g3 * p[f"Cl_{k}"] + g4 * p[f"Cn_{k}"] for k in ("beta", "p", "r")}
    cr = {k: g4 * p[f"Cl_{k}"] + g8 * p[f"Cn_{k}"] for k in ("beta", "p", "r")}
    k, b, m = 0.5 * p["rho"] * Va * p["S"], p["b"], p["m"]
    A = np.array([
        [k * p["CY_beta"] / m, w + k * b * p["CY_p"] / (2 * m), -u + k * b * p["CY_r"] / (2 * m), 9.81 * math.cos(th)],
        [k * b * cp["beta"], k * b * b * cp["p"] / 2, k * b * b * cp["r"] / 2, 0.0],
        [k * b * cr["beta"], k * b * b * cr["p"] / 2, k * b * b * cr["r"] / 2, 0.0],
        [0.0, 1.0, math.tan(th), 0.0],
    ])  # fmt: skip
    return np.linalg.eigvals(A)


def test_modes_show_a_time_to_double_for_the_unstable_spiral(capsys, trim_25ms):
    """The printed lateral roots against those of Beard & McLain's lateral model (Table 5.2, published Aerosonde
    coefficients) computed here: spiral +0.08925 1/s (unstable, a time to double of ln 2 / 0.08925 = 7.77 s), roll
    -22.443 1/s, Dutch roll -1.1397 +- 4.6553j; to the printed 4 decimals."""
    lam = _beard_mclain_lateral_eigenvalues(trim_25ms)
    spiral_ref = min(lam, key=abs)
    ref = {"spiral": spiral_ref, "roll": max(lam, key=abs), "dutch_roll": next(x for x in lam if x.imag > 0)}
    assert spiral_ref.real > 0 and spiral_ref.imag == 0.0
    rc, out, _ = run(capsys, "modes", "--aircraft", "aerosonde", "--va", "25")
    assert rc == 0 and "h = 100 m" in out.splitlines()[0]  # the trim of the reference
    rows = {ln.split()[0]: ln.split() for ln in out.splitlines() if ln.strip().split()[:1] and ln.split()[0] in ref}
    for name, lam_ref in ref.items():
        got = complex(rows[name][1])
        assert abs(got.real - lam_ref.real) <= 5.1e-5 and abs(got.imag - lam_ref.imag) <= 5.1e-5, (name, got, lam_ref)
    spiral = rows["spiral"]
    assert spiral[3:6] == ["-", "-", "-"]
    assert float(spiral[6]) == pytest.approx(math.log(2) / spiral_ref.real, abs=1e-3)  # T2, printed to 3 decimals


def test_simulate_own_scenario_and_controller_saved_and_reloaded(capsys, user_files):
    rc, out, err = run(capsys, "simulate", "--aircraft", "aerosonde", "--controller", "my_autopilot.py:make",
                       "--scenario", "short.toml", "--altitude", "150", "--save", "r.csv", "--json")
    assert rc == 0, err
    d = json.loads(out)
    want = {"Va": 22.0, "altitude": 150.0, "gamma": 0.0, "radius": None, "source": "command line, scenario file"}
    assert {k: d["start"][k] for k in want} == want
    assert d["scenario"] == "climb-and-turn" and d["scenario_file"] == "short.toml" and d["seed"] == 0
    tr = fwctl.sim.load_run("r.csv")
    assert tr.controller == "my-autopilot" and tr.t[-1] == pytest.approx(8.0) and tr.x[0, 2] == -150.0
    md = load_run_metadata("r.csv")
    assert md["aircraft"] == "aerosonde" and md["seed"] == 0 and md["metrics"] == d["metrics"]
    # --wind is kept as the alias of --turbulence: the same run
    base = ("simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "altitude-step",
            "--duration", "3", "--json")
    a = json.loads(run(capsys, *base, "--turbulence", "light")[1])
    b = json.loads(run(capsys, *base, "--wind", "light")[1])
    a["metrics"].pop("compute_time_median_s"), a["metrics"].pop("compute_time_p99_s")
    b["metrics"].pop("compute_time_median_s"), b["metrics"].pop("compute_time_p99_s")
    assert a == b and a["wind"] == "light"


def test_compare_with_own_controller_and_scenario_saves_every_run(capsys, user_files):
    rc, out, err = run(capsys, "compare", "--aircraft", "aerosonde", "--controllers", "pid,my_autopilot.py:make",
                       "--scenarios", "short.toml", "--estimators", "truth", "--turbulence", "none",
                       "--out", "cmp", "--no-progress")
    assert rc == 0, err
    # the file states light turbulence: flown in it (not at --turbulence none), 5 seeds per controller
    assert "aerosonde short.toml start: Va = 22 m/s, h = 100 m" in out and "10 runs saved" in out
    res = json.loads((user_files / "cmp" / "results.json").read_text())
    assert res["config"]["seed"] == 0
    for r in res["runs"]:
        assert not r["diverged"] and r["start"]["Va"] == 22.0
        tr = fwctl.sim.load_run(user_files / "cmp" / r["run_file"])
        # a turbulent run is saved at every second sample (fwctl.studies.compare.TURBULENT_EVERY) of its 801
        assert tr.scenario == "climb-and-turn" and len(tr.t) == 401 and abs(tr.t[1] - 0.02) < 1e-12
        # and compact (fwctl.sim.runs.RESOLUTION): the RMS altitude error of its samples is the flown one's to 2 %
        np.testing.assert_allclose(np.sqrt(np.mean((tr.ref[:, 0] + tr.x[:, 2]) ** 2)),
                                   r["metrics"]["altitude"]["rms_error"], rtol=0.02)


def test_montecarlo_dask_workers_import_the_users_controller(capsys, user_files):
    rc, out, err = run(capsys, "montecarlo", "--aircraft", "aerosonde", "--controllers", "my_autopilot.py:make",
                       "--scenario", "short.toml", "--runs", "1", "--workers", "1", "--out", "mc", "--no-progress",
                       "--va", "23")
    assert rc == 0, err
    assert "start (nominal aircraft): Va = 23 m/s" in out
    rec = [json.loads(line) for line in (user_files / "mc" / "results.jsonl").read_text().splitlines()]
    assert rec[0]["status"] == "ok", rec[0].get("error")
    row = rec[0]["result"]["controllers"]["my_autopilot.py:make"]
    tr = fwctl.sim.load_run(user_files / "mc" / row["run_file"])
    assert tr.controller == "my-autopilot" and tr.ref[0, 2] == 23.0


def test_first_compilation_is_announced_once(tmp_path, monkeypatch, capsys):
    from fwctl.model.compile import compile_functions, compiler

    if compiler() is None:
        pytest.skip("no C compiler ($CC, gcc, cc, clang) on this machine: nothing is compiled, so there is no "
                    "announcement to check (the interpreted fallback is tested in test_pid_compiled.py)")
    monkeypatch.setenv("FWCTL_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x")
    f = ca.Function("iss12_square", [x], [x * x])
    (g,) = compile_functions([f], "a test function")
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "compiling a test function (iss12_square)" in err and str(tmp_path) in err
    assert float(g(3.0)) == 9.0
    compile_functions([f], "a test function")
    assert capsys.readouterr().err == ""
