"""``fwctl tune``: requirements with units, the tunable parameters, the goals' values against ``fwctl analyze``, the
tuner restoring a detuned design, the JSON contract, the design file round trip, infeasible requirements, errors.

Budgets are small (a few to a few tens of evaluations) so that the file runs in well under a minute."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
import pytest

from fwctl.cli import main
from fwctl.design.tuning.objective import goal_passed, goal_score, overshoot, settling_time
from fwctl.design.tuning.parameters import docstring_units, tunable_parameters
from fwctl.design.tuning.requirements import KINDS, Goal, RequirementsFileError, load_requirements
from fwctl.model.params import load_aircraft


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _write(path, text):
    path.write_text(text, encoding="utf-8")
    return str(path)


# -- requirements -----------------------------------------------------------------------------------------------
def test_shipped_requirements_load_with_units(tmp_path):
    req = load_requirements(load_aircraft("aerosonde"))
    names = {g.name for g in req.goals}
    assert {"phase_margin_deg", "gain_margin_upper_db", "gain_margin_lower_db", "Ms", "Mt", "closed_loop_damping",
            "closed_loop_max_real", "crossover_max_rad_s", "overshoot_percent", "settling_time_s altitude",
            "actuator_rate_fraction", "simultaneous_disk_gain_margin_db"} <= names  # fmt: skip
    hard = {g.name for g in req.goals if g.hard}
    assert hard == {"phase_margin_deg", "gain_margin_upper_db", "gain_margin_lower_db", "Ms", "closed_loop_damping",
                    "closed_loop_max_real"}  # analyze's requirements are the hard goals  # fmt: skip
    assert req.steps["course"] == pytest.approx(math.radians(20.0), rel=1e-12)
    # a user's file in other units: converted to the canonical ones, reported in its own
    user = _write(tmp_path / "r.toml", '[requirements."phase_margin_deg theta_c"]\nlimit = 1.0\nunit = "rad"\n'
                  'hard = true\n[requirements.Mt]\nenabled = false\n'
                  '[requirements.steps]\naltitude = { value = 100.0, unit = "ft" }\n')  # fmt: skip
    req = load_requirements(load_aircraft("aerosonde"), user)
    g = next(g for g in req.goals if g.name == "phase_margin_deg theta_c")
    assert g.limit == pytest.approx(math.degrees(1.0), rel=1e-12) and g.shown(g.limit) == pytest.approx(1.0)
    assert "Mt" not in {x.name for x in req.goals}
    assert req.steps["altitude"] == pytest.approx(30.48, rel=1e-12)
    # the per-point goal replaces the generic one there only
    pts = {"margin": ("delta_e", "theta_c"), "actuator": ("delta_e",), "cascade": ("theta_c",), "reference": ()}
    pm = {x.name: x.limit for x in req.expand(pts) if x.kind == "phase_margin_deg"}
    assert pm == pytest.approx({"phase_margin_deg delta_e": 45.0, "phase_margin_deg theta_c": math.degrees(1.0)})


@pytest.mark.parametrize(("text", "needle"), [
    ('[requirements.phase_margin_deg]\nlimit = 45.0\nunit = "dB"\n', "bad unit 'dB' for phase_margin_deg"),
    ('[requirements.phase_margn_deg]\nlimit = 45.0\nunit = "deg"\n', "unknown goal 'phase_margn_deg'"),
    ('[requirements."phase_margin_deg delta_x"]\nlimit = 45.0\nunit = "deg"\n', "unknown point 'delta_x'"),
    ('[requirements.Ms]\nlimit = "2"\nunit = "-"\n', "[requirements.Ms.limit] must be a finite number"),
    ('[requirements.Ms]\nlimit = 2.0\nunit = "-"\nhardd = true\n', "[requirements.Ms.hardd] unknown key"),
])  # fmt: skip
def test_bad_requirements_file_is_a_clear_error(capsys, tmp_path, text, needle):
    path = _write(tmp_path / "bad.toml", text)
    with pytest.raises(RequirementsFileError, match=None) as exc:
        load_requirements(None, path)
    assert needle in str(exc.value) and "bad.toml" in str(exc.value)
    code, out, err = _run(capsys, "tune", "--aircraft", "aerosonde", "--controller", "lqr", "--requirements", path,
                          "--json")  # fmt: skip
    assert code == 2 and out == "" and needle in err and err.startswith("fwctl tune: ")


def test_goal_scores_and_passes():
    pm = Goal("phase_margin_deg", "delta_e", 45.0, "deg", True)
    assert goal_passed(pm, -50.0, True) and not goal_passed(pm, 40.0, True) and not goal_passed(pm, 50.0, False)
    assert goal_score(pm, 45.0) == pytest.approx(1.0) and goal_score(pm, 22.5) == pytest.approx(1.5)
    gl = Goal("gain_margin_lower_db", "delta_e", -6.0, "dB", True)
    assert goal_passed(gl, -math.inf, True) and goal_score(gl, -math.inf) == 0.0 and goal_score(gl, 0.0) == 2.0
    st = Goal("closed_loop_max_real", "", 0.0, "1/s", True)
    assert not goal_passed(st, 0.0, True) and goal_passed(st, -1e-3, False)
    assert set(KINDS) >= {g.kind for g in (pm, gl, st)}


def test_step_metrics_of_known_responses():
    t = np.arange(0.0, 30.0, 0.001)
    tau = 2.0
    first = 1.0 - np.exp(-t / tau)  # settles into 2 % at tau ln 50, no overshoot
    assert settling_time(t, first) == pytest.approx(tau * math.log(50.0), abs=2e-3)
    assert overshoot(first) == 0.0
    zeta, wn = 0.5, 2.0
    wd = wn * math.sqrt(1 - zeta**2)
    second = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    assert overshoot(second) == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-4)
    assert settling_time(t[:1000], second[:1000]) == pytest.approx(t[999] + 0.001)  # not settled in 1 s


# -- parameters -------------------------------------------------------------------------------------------------
def test_parameters_are_found_in_any_settings_dataclass():
    @dataclasses.dataclass(frozen=True)
    class Settings:
        """Made-up settings.

        Attributes
        ----------
        zeta : float
            Damping ratio [-], at most 2.
        tau : float
            Time constant [s].
        wc, wb : float
            Crossovers [rad/s, Hz].
        mode : str
            Not a number.
        """

        zeta: float = 0.8
        tau: float = 2.0
        wc: float = 1.0
        wb: float = math.inf
        mode: str = "a"
        on: bool = True

        def __post_init__(self) -> None:
            if not 0 < self.zeta <= 2:
                raise ValueError("zeta")

    params = {p.name: p for p in tunable_parameters(Settings(), span=5.0)}
    assert set(params) == {"zeta", "tau", "wc"}  # finite positive floats only
    assert params["zeta"].upper == pytest.approx(2.0, rel=1e-6) and params["zeta"].lower == pytest.approx(0.16)
    assert params["tau"].unit == "s" and params["wc"].unit == "rad/s"
    assert docstring_units(Settings)["wb"] == "Hz"


def test_pid_and_bryson_parameters_with_units():
    from fwctl.design.linear_settings import BrysonWeights
    from fwctl.design.pid_design import PIDDesign

    pid = {p.name: p for p in tunable_parameters(PIDDesign())}
    assert {"e_phi_max", "zeta_theta", "W_h", "wn_V", "tau_washout"} <= set(pid)
    assert pid["e_phi_max"].unit == "rad" and pid["wn_V"].unit == "rad/s" and pid["W_h"].lower > 1.0
    w = {p.name: p for p in tunable_parameters(BrysonWeights())}
    assert "pd" not in w and w["course_int"].unit == "rad s" and w["rate_t"].unit == "1/s"


# -- against analyze, and the CLI -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def lqr_run(tmp_path_factory):
    """A short tuning of the Aerosonde LQR with its design file (the JSON contract and the round trip)."""
    d = tmp_path_factory.mktemp("tune")
    out = d / "lqr.toml"
    import contextlib
    import io

    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = main(["tune", "--aircraft", "aerosonde", "--controller", "lqr", "--compute-delay", "--json",
                     "--max-evaluations", "6", "--out", str(out)])  # fmt: skip
    return code, buf.getvalue(), err.getvalue(), out


def test_tune_json_contract(lqr_run):
    code, out, err, path = lqr_run
    assert code == 0, err
    d = json.loads(out)  # JSON alone on stdout
    assert {"aircraft", "controller", "parameters", "requirements", "evaluations", "seconds"} <= set(d)
    assert d["aircraft"] == "aerosonde" and d["controller"] == "lqr" and "worst_case" not in d
    assert 1 <= d["evaluations"] <= 6 and d["seconds"] > 0
    for name, p in d["parameters"].items():
        assert set(p) >= {"before", "after", "unit"}, name
    assert d["parameters"]["delta_a"]["unit"] == "rad"
    for r in d["requirements"]:
        assert set(r) >= {"name", "limit", "unit", "hard", "before", "after", "pass_before", "pass_after"}
    assert "fwctl tune:" in err and f"wrote {path}" in err  # progress on stderr


def test_design_file_round_trips_through_analyze(capsys, lqr_run):
    code, out, err, path = lqr_run
    tuned = {r["name"]: r["after"] for r in json.loads(out)["requirements"]}
    text = path.read_text()
    assert "[design.lqr]" in text
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "lqr", "--compute-delay",
                          "--design", str(path), "--no-sensitivity", "--json")  # fmt: skip
    assert code == 0, err
    common = [r for r in json.loads(out)["requirements"] if r["name"] in tuned]
    assert len(common) >= 16  # margins at 5 break points, Ms, stability
    for r in common:
        if r["value"] is None:
            assert tuned[r["name"]] is None, r["name"]
        else:  # the same loop analysed on the same grid: equal to round-off
            assert tuned[r["name"]] == pytest.approx(r["value"], rel=1e-9, abs=1e-9), r["name"]


def test_tuner_restores_a_detuned_lqr(capsys, tmp_path):
    """A bank deviation of 0.005 rad (the LQR's weight on phi x ~5000): the servo-aware Aerosonde LQR fails its
    aileron margins and Ms with the computation delay (GM+ 3.6 dB, PM 39.8 deg, Ms 2.95); tuning that weight
    restores every hard requirement. (Aileron and rudder deviations x3 no longer do it: the LQR designed on the
    servos and the delay keeps its margins.)"""
    detuned = _write(tmp_path / "detuned.toml", "[design.lqr]\nphi = 0.005\n")
    code, out, err = _run(
        capsys,
        "tune",
        "--aircraft",
        "aerosonde",
        "--controller",
        "lqr",
        "--design",
        detuned,
        "--compute-delay",
        "--parameters",
        "phi",
        "--max-evaluations",
        "25",
        "--json",
    )
    assert code == 0, err
    d = json.loads(out)
    hard = [r for r in d["requirements"] if r["hard"]]
    assert not all(r["pass_before"] for r in hard)
    assert {r["name"] for r in hard if not r["pass_before"]} >= {"Ms", "phase_margin_deg delta_a"}
    assert all(r["pass_after"] for r in hard), [r["name"] for r in hard if not r["pass_after"]]
    assert d["parameters"]["phi"]["after"] > 0.005


def test_infeasible_requirements_exit_0_naming_the_binding_goal(capsys, tmp_path):
    req = _write(tmp_path / "pm89.toml", '[requirements.phase_margin_deg]\nlimit = 89.0\nunit = "deg"\nhard = true\n')
    code, out, err = _run(capsys, "tune", "--aircraft", "aerosonde", "--controller", "lqr", "--requirements", req,
                          "--max-evaluations", "8", "--json")  # fmt: skip
    assert code == 0, err
    d = json.loads(out)
    failing = [r for r in d["requirements"] if not r["pass_after"]]
    assert any(r["name"].startswith("phase_margin_deg") and r["hard"] for r in failing)
    assert d["binding"].startswith("phase_margin_deg ") and d["binding"] in d["message"]
    assert "binding goal is phase_margin_deg" in err


def test_robust_worst_case(capsys):
    code, out, err = _run(capsys, "tune", "--aircraft", "aerosonde", "--controller", "lqr", "--robust", "4",
                          "--max-evaluations", "2", "--json")  # fmt: skip
    assert code == 0, err
    d = json.loads(out)
    wc = d["worst_case"]
    assert wc["perturbed"] == 4 and wc["evaluated_on"] == 5
    assert "the 3 perturbed ones worst at the start" in err  # the search's active set
    for name, r in wc["requirements"].items():  # the reported values are the worst over all five
        g = next(x for x in d["requirements"] if x["name"] == name)
        assert g["before"] == r["worst_before"] and g["after"] == r["worst_after"], name
    r = wc["requirements"]["Ms"]
    assert r["worst_before"] >= r["nominal_before"] and r["worst_on_before"] in {"nominal"} | {
        f"run{i:06d}" for i in range(4)
    }
    pm = wc["requirements"]["phase_margin_deg delta_e"]
    assert abs(pm["worst_after"]) <= abs(pm["nominal_after"])


def test_design_flag_merges_over_the_aircraft(tmp_path):
    from fwctl.cli.common import CLIError, apply_design
    from fwctl.design.registry import linear_weights
    from fwctl.model.errors import AircraftFileError

    path = _write(tmp_path / "d.toml", "[design.lqr]\ncourse = 0.5\n[design.pid]\nzeta_phi = 1.1\n")
    args = argparse.Namespace(aircraft="x8", design=path)
    apply_design(args, "simulate")
    ac = load_aircraft(args.aircraft)
    assert ac.name == "x8" and ac.design.for_controller("pid")["zeta_phi"] == 1.1
    assert linear_weights(ac, "lqr", 18.0).course == 0.5
    x8 = load_aircraft("x8").design.for_controller("pid")
    assert {k: v for k, v in ac.design.for_controller("pid").items() if k != "zeta_phi"} == {
        k: v for k, v in x8.items() if k != "zeta_phi"
    }  # the aircraft's other choices kept
    bad = _write(tmp_path / "bad.toml", "[design.lqr]\ncourse_typo = 0.5\n")
    args = argparse.Namespace(aircraft="aerosonde", design=bad)
    apply_design(args, "analyze")
    with pytest.raises(AircraftFileError, match=r"design\.lqr\.course_typo\] unknown key"):
        linear_weights(load_aircraft(args.aircraft), "lqr", 25.0)
    with pytest.raises(CLIError, match="no such design file"):
        apply_design(argparse.Namespace(aircraft="aerosonde", design=str(tmp_path / "none.toml")), "simulate")


def test_aircraft_file_overrides_the_shipped_requirements(tmp_path):
    from importlib import resources

    text = (resources.files("fwctl") / "data" / "aerosonde.toml").read_text(encoding="utf-8")
    path = _write(tmp_path / "mine.toml", text + '\n[requirements.Ms]\nlimit = 1.6\nunit = "-"\nhard = true\n'
                  '[requirements.steps]\ncourse = { value = 0.5, unit = "rad" }\n')  # fmt: skip
    ac = load_aircraft(path)  # the loader accepts the table and leaves it to fwctl.design.tuning
    req = load_requirements(ac)
    assert next(g for g in req.goals if g.name == "Ms").limit == 1.6 and req.steps["course"] == 0.5
    assert req.sources == ("requirements.toml", path)
    bad = _write(tmp_path / "bad.toml", text + '\n[requirements.Ms]\nlimit = 1.6\nunit = "dB"\n')
    with pytest.raises(RequirementsFileError, match=r"bad\.toml: \[requirements\.Ms\.unit\] bad unit 'dB'"):
        load_requirements(load_aircraft(bad))


def test_analyze_sensitivities_follow_a_design_file(capsys, tmp_path):
    """The sensitivities re-make the LQR with the aircraft's (here the design file's) weights: the detuned bank
    weight is named as a parameter the failing aileron phase margin is most sensitive to."""
    detuned = _write(tmp_path / "detuned.toml", "[design.lqr]\nphi = 0.005\n")
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "lqr", "--design", detuned,
                          "--compute-delay", "--json")  # fmt: skip
    assert code == 0, err
    r = next(r for r in json.loads(out)["requirements"] if r["name"] == "phase_margin_deg delta_a")
    assert not r["pass"]
    top = {x["parameter"]: x for x in r["sensitive_to"]}
    assert "phi" in top and top["phi"]["value"] == 0.005 and top["phi"]["direction"] == "raise", r["sensitive_to"]


def test_simulate_flies_the_design_file(capsys, tmp_path):
    """``simulate --design`` flies the file's design: the detuned LQR (aileron / rudder weights / 9) works its
    aileron harder in the course step than the shipped one, and its JSON is otherwise the same contract."""
    detuned = _write(tmp_path / "detuned.toml", "[design.lqr]\ndelta_a = 0.6\ndelta_r = 0.6\n")
    docs = []
    for extra in ((), ("--design", detuned)):
        code, out, err = _run(capsys, "simulate", "--aircraft", "aerosonde", "--controller", "lqr", "--scenario",
                              "course-step", "--duration", "6", "--json", *extra)  # fmt: skip
        assert code == 0, err
        docs.append(json.loads(out))
    shipped, tuned = (d["metrics"]["total_variation"]["delta_a"] for d in docs)
    assert tuned > 1.2 * shipped
    assert docs[0]["metrics"].keys() == docs[1]["metrics"].keys()
