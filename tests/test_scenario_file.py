"""Scenario files: the documented TOML format, its errors, and the five standard scenarios shipped as files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.design.protocol import Ref
from fwctl.model.trim import trim
from fwctl.model.wind import DiscreteGust, WindField
from fwctl.sim.scenario import SCENARIOS, Reference, Step, load_scenario, standard_scenario
from fwctl.sim.scenario_file import ScenarioFileError, StartOverride


def _before_files(name, ac, wind=None, seed=0):
    """The standard scenarios as the code built them before they became files (the reference)."""
    Va, alt = {"aerosonde": (25.0, 100.0), "cessna172": (55.0, 1524.0)}[ac.name]
    big = ac.name == "cessna172"
    dur = {"altitude-step": 40.0, "course-step": 40.0, "airspeed-step": 40.0, "climbing-turn": 60.0,
           "gust-rejection": 60.0}[name] * (1.5 if big else 1.0)
    steps = {"altitude-step": (Step(Ref.ALTITUDE, 1.0, 20.0),),
             "course-step": (Step(Ref.COURSE, 1.0, math.radians(90.0)),),
             "airspeed-step": (Step(Ref.AIRSPEED, 1.0, 10.0 if big else 5.0),),
             "climbing-turn": (Step(Ref.ALTITUDE, 1.0, 50.0 if big else 30.0),
                               Step(Ref.COURSE, 1.0, math.radians(90.0))),
             "gust-rejection": ()}[name]
    level = wind if wind is not None else ("moderate" if name == "gust-rejection" else "none")
    return (trim(ac, Va, altitude=alt), Reference(base=(alt, 0.0, Va, 0.0), steps=steps), dur,
            WindField.from_level(level, alt, seed=seed))


@pytest.mark.parametrize("ac_name", ["aerosonde", "cessna172"])
@pytest.mark.parametrize("name", SCENARIOS)
def test_standard_scenarios_from_files_equal_the_previous_ones(request, ac_name, name):
    ac = request.getfixturevalue("aerosonde" if ac_name == "aerosonde" else "cessna")
    tp, ref, dur, wf = _before_files(name, ac, seed=3)
    sc = standard_scenario(name, ac, seed=3)
    assert sc.name == name and sc.reference == ref and sc.duration == dur and sc.wind == wf
    assert sc.dt == 0.01 and sc.actuator_lag == 0.0 and sc.seed == 3
    np.testing.assert_array_equal(sc.trim.x, tp.x)
    np.testing.assert_array_equal(sc.trim.u, tp.u)
    assert sc.source == f"{name}.toml" and sc.description
    assert sc.start_line().startswith(f"start: Va = {tp.Va:g} m/s, h = {tp.altitude:g} m, gamma = 0 deg")


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


FULL = """
name = "tour"
duration = 30.0
[start]
airspeed = 22.0
altitude = 150.0
[wind]
turbulence = "light"
steady = [1.0, -2.0, 0.0]
[[wind.gust]]
start = 12.0
duration = 2.0
amplitude = [0.0, 0.0, 3.0]
[[reference]]
channel = "course"
kind = "ramp"
time = 2.0
delta_deg = 45.0
duration = 4.0
[[reference]]
channel = "airspeed"
kind = "sequence"
times = [5.0, 10.0]
values = [3.0, -1.0]
[[reference]]
kind = "climb_rate"
time = 10.0
rate = 2.0
until = 20.0
[[reference]]
channel = "sideslip"
kind = "step"
time = 25.0
delta_deg = 2.0
"""


def test_every_reference_kind(tmp_path, aerosonde):
    sc = load_scenario(_write(tmp_path, FULL), aerosonde, seed=5)
    assert (sc.name, sc.duration, sc.trim.Va, sc.trim.altitude) == ("tour", 30.0, 22.0, 150.0)
    gust = DiscreteGust(12.0, 2.0, (0.0, 0.0, 3.0), "body")
    assert sc.wind == WindField.from_level("light", 150.0, steady_ned=(1.0, -2.0, 0.0), seed=5, gusts=(gust,))
    r = sc.reference.sample(np.array([0.0, 4.0, 6.0, 7.0, 12.0, 15.0, 20.0, 26.0]))
    np.testing.assert_allclose(r[:, Ref.COURSE], np.radians([0, 22.5, 45, 45, 45, 45, 45, 45]), atol=1e-15)
    np.testing.assert_allclose(r[:, Ref.AIRSPEED], [22, 22, 25, 25, 21, 21, 21, 21])
    np.testing.assert_allclose(r[:, Ref.ALTITUDE], [150, 150, 150, 150, 154, 160, 170, 170])
    np.testing.assert_allclose(r[:, Ref.SIDESLIP], np.radians([0, 0, 0, 0, 0, 0, 0, 2]), atol=1e-15)
    assert "scenario file" in sc.start_note


def test_flight_path_angle_command_and_climbing_start(tmp_path, aerosonde):
    text = """duration = 20.0
[start]
gamma_deg = 2.0
[[reference]]
kind = "flight_path_angle"
time = 10.0
gamma_deg = 4.0
"""
    sc = load_scenario(_write(tmp_path, text), aerosonde)
    assert sc.trim.gamma == pytest.approx(math.radians(2.0), abs=1e-12)
    r = sc.reference.sample(np.array([0.0, 10.0, 20.0]))[:, Ref.ALTITUDE]
    climb0 = 25.0 * math.sin(math.radians(2.0))
    assert r[1] == pytest.approx(100.0 + 10 * climb0, rel=1e-12)
    assert r[2] == pytest.approx(100.0 + 20 * climb0 + 10 * 25.0 * math.sin(math.radians(4.0)), rel=1e-12)


def test_start_precedence_command_line_over_file_over_cruise(tmp_path, aerosonde):
    p = _write(tmp_path, "[start]\naltitude = 150.0\n")
    sc = load_scenario(p, aerosonde, start=StartOverride(Va=20.0))
    assert (sc.trim.Va, sc.trim.altitude) == (20.0, 150.0)
    assert sc.start_note == "command line, scenario file"
    sc = load_scenario(p, aerosonde, start=StartOverride(altitude=300.0))
    assert (sc.trim.Va, sc.trim.altitude) == (25.0, 300.0) and "aerosonde.toml [cruise]" in sc.start_note


@pytest.mark.parametrize(("text", "field", "needle"), [
    ("durashun = 3.0\n", "durashun", "unknown key"),
    ("duration = -3.0\n", "duration", "must be > 0"),
    ("[wind]\nturbulence = \"stormy\"\n", "wind.turbulence", "unknown level"),
    ("[start]\naltitude = -20000.0\n", "start.altitude", "outside the range"),
    ("[start]\nairspeed = 5.0\n", "start", "cannot start aerosonde there"),
    ("[[reference]]\nchannel = \"course\"\nkind = \"step\"\ntime = 1.0\ndelta = 90.0\n", "reference[0].delta",
     "course is an angle: give delta_deg"),
    ("[[reference]]\nchannel = \"height\"\ntime = 1.0\ndelta = 9.0\n", "reference[0].channel", "must be one of"),
    ("[[reference]]\nchannel = \"altitude\"\nkind = \"jump\"\n", "reference[0].kind", "unknown kind"),
    ("[[reference]]\nchannel = \"altitude\"\ntime = 1.0\n", "reference[0].delta", "missing key"),
    ("[[reference]]\nchannel = \"airspeed\"\nkind = \"sequence\"\ntimes = [2.0, 1.0]\nvalues = [1.0, 2.0]\n",
     "reference[0].times", "must increase"),
    ("[aircraft.aerosonde]\nwindd = 1\n", "aircraft.aerosonde.windd", "unknown key"),
    ("[[wind.gust]]\nstart = 1.0\nduration = 1.0\namplitude = [1.0, 0.0]\n", "wind.gust[0].amplitude",
     "list of 3"),
    ("[[wind.gust]]\nstart = 1.0\nduration = 1.0\namplitude = [1.0, 0.0, 0.0]\nframe = \"xyz\"\n",
     "wind.gust[0].frame", "frame must be one of"),
])
def test_errors_name_the_file_and_the_field(tmp_path, aerosonde, text, field, needle):
    p = _write(tmp_path, text, "bad.toml")
    with pytest.raises(ScenarioFileError) as ei:
        load_scenario(p, aerosonde)
    assert ei.value.field == field and str(p) in str(ei.value) and needle in str(ei.value)
    assert "nan" not in str(ei.value)


def test_missing_file_lists_the_standard_names(aerosonde):
    with pytest.raises(ScenarioFileError, match="altitude-step, course-step"):
        load_scenario("no/such.toml", aerosonde)


# -- the envelope scenarios (issue 26) ------------------------------------------------------------------------------
@pytest.mark.parametrize("name, times, va_ref", [
    ("aerosonde", (0.5, 15.0, 45.0, 110.0, 219.0), (25.0, 21.0, 18.0, 31.0, 25.0)),
    ("cessna172", (0.5, 25.0, 65.0, 170.0, 299.0), (55.0, 45.0, 35.0, 65.0, 55.0)),
])  # fmt: skip
def test_airspeed_sweep_visits_the_envelope(name, times, va_ref):
    """airspeed-sweep's entries add up to the profile its description states (the hand sums in its comments),
    between the stall and the top speed of `fwctl envelope`; it is shipped by name, not flown by default."""
    from fwctl.sim.scenario import SCENARIOS, load_scenario
    from fwctl.sim.scenario_file import ENVELOPE_SCENARIOS, SHIPPED_SCENARIOS

    assert "airspeed-sweep" in ENVELOPE_SCENARIOS and "airspeed-sweep" in SHIPPED_SCENARIOS
    assert "airspeed-sweep" not in SCENARIOS  # the comparison's default set stays the standard five
    sc = load_scenario("airspeed-sweep", shipped_aircraft(name))
    r = sc.reference.sample(np.array(times))
    np.testing.assert_allclose(r[:, 2], va_ref, atol=1e-9)
    np.testing.assert_allclose(r[:, 0], r[0, 0], atol=0.0)  # altitude held


@pytest.mark.parametrize("name", ["aerosonde", "cessna172"])
def test_long_climb_reaches_3000_m(name):
    """long-climb: 100 m at the start, 3 m/s of climb, 3000 m from 967.7 s to the end; the final window (the last
    quarter of the run) starts after the level-off, so a verdict judges level flight at 3000 m."""
    from fwctl.sim.scenario import load_scenario

    sc = load_scenario("long-climb", shipped_aircraft(name))
    r = sc.reference.sample(np.array([0.5, 101.0, 967.67, sc.duration]))
    np.testing.assert_allclose(r[:, 0], [100.0, 400.0, 3000.0, 3000.0], atol=1e-6)
    assert 0.75 * sc.duration > 967.667 + 60.0


def test_airspeed_sweep_flies_settled_above_stall():
    """The Aerosonde PID through the sweep (the comparison's computation delay): settled at the end, and the
    airspeed never below the stall speed of `fwctl envelope` (16.8 m/s at 100 m) on the way."""
    from fwctl.model.state import Obs
    from fwctl.sim.runner import fly

    res = fly(shipped_aircraft("aerosonde"), "pid", "airspeed-sweep", compute_delay=True)
    assert res.verdict.verdict == "settled", res.verdict.detail
    assert res.trajectory.y[:, Obs.VA].min() > 16.8
