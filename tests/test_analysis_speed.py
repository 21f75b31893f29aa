"""The fast paths of the linear analysis give the values of the reference algorithms they replaced.

Replaced (issue 26, 21): ``control.interconnect`` / ``control.feedback`` by the closed-form joins of
:class:`~fwctl.design.analysis.loops.LoopModel`; a dense solve per frequency by the Schur back substitution (with one
refinement step) and the residue form; the bounded Brent search of the peaks by a batched shrinking grid for modal
loops; Nelder-Mead over the D scales of the simultaneous disk margin by L-BFGS, and its Perron bounds computed only
where they can matter. Each piece is compared with its
reference here, and a whole ``analyze`` / tuning evaluation with every reference put back (monkeypatched) is compared
with the fast one: margins to 1e-6 relative and 0.01 deg, peaks and disk margins to 1e-6 relative.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.optimize

from fwctl.design.analysis import loops as loops_mod
from fwctl.design.analysis import margins as M
from fwctl.design.analysis.loops import REFERENCES, close_all_but, loop_model
from fwctl.design.analysis.report import analyze
from fwctl.design.registry import make_controller
from fwctl.model.dynamics import Model
from fwctl.model.linearize import linearize
from fwctl.model.params import load_aircraft
from fwctl.model.trim import trim


@pytest.fixture(scope="module")
def setups():
    out = {}
    for name in ("aerosonde", "cessna172"):
        ac = load_aircraft(name)
        model = Model(ac)
        tp = trim(model, ac.cruise.Va, altitude=ac.cruise.altitude)
        out[name] = (ac, model, tp, linearize(model, tp))
    return out


def _loop(setups, aircraft, controller, delay):
    ac, model, tp, lin = setups[aircraft]
    ctrl = make_controller(controller, ac, tp, model=model, lin=lin, delay_compensation=delay)
    return ac, lin, ctrl, loop_model(ctrl, lin, compute_delay=delay, ac=ac)


# -- the reference algorithms -------------------------------------------------------------------------------------
def _dense(ev, w):
    z = M._z(ev, np.atleast_1d(np.asarray(w, dtype=float)))
    A = ev.A
    if A.shape[0] == 0:
        return np.broadcast_to(ev.D.astype(complex), (len(z),) + ev.D.shape).copy()
    Mz = z[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    return ev.C[None] @ np.linalg.solve(Mz, np.broadcast_to(ev.B, (len(z),) + ev.B.shape)) + ev.D[None]


def _interconnect_ref(self, opened, inplist, inputs, outlist, outputs, name):
    return control.interconnect(list(self.systems), connections=self.connections(opened),
                                inplist=[[f"{r}.{s}" for r, s in dests] for dests in inplist], inputs=list(inputs),
                                outlist=[f"{p}.{s}" for p, s in outlist], outputs=list(outputs), name=name,
                                check_unused=False, warn_duplicate=False)  # fmt: skip


def _close_ref(H, keep, name=None):
    n = H.ninputs
    mask = np.ones(n)
    mask[list(keep)] = 0.0
    Hc = control.feedback(H, np.diag(mask), sign=1)
    k = list(keep)
    return -control.ss(Hc.A, Hc.B[:, k], Hc.C[k, :], Hc.D[np.ix_(k, k)], Hc.dt)


def _refine_nm(Mk):
    n = Mk.shape[0]

    def f(x):
        d = np.exp(np.concatenate([[0.0], x]))
        return float(M._sigma_max((d[:, None] * Mk) / d[None, :]))

    x0 = np.log(M._perron_d(Mk[None])[0])[1:]
    res = scipy.optimize.minimize(f, x0, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-9,
                                                                        "maxiter": 400 * n})  # fmt: skip
    return min(float(res.fun), f(x0), float(M._sigma_max(Mk)))


@pytest.fixture
def reference(monkeypatch):
    """Every replaced algorithm put back."""

    def use() -> None:
        brent = M.refine_peak
        monkeypatch.setattr(M._Response, "__call__", _dense)
        monkeypatch.setattr(M, "refine_peak", lambda *a, **k: brent(*a, **(k | {"batched": False})))
        monkeypatch.setattr(M, "_refine", _refine_nm)
        monkeypatch.setattr(M, "_lazy_perron", lambda Mw: (M._perron_scaled(Mw), np.ones(len(Mw), dtype=bool)))
        monkeypatch.setattr(loops_mod.LoopModel, "_interconnect", _interconnect_ref)
        monkeypatch.setattr(loops_mod, "close_all_but", _close_ref)

    return use


# -- piece by piece --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("controller", ["pid", "lqr", "mpc"])
def test_closed_form_joins_equal_control_interconnect(setups, controller):
    _, _, _, lm = _loop(setups, "aerosonde", controller, True)
    pts = list(lm.loops)
    H = lm.opened(pts)
    R = _interconnect_ref(lm, pts, [[(r, p) for r in lm._wiring[p][1]] for p in pts], pts,
                          [(lm._wiring[p][0], p) for p in pts], pts, "ref")  # fmt: skip
    assert list(H.state_labels) == list(R.state_labels)
    for a, b in zip((H.A, H.B, H.C, H.D), (R.A, R.B, R.C, R.D), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
    for i in range(len(pts)):
        L, Lr = close_all_but(H, [i]), _close_ref(R, [i])
        for a, b in zip((L.A, L.B, L.C, L.D), (Lr.A, Lr.B, Lr.C, Lr.D), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
    cl = lm.closed()
    refs = [r for r in REFERENCES if r in lm._wiring]
    bps = list(lm.break_points)
    outs = [o for s in lm.systems for o in s.output_labels]
    dests = [[(r, s) for r in lm._wiring[s][1]] for s in refs + bps]
    Rc = _interconnect_ref(lm, (), dests, refs + [f"d_{s}" for s in bps], [(lm._producer(s), s) for s in outs], outs,
                           "ref")  # fmt: skip
    assert list(cl.input_labels) == list(Rc.input_labels) and list(cl.output_labels) == list(Rc.output_labels)
    np.testing.assert_allclose(np.asarray(cl.A), np.asarray(Rc.A), rtol=0, atol=1e-12 * np.abs(Rc.A).max())
    np.testing.assert_allclose(np.asarray(cl.B), np.asarray(Rc.B), rtol=0, atol=1e-12 * np.abs(Rc.B).max())


@pytest.mark.parametrize(("aircraft", "controller", "delay"), [("aerosonde", "lqr", True), ("cessna172", "pid", True),
                                                                 ("cessna172", "lqr", False)])  # fmt: skip
def test_frequency_response_equals_a_dense_solve_per_frequency(setups, aircraft, controller, delay):
    _, _, _, lm = _loop(setups, aircraft, controller, delay)
    w = M.frequency_grid(lm.dt, 400)
    systems = [*lm.loops_at_a_time(lm.loops).values(), lm.loop_transfer(list(lm.actuators))]
    kinds = set()
    for L in systems:
        ev = M._Response(L)
        kinds.add(ev.modal)
        ref = _dense(ev, w)
        scale = np.abs(ref).max(axis=(1, 2))[:, None, None]
        # relative to the response's size at each frequency; at 1e-3 rad/s, next to the integrators, |L| ~ 1e9 and
        # the problem itself is conditioned so
        np.testing.assert_array_less(np.abs(ev(w) - ref) / scale, 1e-7)
        hi = w > 0.01
        np.testing.assert_array_less((np.abs(ev(w) - ref) / scale)[hi], 1e-9)
        few = w[::97]  # one frequency at a time (the refinements' path: a triangular solve on the Schur form)
        one = np.concatenate([ev(np.array([x])) for x in few])
        np.testing.assert_array_less(np.abs(one - ref[::97]) / scale[::97], 1e-7)
        np.testing.assert_array_less((np.abs(one - ref[::97]) / scale[::97])[few > 0.01], 1e-9)
    if delay:
        assert False in kinds  # the computation delay's buffers make the loops defective: the Schur path ran


def test_batched_peak_refinement_equals_brent():
    w = np.logspace(-2, 2, 60)
    for zeta, wn in ((0.075, 2.17), (0.3, 0.4), (0.013, 11.0)):
        def f(x, zeta=zeta, wn=wn):
            s = 1j * np.asarray(x)
            return np.abs(wn**2 / (s**2 + 2 * zeta * wn * s + wn**2))

        a, wa = M.refine_peak(f, w, batched=True)
        b, wb = M.refine_peak(f, w, batched=False)
        exact = 1.0 / (2 * zeta * math.sqrt(1 - zeta**2))
        assert a == pytest.approx(exact, rel=1e-10) and b == pytest.approx(exact, rel=1e-10)
        assert wa == pytest.approx(wb, rel=1e-6)
        assert a >= f(w).max()


def test_d_scaling_by_lbfgs_equals_nelder_mead(setups):
    _, _, _, lm = _loop(setups, "aerosonde", "pid", True)
    w = M.frequency_grid(lm.dt, 200)
    eye = np.eye(4)[None]
    Mw = np.linalg.inv(eye + M.freqresp(lm.loop_transfer(list(lm.actuators)), w)) - 0.5 * eye
    for k in np.argsort(-M._perron_scaled(Mw))[:12]:
        new, old = M._refine(Mw[k]), _refine_nm(Mw[k])
        assert new <= old * (1 + 1e-8)  # never a worse (higher) bound than the search it replaced ...
        assert new == pytest.approx(old, rel=1e-7)  # ... and the same minimum
        assert new >= float(np.max(np.abs(np.linalg.eigvals(Mw[k])))) * (1 - 1e-12)  # mu >= spectral radius


# -- end to end ------------------------------------------------------------------------------------------------------
def _values(an):
    out = {"Ms": an.Ms, "Mt": an.Mt, "simultaneous_alpha": an.simultaneous.alpha}
    for lr in an.loops:
        m = lr.margins
        out |= {f"{lr.break_point} pm": m.phase_margin_deg, f"{lr.break_point} gm+": m.gain_margin_upper_db,
                f"{lr.break_point} gm-": m.gain_margin_lower_db, f"{lr.break_point} disk": lr.disk.alpha,
                f"{lr.break_point} Ms": lr.Ms, f"{lr.break_point} Mt": lr.Mt,
                f"{lr.break_point} wc": m.crossover_rad_s}  # fmt: skip
    out |= {f"pole {k}": (p.wn, p.zeta) for k, p in enumerate(an.poles)}
    return out


def _same(new, old):
    assert new.keys() == old.keys()
    for k, v in old.items():
        a, b = np.atleast_1d(new[k]), np.atleast_1d(v)
        fin = np.isfinite(b)
        assert np.array_equal(np.isfinite(a), fin), k
        tol = 1e-6 * np.maximum(np.abs(b[fin]), 1e-6) + (0.01 if k.endswith(" pm") else 0.0)
        assert np.all(np.abs(a[fin] - b[fin]) <= tol), (k, a, b)


@pytest.mark.parametrize(("aircraft", "controller", "delay"), [("aerosonde", "pid", True), ("cessna172", "lqr", False),
                                                                 ("aerosonde", "mpc", True)])  # fmt: skip
def test_analyze_equals_the_reference_algorithms(setups, reference, aircraft, controller, delay):
    ac, lin, ctrl, _ = _loop(setups, aircraft, controller, delay)
    fast = _values(analyze(ac, lin, ctrl, labels=False, compute_delay=delay))
    reference()
    _same(fast, _values(analyze(ac, lin, ctrl, labels=False, compute_delay=delay)))


@pytest.mark.parametrize("controller", ["pid", "lqr"])
def test_tuning_evaluation_equals_the_reference_algorithms(setups, reference, controller):
    from fwctl.design.tuning.objective import Evaluator, Plant
    from fwctl.design.tuning.requirements import load_requirements
    from fwctl.design.tuning.session import _points

    ac, lin, ctrl, lm = _loop(setups, "aerosonde", controller, True)
    ev = Evaluator([Plant("nominal", ac, lin)], load_requirements(ac), _points(lm), compute_delay=True, n_freq=200)
    fast = ev(ctrl)
    reference()
    slow = ev(ctrl)
    assert fast.stable == slow.stable
    for g in ev.goals:
        a, b = fast.values[g.name], slow.values[g.name]
        if not math.isfinite(b):
            assert a == b or (math.isnan(a) and math.isnan(b)), g.name
        else:
            assert abs(a - b) <= 1e-6 * max(abs(b), 1e-6) + (0.01 if g.kind == "phase_margin_deg" else 0.0), g.name


def test_step_responses_advanced_by_chunks_equal_the_recursion():
    from fwctl.design.tuning.objective import _advance

    rng = np.random.default_rng(3)
    A = rng.normal(size=(9, 9))
    A *= 0.97 / np.max(np.abs(np.linalg.eigvals(A)))
    G, C, D = rng.normal(size=(9, 2)), rng.normal(size=(3, 9)), rng.normal(size=(3, 2))
    for n in (0, 1, 15, 16, 17, 503):
        out = np.empty((n, 3, 2))
        X = _advance(A, G, np.zeros((9, 2)), n, C, D, out)
        Xr, ref = np.zeros((9, 2)), []
        for _ in range(n):
            Xr = A @ Xr + G
            ref.append(C @ Xr + D)
        np.testing.assert_allclose(X, Xr, rtol=1e-10, atol=1e-12)
        if n:
            np.testing.assert_allclose(out, np.array(ref), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(("aircraft", "controller"), [("aerosonde", "pid"), ("cessna172", "lqr"), ("aerosonde", "mpc")])
def test_detail_levels_keep_the_full_analysis_values(setups, aircraft, controller):
    """``analyze(detail="margins")`` (the envelope's margins) and ``"requirements"`` (the gain table's check) skip
    refinements their callers do not read; every value they keep is the full analysis's, bit for bit, and what they
    skip is the grid's reading (never above the refined peak)."""
    ac, lin, ctrl, _ = _loop(setups, aircraft, controller, True)
    full, margins, reqs = (analyze(ac, lin, ctrl, labels=False, compute_delay=True, detail=d)
                           for d in ("full", "margins", "requirements"))  # fmt: skip
    for an in (margins, reqs):
        assert [(r.name, r.value, r.passed) for r in an.requirements] == [
            (r.name, r.value, r.passed) for r in full.requirements
        ]
        assert an.Ms == full.Ms and an.stable == full.stable
        for a, b in zip(an.loops, full.loops, strict=True):
            assert a.margins == b.margins
            assert a.Ms <= b.Ms and a.Mt <= b.Mt
    assert margins.simultaneous == full.simultaneous
    assert [lr.disk for lr in margins.loops] == [lr.disk for lr in full.loops]
    assert all(a.disk.alpha >= b.disk.alpha for a, b in zip(reqs.loops, full.loops, strict=True))  # grid: no worse
    assert math.isnan(reqs.simultaneous.alpha)
    assert any(a.Ms < b.Ms for a, b in zip(margins.loops, full.loops, strict=True))  # the skipped refinement
    with pytest.raises(ValueError, match="unknown analysis detail 'some'"):
        analyze(ac, lin, ctrl, labels=False, compute_delay=True, detail="some")
