"""The fwctl CLI contract: command names, flags, JSON fields, exit code 2 with one line on stderr."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from fwctl.cli import main


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_trim_json_contract(capsys):
    rc, out, err = run(capsys, "trim", "--aircraft", "cessna172", "--va", "62.3866", "--altitude", "1524", "--json")
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert set(d) >= {"aircraft", "condition", "states", "inputs", "alpha", "beta", "residual"}
    assert list(d["states"]) == ["pn", "pe", "pd", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r"]
    assert list(d["inputs"]) == ["delta_e", "delta_a", "delta_r", "delta_t"]
    assert d["inputs"]["delta_t"] == pytest.approx(0.67085, abs=5e-6)
    assert d["residual"] <= 1e-9
    assert d["condition"]["radius"] is None


def test_gamma_in_degrees_on_the_command_line_only(capsys):
    rc, out, _ = run(capsys, "trim", "--aircraft", "aerosonde", "--va", "25", "--gamma", "3", "--radius", "-200",
                     "--json")  # fmt: skip
    d = json.loads(out)
    assert rc == 0
    assert d["condition"]["gamma"] == pytest.approx(0.05235987755982988)
    assert d["states"]["phi"] < 0  # left-hand orbit


def test_linearize_json_contract(capsys):
    rc, out, _ = run(capsys, "linearize", "--aircraft", "aerosonde", "--va", "25", "--json")
    d = json.loads(out)
    assert rc == 0
    assert len(d["states"]) == 12 and len(d["inputs"]) == 4
    assert len(d["A"]) == 12 and len(d["A"][0]) == 12 and len(d["B"][0]) == 4
    assert d["lon"]["states"] == ["u", "w", "q", "theta", "h"] and d["lon"]["inputs"] == ["delta_e", "delta_t"]
    assert d["lat"]["states"] == ["v", "p", "r", "phi", "psi"] and d["lat"]["inputs"] == ["delta_a", "delta_r"]
    tf = d["transfer_functions"]
    for k in ("a_phi1", "a_phi2", "a_beta1", "a_beta2", "a_theta1", "a_theta2", "a_theta3", "a_V1", "a_V2", "a_V3"):
        assert isinstance(tf[k], float)


def test_modes_json_contract(capsys):
    rc, out, _ = run(capsys, "modes", "--aircraft", "aerosonde", "--va", "25", "--json")
    d = json.loads(out)
    assert rc == 0
    names = [m["name"] for m in d["modes"]]
    assert names == ["short_period", "phugoid", "roll", "spiral", "dutch_roll"]
    for m in d["modes"]:
        assert len(m["eigenvalue"]) == 2 and m["wn"] >= 0
        osc = m["eigenvalue"][1] != 0
        assert (m["period"] is not None) == osc and (m["time_constant"] is not None) == (not osc)


def test_tables_without_json(capsys):
    for cmd in ("trim", "linearize", "modes"):
        rc, out, _ = run(capsys, cmd, "--aircraft", "aerosonde", "--va", "25")
        assert rc == 0 and "aerosonde" in out and not out.lstrip().startswith("{")


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["trim", "--aircraft", "aerosonde", "--va", "5"], "TrimError"),
        (["trim", "--aircraft", "nope", "--va", "25"], "no such aircraft file"),
        (["trim", "--va", "25"], "required: --aircraft"),
        (["fly"], "invalid choice"),
        (["modes", "--aircraft", "aerosonde", "--va", "abc"], "invalid float value"),
    ],
)
def test_errors_exit_2_with_one_line(capsys, argv, needle):
    rc, out, err = run(capsys, *argv)
    assert rc == 2
    assert out == ""
    assert needle in err
    assert len(err.strip().splitlines()) == 1


def test_console_script_entry_point():
    r = subprocess.run([sys.executable, "-m", "fwctl", "trim", "--aircraft", "aerosonde", "--va", "3"],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_bench_json_contract(capsys):
    """`fwctl bench --json`: the MPC rows carry the issue's fields; the closed loop its figures, consistent with one
    another and with the shipped baseline (no wall-clock bound: that is the bench's job, not the suite's)."""
    from fwctl.bench.closed_loop import load_baseline

    rc = main(["bench", "--sections", "closed_loop,mpc", "--quick", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    d = json.loads(out)
    rows = d["mpc"]
    assert {(r["model"], r["N"]) for r in rows} == {(m, n) for m in ("lon", "lat", "full") for n in (10, 30, 50)}
    for r in rows:
        assert {"model", "N", "osqp_median_s", "osqp_p99_s", "cvxpy_median_s", "ratio", "warm_iters_median",
                "cold_iters_median"} <= set(r)  # fmt: skip
        assert r["osqp_median_s"] > 0 and r["cvxpy_median_s"] > 0
        assert r["ratio"] == pytest.approx(r["cvxpy_median_s"] / r["osqp_lockstep_median_s"], rel=1e-12)
    c = d["closed_loop"]
    assert c["realtime_factor"] == pytest.approx(60.0 / c["total_s"], rel=1e-12) and c["pid_step_median_s"] > 0
    assert c["per_step_total_s"] > c["pid_step_median_s"]  # the PID step is a part of the closed-loop step
    # thread CPU-time minima never exceed the wall-clock medians of the same runs (an invariant of the clocks).
    # The plant step alone is timed in other runs than the harness: on a loaded 2-core machine it was once slower
    # than the whole harness step (17.9 vs 12.3 us), so the two are not compared here -- the bench prints the ratio.
    assert 0 < c["plant_step_s"] and 0 < c["per_step_plant_harness_min_s"] <= c["per_step_plant_harness_s"]
    b = load_baseline()
    assert c["baseline"] == b and b["commit"] and b["per_step_total_s"] > b["plant_step_s"] > 0
    assert c["speedup_vs_baseline"] == pytest.approx(b["per_step_total_s"] / c["per_step_total_min_s"], rel=1e-12)
    assert 0 < c["per_step_total_same_law_min_s"] and c["speedup_vs_baseline_same_law"] > 0
    assert c["pid_step_python_median_s"] > 0 and c["per_step_total_python_law_min_s"] > 0
    assert c["pid_compiled_speedup"] > 0 and c["closed_loop_compiled_speedup"] > 0
