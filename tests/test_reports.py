"""Reports: the seed simulation project, the controller comparison, Monte-Carlo campaigns, the simulate CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.cli import main
from fwctl.model.perturb import perturbed_aircraft
from fwctl.reports.compare import write_report
from fwctl.reports.montecarlo import write_montecarlo_report
from fwctl.reports.seed_project import write_seed_project
from fwctl.sim.verdict import VERDICTS
from fwctl.studies.compare import CompareConfig, robustness_studies, run_comparison
from fwctl.studies.montecarlo import run_montecarlo


def _capture_figures(monkeypatch, *modules):
    """Record (figure, path) of every ``save_figure`` the given modules call (and still write the file)."""
    from fwctl.plotting.figure import save_figure

    saved = []

    def spy(fig, path, **kw):
        out = save_figure(fig, path, **kw)
        saved.append((fig, out))
        return out

    for mod in modules:
        monkeypatch.setattr(f"{mod}.save_figure", spy)
    return saved


def test_seed_project_report(tmp_path, monkeypatch):
    """The report's tables, and its mode figures by content: the input panel is the excitation of
    fwctl.model.excite.EXCITATIONS (a pulse or doublet from t = 0.5 s, rebuilt here from its amplitude and width),
    the state panels move, and each PNG shows the figure's curves where they must be (tests/figcheck.py)."""
    from figcheck import assert_png_shows_lines

    from fwctl.model.excite import EXCITATIONS

    saved = _capture_figures(monkeypatch, "fwctl.reports.seed_project")
    path = write_seed_project(tmp_path)
    text = path.read_text()
    for section in ("## 1. Trim", "## 2. Transfer functions", "## 3. State-space models", "## 4. Modes"):
        assert section in text
    figs = {p.name: f for f, p in saved}
    for mode in ("short_period", "phugoid", "roll", "spiral", "dutch_roll"):
        assert f"| {mode} |" in text
        name = f"mode_{mode}.png"
        assert (tmp_path / "figures" / name).is_file() and name in figs
        fig, exc = figs[name], EXCITATIONS[mode]
        t_in = fig.axes[-1].get_lines()[0].get_xdata()
        u_in = fig.axes[-1].get_lines()[0].get_ydata()
        a, w = math.degrees(exc.amplitude), exc.width
        expect = np.where((t_in >= 0.5) & (t_in < 0.5 + w), a, 0.0)
        if exc.doublet:
            expect = np.where((t_in >= 0.5 + w) & (t_in < 0.5 + 2 * w), -a, expect)
        np.testing.assert_allclose(u_in, expect, atol=1e-12)
        assert t_in[-1] == pytest.approx(exc.duration)
        for ax in fig.axes[:-1]:
            nonlinear, linear = (ln.get_ydata() for ln in ax.get_lines()[:2])
            assert len(nonlinear) == len(t_in) and np.ptp(nonlinear) > 0
        assert assert_png_shows_lines(fig, tmp_path / "figures" / name) == 5  # four nonlinear states, the input
    assert "beyond the actuator limit" in text  # the 17 m/s, 150 m trim needs -25.1 deg of elevator


def test_comparison_report_subset(tmp_path, monkeypatch):
    from figcheck import assert_png_shows_lines

    from fwctl.design.protocol import Ref
    from fwctl.sim.scenario import standard_scenario

    saved = _capture_figures(monkeypatch, "fwctl.plotting.figure", "fwctl.reports.robustness",
                             "fwctl.reports.compare_summary")  # fmt: skip (the runs' figures import it late)
    cfg = CompareConfig(aircraft=("aerosonde",), controllers=("pid", "lqr"), scenarios=("altitude-step",),
                        estimators=("truth",), turbulence=("none",), robustness_runs=0,
                        linear_scenarios=("altitude-step",))  # fmt: skip
    comparison = run_comparison(cfg, tmp_path, progress=False, n_workers=0)  # on Dask: tests/test_compare_dask.py
    records = comparison.records
    assert len(records) == 2 and {r["controller"] for r in records} == {"pid", "lqr"}
    assert comparison.config is cfg and comparison.elapsed_s > 0
    assert comparison.verdict_counts() == {"settled": 2}  # the closed-loop PID's pitch no longer rings
    path = write_report(comparison, robustness_studies(cfg), tmp_path)
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc == json.loads(json.dumps(comparison.to_json())) and list(doc) == ["config", "runs"]
    assert doc["config"]["controllers"] == ["pid", "lqr"] and len(doc["runs"]) == 2
    md = path.read_text()
    assert "### robustness (aerosonde)" in md and "| lqr | delta_e |" in md  # issue 13's section
    # issue 26's envelope section: the scheduled designs pass at the 4 grid points, linked from the contents (the
    # fixed cruise PID fails at 18 m/s: measured Ms 2.15 and 3.8 deg at theta_c; at 30 m/s it passes since the robust
    # Aerosonde PID's softer pitch loop, Ms 1.86)
    assert "### aerosonde: across the envelope (scheduled vs fixed)" in md and "(#aerosonde-across-the-envelope" in md
    assert "| pid | 4 | 4 | 3 | 18 / 100 | nowhere |" in md and "| lqr | 4 | 4 |" in md
    assert (tmp_path / "figures" / "robustness_aerosonde_pid_nyquist.png").exists()
    # the linear closed loop of each design beside its flight (with the runs' computation delay)
    assert "#### linear prediction beside the nonlinear flight (aerosonde)" in md and "with the runs' computation" in md
    assert "| lqr | altitude-step | altitude | 20 m |" in md
    assert (tmp_path / "figures" / "linear_vs_nonlinear_aerosonde_lqr_altitude-step.png").exists()
    assert "the same actuators, the aircraft file's (aerosonde: second-order surface servos (omega0 40 rad/s" in md
    assert "| lqr | truth | none | settled |" in md  # every table has the verdict
    assert md.index("## Summary") < md.index("## Metrics") < md.index("## aerosonde")  # the report opens with it
    assert "### Ranking per criterion" in md and (tmp_path / "figures" / "aerosonde_radar.png").exists()
    assert "Winner: " not in md  # no single made-up score
    page = (tmp_path / "report.html").read_text()
    assert 'id="aerosonde-altitude-step"' in page and 'href="#aerosonde-altitude-step"' in page  # section links
    assert 'class="v" style="background:#b7e1b0">settled' in page  # verdict cells coloured
    assert (tmp_path / "figures" / "aerosonde_altitude-step_truth_none.png").exists()
    data = json.loads((tmp_path / "results.json").read_text())
    m = data["runs"][0]["metrics"]
    assert {"altitude", "course", "airspeed", "control_effort", "compute_time_median_s"} <= set(m)
    assert "<table>" in (tmp_path / "report.html").read_text()
    # harness realism (issue 11): the comparison flies with one sample of computation delay and says so
    assert all(r["compute_delay"] for r in records) and "Computation delay: on" in md and "pid 10 ms" in md
    # the figures by content: every file shows its figure's curves (tests/figcheck.py) ...
    figs = {p.name: f for f, p in saved}
    for name in ("aerosonde_altitude-step_truth_none.png", "robustness_aerosonde_pid_nyquist.png",
                 "linear_vs_nonlinear_aerosonde_lqr_altitude-step.png", "aerosonde_radar.png"):  # fmt: skip
        assert name in figs and (tmp_path / "figures" / name).is_file(), name
    for f, p in saved:
        assert_png_shows_lines(f, p)
    # ... and the runs' figure holds both flights and the scenario's reference (20 m step of the standard scenario)
    alt = figs["aerosonde_altitude-step_truth_none.png"].axes[0]
    flights = {ln.get_label(): ln for ln in alt.get_lines() if ln.get_linestyle() == "-"}
    ref_line = next(ln for ln in alt.get_lines() if ln.get_label() == "reference")
    sc = standard_scenario("altitude-step", shipped_aircraft("aerosonde"))
    t = ref_line.get_xdata()
    np.testing.assert_allclose(ref_line.get_ydata(), sc.reference.sample(t)[:, Ref.ALTITUDE], atol=1e-9)
    assert np.ptp(ref_line.get_ydata()) == pytest.approx(20.0)
    assert set(flights) == {"pid", "lqr"}
    for ln in flights.values():
        assert abs(ln.get_ydata()[-1] - ref_line.get_ydata()[-1]) < 1.0  # both settled on the new altitude


def test_perturbation_is_applied_and_recorded(aerosonde):
    f = {"CL_alpha": 1.1, "Cm_alpha": 0.9, "mass": 1.05}
    p = perturbed_aircraft(aerosonde, f)
    assert p.aero.CL_alpha == pytest.approx(5.61 * 1.1) and p.aero.Cm_alpha == pytest.approx(-2.74 * 0.9)
    assert p.mass.m == pytest.approx(11.0 * 1.05) and p.aero.CD_p == aerosonde.aero.CD_p


@pytest.mark.slow
def test_montecarlo_through_an_external_dask_scheduler(tmp_path):
    """A real `dask scheduler` and `dask worker` as separate processes on loopback run a small campaign of the
    real flight task through the scheduler address; then the campaign resumes without re-running anything."""
    from test_campaign import _start_cluster

    logs = tmp_path / "cluster_logs"
    logs.mkdir()
    cluster = _start_cluster(logs, n_workers=1)
    try:
        out = tmp_path / "mc"
        s = run_montecarlo("aerosonde", ("pid",), "altitude-step", 2, out, scheduler=cluster.address,
                           progress=False)  # fmt: skip
        write_montecarlo_report(out, s)
        assert s.n_ok == 2 and s.groups["pid"]["n_runs"] == 2
        assert sum(s.groups["pid"]["verdicts"].values()) == 2  # every run has its verdict
        assert s.campaign.scheduler == cluster.address
        doc = json.loads((out / "summary.json").read_text())
        assert list(doc) == ["n_records", "n_ok", "n_error", "groups", "campaign"]
        assert doc["campaign"]["perturbed"] == ["aero", "mass", "inertia", "cg"] and doc["campaign"]["runs"] == 2
        lines = (out / "results.jsonl").read_text().splitlines()
        recs = [json.loads(x) for x in lines]
        assert sorted(r["run_id"] for r in recs) == ["run000000", "run000001"]
        assert all("mass" in r["params"] and "CL_alpha" in r["params"] for r in recs)
        assert (out / "report.md").exists() and (out / "figures" / "hist_altitude_rms_error.png").exists()
        s2 = run_montecarlo("aerosonde", ("pid",), "altitude-step", 2, out, scheduler=cluster.address,
                            progress=False)  # fmt: skip
        assert s2.campaign.n_run_now == 0 and s2.campaign.n_skipped == 2
    finally:
        cluster.stop()


def test_simulate_json_contract(capsys):
    rc = main(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "altitude-step",
               "--duration", "20", "--json"])  # fmt: skip
    out, err = capsys.readouterr()
    assert rc == 0, err
    d = json.loads(out)
    assert {"scenario", "controller", "aircraft", "diverged", "reason", "metrics"} <= set(d)
    assert {"verdict", "verdict_detail"} <= set(d)
    assert d["verdict"] in VERDICTS
    m = d["metrics"]
    assert set(m["saturation"]) == {"delta_e", "delta_a", "delta_r", "delta_t", "total"}
    assert all(set(v) == {"position", "rate"} and 0.0 <= v["position"] <= 1.0 for v in m["saturation"].values())
    assert set(m["envelope"]) == {"phi_max_used", "alpha_max_used"} and m["envelope"]["alpha_max_used"] < 0.5  # rad
    assert m["saturation_fraction"] == m["saturation"]["total"]["position"]
    for ch in ("altitude", "course", "airspeed"):
        assert set(m[ch]) == {"rise_time", "overshoot", "settling_time", "steady_state_error", "rms_error"}
    for k in ("control_effort", "saturation_fraction", "compute_time_median_s", "compute_time_p99_s"):
        assert isinstance(m[k], float)
    assert d["compute_delay"] is False and d["estimator_inputs"] is None  # additive fields (issue 11)


def test_simulate_start_in_a_steady_wind_says_the_crab(capsys):
    rc = main(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "gust-rejection",
               "--turbulence", "none", "--steady-wind", "0", "5", "0", "--duration", "2", "--json"])  # fmt: skip
    out, err = capsys.readouterr()
    assert rc == 0, err
    st = json.loads(out)["start"]
    assert st["wind"] == [0.0, 5.0, 0.0] and abs(st["course"]) < 1e-9
    assert abs(math.degrees(st["crab"]) - 11.54) < 0.01 and abs(st["heading"] + st["crab"]) < 1e-12
    rc = main(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "gust-rejection",
               "--turbulence", "none", "--steady-wind", "0", "5", "0", "--duration", "2"])  # fmt: skip
    out, _ = capsys.readouterr()
    assert "heading -11.54 deg, course 0.00 deg, crab 11.54 deg" in out


def test_simulate_reports_the_estimator_time_and_the_delay(capsys):
    rc = main(["simulate", "--aircraft", "aerosonde", "--controller", "lqr", "--scenario", "altitude-step",
               "--duration", "3", "--estimator", "ekf", "--compute-delay", "--json"])  # fmt: skip
    out, err = capsys.readouterr()
    assert rc == 0, err
    d = json.loads(out)
    m = d["metrics"]
    assert d["compute_delay"] is True and d["estimator_inputs"] == "commanded"
    assert 0 < m["estimator_compute_time_median_s"] <= m["estimator_compute_time_p99_s"]
    rc = main(["simulate", "--aircraft", "aerosonde", "--controller", "lqr", "--scenario", "altitude-step",
               "--duration", "3", "--estimator", "ekf", "--compute-delay"])  # fmt: skip
    out, _ = capsys.readouterr()
    assert rc == 0 and "estimator step median" in out and "computation delay 1 controller sample" in out


@pytest.mark.parametrize(
    ("flag", "value", "needle"),
    [
        ("--controller", "fuzzy", "valid: pid, lqr, mpc, mpc-cvxpy"),
        ("--scenario", "barrel-roll", "valid: altitude-step, course-step, airspeed-step, climbing-turn"),
        ("--wind", "hurricane", "valid: none, light, moderate, severe"),
        ("--estimator", "oracle", "valid: truth, ekf"),
    ],
)
def test_simulate_unknown_names_exit_2(capsys, flag, value, needle):
    args = {"--controller": "pid", "--scenario": "altitude-step"}
    args[flag] = value
    argv = ["simulate", "--aircraft", "aerosonde"] + [x for kv in args.items() for x in kv]
    rc = main(argv)
    _, err = capsys.readouterr()
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_the_montecarlo_report_says_what_was_perturbed():
    """The sentence follows --perturb and --spread (it once said "every aerodynamic derivative and the mass"
    whatever was drawn)."""
    from fwctl.reports.montecarlo import perturbation_words

    assert perturbation_words(("mass",), 0.1) == "the mass by up to +-10 %"
    s = perturbation_words(("aero", "inertia", "cg"), 0.2)
    assert "every aerodynamic derivative and the mass distribution" in s and "+-20 %" in s
    assert "moves the CG by up to +-10 % of the mean aerodynamic chord" in s and "the mass by" not in s
    assert perturbation_words((), 0.1) == "nothing (nominal aircraft)"
