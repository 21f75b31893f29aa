"""The PID law, written once over ``ops`` (fwctl/design/pid_law.py), against the Python reference law.

``tests/pid_reference.py`` keeps the cascade written as Python statements (the formulation the one expression
replaced; :class:`ReferencePID`). The law runs compiled to C (``PIDController``'s default), interpreted by CasADi
(``compiled=False``, and what runs without a C compiler) and on Python floats (``ops=SCALAR``). All fly the same
closed-loop runs through the harness (turbulence, all three altitude zones with their bumpless transfers,
saturated surfaces and attitude commands, yaw damper and sideslip rudder modes, airspeed filter on and off,
integrators switched off, the attitude mode): commands, states, counters and the runtime state must agree to
1e-12 (relative; measured: identical bits). Then the contract around it: non-finite inputs, other input types,
deepcopy / pickle, reset, and a performance gate.
"""

from __future__ import annotations

import copy
import math
import pickle
import timeit
from dataclasses import asdict, replace

import numpy as np
import pytest
from conftest import shipped_aircraft
from pid_reference import ReferencePID

from fwctl.design import pid_law
from fwctl.design.airspeed_filter import AirspeedFilterSettings
from fwctl.design.pid import PIDController
from fwctl.design.pid_design import PIDDesign, design_pid
from fwctl.design.protocol import Ref
from fwctl.model.frames import SCALAR
from fwctl.model.state import Obs
from fwctl.sim.harness import run
from fwctl.sim.scenario import Reference, Step, standard_scenario

RAW = AirspeedFilterSettings(omega=math.inf)
DEG = math.radians(1.0)


def _scenario(name, scen="altitude-step", wind=None, steps=(), duration=20.0):
    ac = shipped_aircraft(name)
    sc = standard_scenario(scen, ac, wind=wind, seed=4, duration=duration)
    if steps:
        sc = replace(sc, reference=Reference(sc.reference.base, tuple(steps)))
    return ac, sc


#: (aircraft, wind, reference steps, design, airspeed filter, gains override); the comments say what each covers.
CASES = {
    # descend (-45 m) then climb (+90 m) zones, a 150 deg course change (bank command on its limit), turbulence;
    # the textbook design, whose hotter loops put the commands and the elevator on their limits
    "zones-yaw-damper": ("aerosonde", "moderate",
                         (Step(Ref.ALTITUDE, 1.0, -45.0), Step(Ref.COURSE, 3.0, 150 * DEG),
                          Step(Ref.ALTITUDE, 9.0, 90.0), Step(Ref.AIRSPEED, 14.0, 3.0)), PIDDesign(method="textbook"),
                         None, {}),
    # the closed-loop design (derivative roll-off, vertical-speed damping, throttle low-pass) through the zones, a
    # course change and the anti-windup on the Cessna's slow surfaces (60 deg/s) and throttle (0.5 1/s)
    "closed-loop-filters": ("cessna172", "light",
                            (Step(Ref.ALTITUDE, 1.0, -45.0), Step(Ref.COURSE, 3.0, 100 * DEG),
                             Step(Ref.ALTITUDE, 9.0, 60.0)), PIDDesign(ari_fraction=0.6), None, {}),
    # sideslip rudder loop with a sideslip step, raw airspeed, climb then back into hold
    "sideslip-raw-airspeed": ("cessna172", "light",
                              (Step(Ref.ALTITUDE, 1.0, 40.0), Step(Ref.SIDESLIP, 4.0, 8 * DEG),
                               Step(Ref.COURSE, 8.0, -170 * DEG)), PIDDesign(rudder="sideslip"), RAW, {}),
    # outer integrators off (the bumpless transfer's ki == 0 branch), no prefilters, a descent into hold
    "no-integrators": ("aerosonde", None, (Step(Ref.ALTITUDE, 1.0, -60.0), Step(Ref.AIRSPEED, 2.0, -3.0)),
                       PIDDesign(prefilter=False), None, {"ki_h": 0.0, "ki_V": 0.0, "ki_V2": 0.0, "ki_chi": 0.0}),
    # the X8 (elevons) in a course step: aileron on its limits (the textbook design's course loop is the hotter)
    "x8-aileron-saturation": ("x8", "light", (Step(Ref.COURSE, 1.0, 120 * DEG),), PIDDesign(method="textbook"), None,
                              {}),
}  # fmt: skip


class Attitude:
    """Flies ``PIDController.step_attitude`` through the harness: bank and pitch doublets, airspeed hold."""

    name = "pid-attitude"

    def __init__(self, ctrl):
        self.ctrl, self.dt = ctrl, ctrl.dt

    def reset(self, t0=0.0):
        self.ctrl.reset(t0)

    def step(self, t, y, ref):
        phi_c = (40 if 1.0 <= t < 4.0 else (-70 if 4.0 <= t < 6.0 else 0)) * DEG  # -70: beyond phi_max
        theta_c = (10 if 2.0 <= t < 3.0 else (-50 if 6.0 <= t < 6.5 else 0)) * DEG
        return self.ctrl.step_attitude(t, y, phi_c, theta_c, ref)

    def stats(self):
        return self.ctrl.stats()


def _close(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    scale = max(1.0, float(np.max(np.abs(a))) if a.size else 1.0)
    assert float(np.max(np.abs(a - b), initial=0.0)) <= 1e-12 * scale


def _same_runs(ta, tb, ca, cb):
    assert ta.reason == tb.reason and len(ta.t) == len(tb.t)
    for f in ("u_cmd", "x", "y", "u"):
        _close(getattr(ta, f), getattr(tb, f))
    assert ta.controller_stats == tb.controller_stats
    sa, sb = asdict(ca.state), asdict(cb.state)
    assert sa.keys() == sb.keys()
    for k in sa:
        _close(sa[k], sb[k])


@pytest.fixture(scope="module")
def flown():
    """Every case flown by the reference and the law: name -> (trajectories, controllers), reference first, then
    the law compiled and interpreted."""
    out = {}
    for name, (acn, wind, steps, design, filt, override) in CASES.items():
        ac, sc = _scenario(acn, wind=wind, steps=steps)
        g = replace(design_pid(ac, sc.trim, design), **override)
        ctrls = [ReferencePID(ac, sc.trim, g, 0.01, airspeed_filter=filt)]
        ctrls += [PIDController(ac, sc.trim, g, 0.01, airspeed_filter=filt, compiled=c) for c in (True, False)]
        out[name] = ([run(sc, c) for c in ctrls], ctrls)
    return out


@pytest.mark.parametrize("case", sorted(CASES))
def test_law_equals_the_python_reference(flown, case):
    (ta, tb, ti), (ca, cb, ci) = flown[case]
    _same_runs(ta, tb, ca, cb)  # compiled to C
    _same_runs(ta, ti, ca, ci)  # interpreted by CasADi
    assert cb.compiled and not ci.compiled and pid_law.pid_functions(False)[0].is_a("SXFunction")
    assert not cb.state.first and cb.state.steps == len(ta.t)


def test_cases_cover_the_law(flown):
    # what the cases are for: every zone, the zone changes, the saturations, both rudder modes
    st = {k: v[0][0].controller_stats for k, v in flown.items()}
    z = st["zones-yaw-damper"]
    assert z["zone_descend"] > 0 and z["zone_climb"] > 0 and z["zone_hold"] > 0 and z["zone_changes"] >= 3
    assert z["sat_phi_c"] > 0 and z["sat_theta_c"] > 0 and z["sat_delta_e"] > 0 and z["sat_delta_t"] > 0
    assert st["sideslip-raw-airspeed"]["zone_climb"] > 0 and st["no-integrators"]["zone_descend"] > 0
    assert st["x8-aileron-saturation"]["sat_delta_a"] > 0
    assert flown["sideslip-raw-airspeed"][1][1].gains.design.rudder == "sideslip"
    g = flown["closed-loop-filters"][1][1].gains
    assert g.method == "closed-loop" and g.kd_h > 0 and math.isfinite(g.w_rolloff) and math.isfinite(g.w_throttle)
    c = st["closed-loop-filters"]
    assert c["zone_descend"] > 0 and c["zone_climb"] > 0 and c["zone_hold"] > 0


def test_attitude_mode_and_reset_equal():
    # step_attitude through the harness (bank command beyond its limit), flown twice: the second run starts
    # from the first one's airspeed-filter wind estimate, as AirspeedFilter.reset keeps it
    ac, sc = _scenario("aerosonde", wind="light", duration=8.0)
    g = design_pid(ac, sc.trim)
    ca, cb = Attitude(ReferencePID(ac, sc.trim, g)), Attitude(PIDController(ac, sc.trim, g))
    for _ in range(2):
        ta, tb = run(sc, ca), run(sc, cb)
        _same_runs(ta, tb, ca.ctrl, cb.ctrl)
    assert ta.controller_stats["sat_delta_a"] > 0 or ta.controller_stats["sat_delta_e"] > 0
    assert any(cb.ctrl.state.wind)


@pytest.fixture(scope="module")
def aerosonde():
    ac, sc = _scenario("aerosonde")
    return ac, sc.trim, design_pid(ac, sc.trim)


def _inputs(tp, n=40, seed=0):
    rng = np.random.default_rng(seed)
    y0 = np.concatenate([tp.x, [tp.Va, float(tp.x[7]), 0.0, 0.0]])
    ys = y0 + rng.normal(size=(n, y0.size)) * 0.02
    refs = np.array([tp.altitude + 30.0, 0.5, tp.Va + 2.0, 0.0]) + rng.normal(size=(n, 4)) * 0.01
    return ys, refs


def test_nonfinite_inputs_raise_and_leave_the_state(aerosonde):
    ac, tp, g = aerosonde
    ys, refs = _inputs(tp)
    for compiled in (False, True):
        c = PIDController(ac, tp, g, compiled=compiled)
        c.step(0.0, ys[0], refs[0])
        bad_y, bad_r = ys[1].copy(), refs[1].copy()
        bad_y[Obs.VA], bad_r[Ref.COURSE] = math.nan, math.inf
        with pytest.raises(ValueError, match="observation contains NaN or inf"):
            c.step(0.01, bad_y, refs[1])
        with pytest.raises(ValueError, match="observation contains NaN or inf"):
            c.step(0.01, bad_y, bad_r)  # the observation is named first
        with pytest.raises(ValueError, match="reference contains NaN or inf"):
            c.step(0.01, ys[1], bad_r)
        with pytest.raises(ValueError, match="reference or the attitude command contains NaN or inf"):
            c.step_attitude(0.01, ys[1], math.nan, 0.0, refs[1])
    # the compiled law does not advance on a rejected sample: it continues as if it had not happened
    a, b = (PIDController(ac, tp, g) for _ in range(2))
    for k in range(1, 10):
        with pytest.raises(ValueError):
            a.step(0.0, bad_y, refs[k])
        np.testing.assert_array_equal(a.step(0.0, ys[k], refs[k]), b.step(0.0, ys[k], refs[k]))


def test_input_types_and_lengths(aerosonde):
    # lists, object arrays, strided views and other arrays per call give the results of the float64 arrays
    ac, tp, g = aerosonde
    ys, refs = _inputs(tp)
    a, b = ReferencePID(ac, tp, g), PIDController(ac, tp, g)
    wide = np.zeros((len(ys), 32))
    wide[:, ::2] = ys
    for k in range(len(ys)):
        y = (ys[k].tolist(), np.array(ys[k], dtype=object), wide[k, ::2], ys[k])[k % 4]
        r = (refs[k], refs[k].tolist(), tuple(refs[k]), refs[k].copy())[k % 4]
        np.testing.assert_array_equal(a.step(0.0, ys[k], refs[k]), b.step(0.0, y, r))
    buf_y, buf_r = ys[0].copy(), refs[0].copy()  # the same arrays refilled in place (what the harness does)
    for k in range(len(ys)):
        buf_y[:], buf_r[:] = ys[k], refs[k]
        np.testing.assert_array_equal(a.step(0.0, ys[k], refs[k]), b.step(0.0, buf_y, buf_r))
    with pytest.raises(ValueError, match="observation .* must have 16 elements, got 15"):
        b.step(0.0, ys[0][:15], refs[0])
    with pytest.raises(ValueError, match="reference .* must have 4 elements, got 3"):
        b.step(0.0, ys[0], refs[0][:3])
    u = b.step(0.0, ys[0], refs[0])
    u_again = b.step(0.0, ys[1], refs[1])
    assert u is not u_again and not np.shares_memory(u, u_again)  # a caller may keep the outputs


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_copies_continue_identically(aerosonde, how):
    ac, tp, g = aerosonde
    ys, refs = _inputs(tp, n=60, seed=1)
    c = PIDController(ac, tp, g)
    for k in range(30):
        c.step(0.0, ys[k], refs[k])
    snap = copy.deepcopy(c) if how == "deepcopy" else pickle.loads(pickle.dumps(c))
    assert snap.compiled and snap.state == c.state
    a = [c.step(0.0, ys[k], refs[k]) for k in range(30, 60)]
    b = [snap.step(0.0, ys[k], refs[k]) for k in range(30, 60)]
    np.testing.assert_array_equal(np.array(a), np.array(b))
    assert snap.stats() == c.stats() and snap.state == c.state
    snap.reset()
    assert snap.state.first and snap.state.steps == 0 and c.state.steps == 60  # independent buffers


def test_law_on_floats_equals_the_compiled_law(aerosonde):
    # the one expression evaluated on Python floats (ops=SCALAR) gives the compiled step's inputs and state
    ac, tp, g = aerosonde
    ys, refs = _inputs(tp, n=40, seed=3)
    ref_ctrl, b = ReferencePID(ac, tp, g), PIDController(ac, tp, g)
    c = b.law_constants()
    s = dict(zip(pid_law.STATE, b.state_vector().tolist(), strict=True))
    for k in range(len(ys)):
        y, r = ys[k].tolist(), refs[k].tolist()
        if k % 4 == 3:
            u, s, flag = pid_law.pid_attitude(s, y, r, (0.3, -0.1), c, SCALAR)
            ub = b.step_attitude(0.0, ys[k], 0.3, -0.1, refs[k])
            ur = ref_ctrl.step_attitude(0.0, ys[k], 0.3, -0.1, refs[k])
        else:
            u, s, flag = pid_law.pid_step(s, y, r, c, SCALAR)
            ub, ur = b.step(0.0, ys[k], refs[k]), ref_ctrl.step(0.0, ys[k], refs[k])
        assert flag == 0.0
        _close(u, ub)
        _close(u, ur)
        _close([s[n] for n in pid_law.STATE], b.state_vector())
    assert b.state == ref_ctrl.state
    bad = ys[0].tolist()
    bad[Obs.VA] = math.inf
    assert math.isnan(pid_law.pid_step(s, bad, refs[0].tolist(), c, SCALAR)[2])


@pytest.mark.perf
def test_compiled_step_is_much_cheaper_than_python(aerosonde):
    # Gate on a ratio measured in the same run. Measured on the shared 2-core machine: 0.54 us against 4.9 us
    # a step with the Python reference law (ratio 0.11; a new input array at every call costs ~1 us more, ratio
    # ~0.35); the bound 0.4 leaves room for load and still catches a fall-back to Python work.
    # The inputs are the same two arrays at every call, as the harness passes them.
    ac, tp, g = aerosonde
    ys, refs = _inputs(tp, n=2)
    y, r = ys[0].copy(), refs[0].copy()
    py, cc = ReferencePID(ac, tp, g), PIDController(ac, tp, g)
    n = 4000
    t_py = min(timeit.repeat(lambda: py.step(0.0, y, r), number=n, repeat=5))
    t_cc = min(timeit.repeat(lambda: cc.step(0.0, y, r), number=n, repeat=5))
    assert t_cc / t_py < 0.4


def test_step_into_writes_what_step_returns(aerosonde):
    # the harness's path (BufferedController): the command buffer is written in place, alternating with step()
    ac, tp, g = aerosonde
    ys, refs = _inputs(tp, n=20, seed=2)
    for compiled in (False, True):
        a, b = ReferencePID(ac, tp, g), PIDController(ac, tp, g, compiled=compiled)
        out, other = np.zeros(4), np.zeros(4)
        for k in range(20):
            u = a.step(0.0, ys[k], refs[k])
            if k % 3 == 2:
                np.testing.assert_array_equal(u, b.step(0.0, ys[k], refs[k]))
            else:
                buf = out if k % 2 else other
                assert b.step_into(0.0, ys[k], refs[k], buf) is None
                np.testing.assert_array_equal(u, buf)
        assert a.state == b.state
    for bad in (np.zeros(3), np.zeros(4, dtype=np.float32), np.zeros(8)[::2], [0.0] * 4):
        with pytest.raises(ValueError, match="step_into needs a writeable C-contiguous float64 array"):
            b.step_into(0.0, ys[0], refs[0], bad)


def test_without_a_c_compiler_the_interpreted_law_is_the_same(monkeypatch):
    # no compiler: pid_functions falls back to CasADi's virtual machine on the same expressions
    from fwctl.model import compile as compile_module
    from fwctl.model.compile import CompileError

    def no_compiler(functions, what=""):
        raise CompileError("no C compiler found")

    monkeypatch.setattr(compile_module, "compile_functions", no_compiler)
    monkeypatch.setattr(pid_law, "_FUNCTIONS", {})
    assert all(f.is_a("SXFunction") for f in pid_law.pid_functions())
    ac, sc = _scenario("cessna172", wind="light", steps=(Step(Ref.ALTITUDE, 0.5, 40.0),), duration=4.0)
    g = design_pid(ac, sc.trim)
    ca, cb = ReferencePID(ac, sc.trim, g), PIDController(ac, sc.trim, g)
    _same_runs(run(sc, ca), run(sc, cb), ca, cb)
