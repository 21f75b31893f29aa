"""Missions flown in the harness (issue 25): the done-when figures on the Aerosonde with PID inner loops.

* 5 m/s steady wind, light turbulence: cross-track RMS <= 1 m on a straight line and <= 2 m on an orbit
  for each of vf, l1 and npfg (the shipped line and orbit missions, shortened: 1 km and 1.25 turns);
* every waypoint of every shipped mission reached (NPFG; all three laws in the slow test);
* wind 1.2x the airspeed: NPFG neither diverges nor stalls and reports a bearing feasibility below 1;
  vector field and L1 end with a verdict, not an exception;
* ``fwctl mission --json`` prints exactly the issue's fields.
"""

from __future__ import annotations

import io
import json
import math
from contextlib import redirect_stdout
from dataclasses import replace

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.cli.app import main
from fwctl.design.envelope import envelope
from fwctl.guidance import Waypoint
from fwctl.sim.mission import fly_mission
from fwctl.sim.mission_file import MISSIONS, load_mission

LAWS = ("vf", "l1", "npfg")


@pytest.fixture(scope="module")
def aerosonde():
    return shipped_aircraft("aerosonde")


@pytest.fixture(scope="module")
def short_line(aerosonde):
    spec = load_mission("line-crosswind", aerosonde)
    return replace(spec, waypoints=(spec.waypoints[0], Waypoint(1000.0, 0.0, 100.0)))


@pytest.fixture(scope="module")
def short_orbit(aerosonde):
    spec = load_mission("orbit-steady-wind", aerosonde)
    return replace(spec, orbits=(replace(spec.orbits[0], turns=1.25),))


@pytest.mark.parametrize("law", LAWS)
def test_line_in_wind_and_light_turbulence(aerosonde, short_line, law):
    r = fly_mission(aerosonde, "pid", short_line, guidance=law, steady_wind=(0.0, 5.0, 0.0), turbulence="light")
    j = r.to_json()
    assert j["verdict"] == "completed" and j["waypoints_reached"] == 2
    # the done-when bound for every law (flown: vf 0.06, l1 0.06, npfg 0.19 m; with the PID's course prefilter left in
    # the guidance loop npfg flew 1.76 m)
    assert j["cross_track_rms_m"] <= 1.0
    assert (j["bearing_feasibility_min"] is None) == (law != "npfg")


@pytest.mark.parametrize("law", LAWS)
def test_orbit_in_wind_and_light_turbulence(aerosonde, short_orbit, law):
    r = fly_mission(aerosonde, "pid", short_orbit, guidance=law, steady_wind=(0.0, 5.0, 0.0), turbulence="light")
    j = r.to_json()
    assert j["verdict"] == "completed" and j["metrics"]["orbits_flown"] == 1
    # the done-when bound for every law (flown: vf 0.26, l1 0.19, npfg 0.29 m; with the course prefilter in the loop
    # and no bank feed-forward vf flew 3.0 m and npfg 3.9 m)
    assert j["cross_track_rms_m"] <= 2.0
    # the orbit counts its 1.25 turns: its duration is at least the turns' length at the highest ground speed
    assert j["legs"][0]["duration_s"] >= 1.25 * 2 * math.pi * 200.0 / 30.0


@pytest.mark.slow
@pytest.mark.parametrize("mission", [m for m in MISSIONS if m != "line-strong-headwind"])
def test_every_waypoint_of_shipped_missions_reached(aerosonde, mission):
    j = fly_mission(aerosonde, "pid", mission, guidance="npfg").to_json()
    assert j["verdict"] == "completed", j["metrics"]["verdict_detail"]
    assert j["waypoints_reached"] == j["waypoints_total"]
    assert j["metrics"]["orbits_flown"] == j["metrics"]["orbits_total"]


@pytest.mark.slow
@pytest.mark.parametrize("law", ("vf", "l1"))
@pytest.mark.parametrize("mission", [m for m in MISSIONS if m != "line-strong-headwind"])
def test_every_waypoint_reached_vf_l1(aerosonde, mission, law):
    j = fly_mission(aerosonde, "pid", mission, guidance=law).to_json()
    assert j["verdict"] == "completed" and j["waypoints_reached"] == j["waypoints_total"]


def test_npfg_in_wind_beyond_the_airspeed(aerosonde):
    spec = load_mission("line-strong-headwind", aerosonde)
    assert math.hypot(*spec.steady_wind[:2]) == pytest.approx(1.2 * spec.start_va)
    r = fly_mission(aerosonde, "pid", spec, guidance="npfg")
    j = r.to_json()
    assert j["verdict"] == "completed" and j["waypoints_reached"] == 2  # neither diverged nor stalled
    assert j["bearing_feasibility_min"] < 1.0
    assert j["metrics"]["airspeed_min_mps"] > envelope(aerosonde).Va_min
    assert j["metrics"]["airspeed_max_mps"] > 1.2 * spec.start_va  # it raised the airspeed to make progress


@pytest.mark.parametrize("law", ("vf", "l1"))
def test_course_laws_in_wind_beyond_the_airspeed_end_with_a_verdict(aerosonde, law):
    j = fly_mission(aerosonde, "pid", "line-strong-headwind", guidance=law, duration=60.0).to_json()
    assert j["verdict"] in ("completed", "incomplete", "diverged")
    assert j["bearing_feasibility_min"] is None


_SHORT = """# a short mission for the CLI tests
name = "short"
path = "fillets"
radius = 100.0
[[waypoint]]
n = 0.0
e = 0.0
altitude = 100.0
[[waypoint]]
n = 300.0
e = 0.0
altitude = 100.0
[[waypoint]]
n = 300.0
e = 300.0
altitude = 100.0
"""


@pytest.fixture()
def short_file(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text(_SHORT)
    return str(p)


def test_cli_json_fields(short_file):
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(["mission", "--aircraft", "aerosonde", "--controller", "pid", "--mission", short_file,
                     "--guidance", "l1", "--turbulence", "none", "--steady-wind", "0", "3", "0", "--json"])  # fmt: skip
    assert code == 0
    d = json.loads(buf.getvalue())
    assert set(d) == {
        "aircraft",
        "controller",
        "guidance",
        "longitudinal",
        "mission",
        "verdict",
        "cross_track_rms_m",
        "cross_track_max_m",
        "altitude_rms_m",
        "airspeed_rms_mps",
        "waypoints_reached",
        "waypoints_total",
        "duration_s",
        "ground_speed_min_mps",
        "bearing_feasibility_min",
        "legs",
        "metrics",
    }
    assert d["guidance"] == "l1" and d["longitudinal"] == "default" and d["bearing_feasibility_min"] is None
    assert set(d["legs"][0]) == {"index", "kind", "cross_track_rms_m", "cross_track_max_m", "duration_s"}
    assert d["metrics"]["wind_steady_ned_mps"] == [0.0, 3.0, 0.0]


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--guidance", "pp"], "unknown guidance law 'pp'; valid: vf, l1, npfg"),
        (["--longitudinal", "x"], "unknown longitudinal loop"),
        (["--mission", "nowhere.toml"], "unknown mission 'nowhere.toml'"),
    ],
)
def test_cli_errors(argv, msg, capsys):
    base = ["mission", "--aircraft", "aerosonde", "--controller", "pid", "--mission", "line-crosswind"]
    args = base + argv if "--mission" not in argv else base[:-2] + argv
    assert main(args) == 2
    assert msg in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("law", LAWS)
def test_orbit_with_tecs_gets_the_bank_feedforward(aerosonde, short_orbit, law):
    """TECS's own course loop takes the guidance's bank feed-forward as the PID's does (TECSController.
    set_bank_feedforward): the orbit within the done-when bound (flown: vf 0.16, l1 0.10, npfg 0.21 m on the shipped
    orbit-steady-wind in light turbulence; without the feed-forward 2-4.5 m)."""
    r = fly_mission(aerosonde, "pid", short_orbit, guidance=law, longitudinal="tecs", steady_wind=(0.0, 5.0, 0.0),
                    turbulence="light")  # fmt: skip
    j = r.to_json()
    assert j["verdict"] == "completed" and j["longitudinal"] == "tecs"
    assert j["cross_track_rms_m"] <= 2.0


@pytest.mark.slow
def test_mission_with_tecs_and_ekf(aerosonde, short_line):
    """TECS as the longitudinal loop, then the EKF's estimates instead of the true state: the same line is flown."""
    j = fly_mission(aerosonde, "pid", short_line, guidance="npfg", longitudinal="tecs").to_json()
    assert j["verdict"] == "completed" and j["longitudinal"] == "tecs"
    assert j["cross_track_rms_m"] <= 1.0 and j["altitude_rms_m"] <= 1.0
    shorter = replace(short_line, waypoints=(short_line.waypoints[0], Waypoint(400.0, 0.0, 100.0)))
    j = fly_mission(aerosonde, "pid", shorter, guidance="l1", estimator="ekf").to_json()
    assert j["verdict"] == "completed" and j["metrics"]["estimator"] == "ekf"
    assert j["cross_track_rms_m"] <= 2.0
    with pytest.raises(ValueError, match="attitude-command mode"):
        fly_mission(aerosonde, "nmpc", short_line, longitudinal="tecs")


def test_cli_save_and_plot(tmp_path, short_file):
    buf = io.StringIO()
    with redirect_stdout(buf):
        code = main(["mission", "--aircraft", "aerosonde", "--controller", "pid", "--mission", short_file,
                     "--guidance", "vf", "--save", str(tmp_path / "run.npz"), "--plot", str(tmp_path / "fig"),
                     "--json"])  # fmt: skip
    assert code == 0
    d = json.loads(buf.getvalue())
    assert {p.rsplit("/", 1)[-1] for p in d["plots"]} == {"ground_track.png", "altitude.png", "airspeed.png"}
    # the written figures show the curves of the same flight (their lines' pixels, not the files' sizes)
    from figcheck import assert_png_shows_lines

    from fwctl.plotting.mission import plot_ground_track, plot_mission_channel
    from fwctl.sim.mission import fly_mission
    from fwctl.sim.mission_file import load_mission

    ac = shipped_aircraft("aerosonde")
    res = fly_mission(ac, "pid", load_mission(short_file, ac), guidance="vf")
    track = plot_ground_track(res)
    track.draw_without_rendering()  # its equal aspect places the axes at draw time, as when it was saved
    assert assert_png_shows_lines(track, tmp_path / "fig" / "ground_track.png") >= 1
    # the altitude figure is saved with a tight bounding box (figcheck maps untrimmed figures): its data instead
    alt = plot_mission_channel(res, "altitude")
    flown = next(ln for ax in alt.axes for ln in ax.get_lines() if len(ln.get_xdata()) == len(res.trajectory.t))
    np.testing.assert_allclose(flown.get_ydata(), -res.trajectory.x[:, 2], atol=1e-9)
    from fwctl.sim.runs import load_run

    tr = load_run(tmp_path / "run.npz")
    assert tr.t[-1] == pytest.approx(d["duration_s"], abs=0.02)


def test_simulate_longitudinal_tecs(capsys):
    assert main(["simulate", "--aircraft", "cessna172", "--controller", "pid", "--scenario", "altitude-step",
                 "--longitudinal", "tecs", "--duration", "20", "--json"]) == 0  # fmt: skip
    d = json.loads(capsys.readouterr().out)
    assert d["controller"] == "pid+tecs" and d["verdict"] in ("settled", "not settled")
    assert main(["simulate", "--aircraft", "cessna172", "--controller", "lqr", "--scenario", "altitude-step",
                 "--longitudinal", "tecs", "--duration", "20", "--json"]) == 0  # fmt: skip
    d = json.loads(capsys.readouterr().out)
    assert d["controller"] == "lqr+tecs" and d["verdict"] in ("settled", "not settled")
    assert main(["simulate", "--aircraft", "cessna172", "--controller", "nmpc", "--scenario", "altitude-step",
                 "--longitudinal", "tecs"]) == 2  # fmt: skip
    assert "'nmpc' has none: use --controller pid, lqr or mpc" in capsys.readouterr().err


def test_orbit_tighter_than_the_bank_limit_is_an_error(aerosonde):
    from fwctl.sim.mission_file import MissionFileError, parse_mission

    raw = {"orbit": [{"center_n": 0, "center_e": 0, "radius": 50.0, "altitude": 100, "direction": "cw", "turns": 1}],
           "wind": {"steady": [0.0, 5.0, 0.0]}}  # fmt: skip
    spec = parse_mission(raw, aerosonde, "tight.toml")
    with pytest.raises(MissionFileError) as exc:
        fly_mission(aerosonde, "pid", spec)
    # (25 + 5)^2 / (9.81 tan 45 deg) = 91.7 m
    assert exc.value.field == "orbit[0].radius" and "smallest turn radius 92 m" in str(exc.value)


def test_mission_plots_draw_into_the_callers_axes(aerosonde, short_file):
    from matplotlib.figure import Figure

    from fwctl.plotting.mission import path_polyline, plot_ground_track, plot_mission_channel

    res = fly_mission(aerosonde, "pid", load_mission(short_file, aerosonde), guidance="vf")
    fig = Figure()
    ax = fig.add_subplot(1, 1, 1)
    assert plot_ground_track(res, ax=ax) is fig
    assert len(ax.lines) >= 3  # path, track, waypoints
    assert isinstance(plot_mission_channel(res, "airspeed"), Figure)
    n, e = path_polyline(res.legs)
    # the fillet path's polyline stays within the fillet's corner cut: no point beyond the two legs' span
    assert n.min() >= -1e-9 and n.max() <= 300.0 + 1e-9 and e.min() >= -1e-9 and e.max() <= 300.0 + 1e-9
    with pytest.raises(ValueError, match="channel"):
        plot_mission_channel(res, "course")


def test_course_lead_is_the_measured_ramp_lag(aerosonde):
    """The lead fed forward for the PID (its course prefilter's time constant) equals the lag of its course behind a
    0.1 rad/s course ramp, measured in flight; the LQR has no ramp lag and gets no lead."""
    import numpy as np

    from fwctl.design.protocol import Ref
    from fwctl.design.registry import make_controller
    from fwctl.model.trim import trim
    from fwctl.sim.harness import model_for, run
    from fwctl.sim.mission import course_lead
    from fwctl.sim.scenario import Reference, Scenario, Step

    tp = trim(aerosonde, 25.0, altitude=100.0)
    ramp = Reference(base=(100.0, 0.0, 25.0, 0.0), steps=(Step(Ref.COURSE, 0.0, 3.0, ramp=30.0),))
    sc = Scenario(name="ramp", aircraft=aerosonde, trim=tp, reference=ramp, duration=30.0)
    for name, lead in (("pid", None), ("lqr", 0.0)):
        c = make_controller(name, aerosonde, tp, model=model_for(aerosonde))
        tr = run(sc, c)
        late = tr.t > 20.0
        lag = float(np.mean(tr.ref[late, 1] - np.unwrap(tr.y[:, 15])[late])) / 0.1
        # the prefilter's time constant is the lag of an ideal inner loop; the servo and the roll loop move it by
        # ~0.04 s with the hand-made Aerosonde PID, 0.12 s with the derived one (lead 7.47 s, lag 7.35 s)
        assert course_lead(c) == pytest.approx(lag, abs=0.15)
        if lead is not None:
            assert course_lead(c) == lead


def test_guidance_bypasses_the_pid_course_prefilter_and_feeds_the_turn_forward(aerosonde):
    """While a guidance drives the course, the PID's course prefilter (sized for a pilot's steps) is off and the
    turn's bank is fed forward: on a 0.1 rad/s course ramp the bank is then carried by the feed-forward, not by the
    course integrator, and the course has no lag to lead; the other prefilters and the default PID are unchanged."""
    import copy

    import numpy as np

    from fwctl.design.protocol import Ref
    from fwctl.design.registry import make_controller
    from fwctl.guidance import build_path, make_guidance
    from fwctl.model.trim import trim
    from fwctl.sim.harness import model_for, run
    from fwctl.sim.mission import MissionController, course_lead
    from fwctl.sim.scenario import Reference, Scenario, Step

    tp = trim(aerosonde, 25.0, altitude=100.0)
    c = make_controller("pid", aerosonde, tp, model=model_for(aerosonde))
    designed = c.discrete_coefficients()["prefilter"]
    assert 0.0 < designed["course"] < 1.0 and course_lead(c) > 1.0
    c.set_course_prefilter(False)
    off = c.discrete_coefficients()["prefilter"]
    assert off["course"] == 1.0 == c.law_constants()["a_chi"] and course_lead(c) == 0.0
    assert {k: v for k, v in off.items() if k != "course"} == {k: v for k, v in designed.items() if k != "course"}
    c.set_course_prefilter(True)
    assert c.discrete_coefficients()["prefilter"] == designed
    with pytest.raises(ValueError, match="finite angle"):
        c.set_bank_feedforward(math.nan)
    # the mission controller switches a PID it is given; a copy keeps the feed-forward
    legs = build_path((Waypoint(0.0, 0.0, 100.0), Waypoint(500.0, 0.0, 100.0)), (), "lines", 100.0, 25.0)
    mc = MissionController(c, legs, make_guidance("vf"), va_max=30.0)
    assert mc.lead == 0.0 and c.law_constants()["a_chi"] == 1.0
    c.set_bank_feedforward(0.1)
    assert copy.deepcopy(c).law_constants()["ff_bank"] == 0.1

    ramp = Reference(base=(100.0, 0.0, 25.0, 0.0), steps=(Step(Ref.COURSE, 0.0, 3.0, ramp=30.0),))
    sc = Scenario(name="ramp", aircraft=aerosonde, trim=tp, reference=ramp, duration=30.0)
    turn = math.atan(25.0 * 0.1 / aerosonde.mass.g)  # the coordinated turn's bank at 0.1 rad/s
    shares = {}
    for ff in (0.0, turn):
        c = make_controller("pid", aerosonde, tp, model=model_for(aerosonde))
        c.set_course_prefilter(False)
        c.set_bank_feedforward(ff)
        tr = run(sc, c)
        late = tr.t > 20.0
        lag = float(np.mean(tr.ref[late, 1] - np.unwrap(tr.y[:, 15])[late])) / 0.1
        assert abs(lag) < 0.06  # a type-2 course loop without the prefilter: no ramp lag [s]
        shares[ff] = c.gains.ki_chi * c.state.I_chi / turn  # the integrator's share of the turn's bank
    assert shares[0.0] == pytest.approx(1.0, abs=0.15) and abs(shares[turn]) < 0.15
    # a default PID has its prefilter and no feed-forward (the law at the design's constants)
    d = make_controller("pid", aerosonde, tp, model=model_for(aerosonde)).law_constants()
    assert d["a_chi"] == designed["course"] and d["ff_bank"] == 0.0


def test_missions_study_and_report_section(short_file):
    from fwctl.reports.missions import missions_section
    from fwctl.studies.missions import run_missions

    study = run_missions("aerosonde", ("pid",), ("vf", "npfg"), (short_file,), calm_and_turbulent=False)
    assert [(r.guidance, r.turbulence, r.verdict) for r in study.rows] == [("vf", "none", "completed"),
                                                                          ("npfg", "none", "completed")]
    doc = study.to_json()
    assert doc[0]["bearing_feasibility_min"] is None and doc[1]["bearing_feasibility_min"] == 1.0
    md = missions_section(study)
    assert md[0] == "## Missions" and "| pid | npfg | none | completed | 3/3 |" in "\n".join(md)
