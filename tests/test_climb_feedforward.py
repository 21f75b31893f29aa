"""The scheduled PID's climb-rate feed-forward to the throttle (issue 26, "the sweep and climb scenarios end settled")
and the disk cache of its gain table ("the analysis of a 10 x 5 grid takes <= 10 s")."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fwctl.design import pid_law, schedule_pid, table_cache
from fwctl.design.climb_feedforward import climb_throttle_gain
from fwctl.design.pid import PIDController
from fwctl.design.pid_design import design_pid, pid_design_for
from fwctl.design.registry import grid_trim
from fwctl.design.schedule import ScheduleGrid
from fwctl.design.schedule_pid import (
    PointDesign,
    ScheduledPIDController,
    ScheduledPIDGains,
    design_table,
    with_climb_feedforward,
)
from fwctl.model.state import NOBS, Ctrl
from fwctl.model.trim import trim


def test_climb_throttle_gain_is_the_trims_slope(cessna, cessna_model):
    """The Cessna at 55 m/s and 3000 m: the central difference of the throttles climbing and descending at 1 m/s
    (hand-trimmed here, 1e-12), measured 0.120 per m/s; the slope is about constant up to the 3 m/s of long-climb
    (the 3 m/s trims' slope within 2 %)."""
    va, h = 55.0, 3000.0
    dt = {s: float(trim(cessna_model, va, gamma=math.asin(s / va), altitude=h).u[Ctrl.THROTTLE])
          for s in (-3, -1, 1, 3)}  # fmt: skip
    k = climb_throttle_gain(cessna_model, va, h)
    assert k == pytest.approx((dt[1] - dt[-1]) / 2.0, rel=1e-12)
    assert k == pytest.approx(0.120, abs=0.002)
    assert (dt[3] - dt[-3]) / 6.0 == pytest.approx(k, rel=0.02)
    with pytest.raises(ValueError, match="hdot"):
        climb_throttle_gain(cessna_model, va, h, hdot=60.0)


def _climb(tmp_path, ac, duration: float, h0: float) -> object:
    """A 3 m/s climb from ``h0`` to 3000 m at 55 m/s, then level to ``duration`` [s] (long-climb's last 300 m)."""
    from fwctl.sim.scenario import load_scenario
    from fwctl.sim.scenario_file import StartOverride

    f = tmp_path / "climb.toml"
    f.write_text(f'name = "climb"\ndescription = "the last 300 m of long-climb"\nduration = {duration}\n'
                 f'[start]\naltitude = {h0}\n[wind]\nturbulence = "none"\n[[reference]]\nchannel = "altitude"\n'
                 f'kind = "climb_rate"\ntime = 1.0\nrate = 3.0\nuntil = {1.0 + (3000.0 - h0) / 3.0}\n')  # fmt: skip
    return load_scenario(str(f), ac, start=StartOverride(55.0, None, None))


def test_feedforward_settles_the_cessna_climb(tmp_path, cessna, cessna_model):
    """The gain table of the Cessna's 55 m/s x 3000 m point with the slow airspeed loop of BACKOFF's ``wn_V`` x 0.5
    (the first re-design that passed analyze there) and the throttle PI sized on the pitch loop, flies the last 300 m of
    long-climb (3 m/s) and 300 s level with the computation delay: with the climb-rate feed-forward it ends settled
    (measured airspeed RMS 0.03 m/s over the final 100 s), without it the throttle integrator still unwinds the
    climb's throttle (measured 0.59 m/s: not settled). The feed-forward leaves the law's linear blocks (the
    analysis's margins) as they were: the throttle's Jacobian w.r.t. every measured output is unchanged (1e-12)."""
    from fwctl.design.analysis.blocks import pid_blocks
    from fwctl.sim.harness import run
    from fwctl.sim.verdict import judge

    tp = grid_trim(cessna, cessna_model, 55.0, 3000.0)
    base = pid_design_for(cessna)
    # The throttle PI sized on the pitch loop (PIDDesign's default), not on the closed altitude loop as the Cessna's
    # own [design.pid] sizes it: with that one the point settles even without the feed-forward (measured), so the
    # slow throttle loop that needs it is the one flown here.
    slow = dataclasses.replace(base, wn_V=0.5 * base.wn_V, throttle_design="pitch-loop")
    g = design_pid(cessna, tp, slow, dt=0.01)
    ctrl = PIDController(cessna, tp, g, 0.01, compiled=False)
    pd = PointDesign(55.0, 3000.0, g, ctrl.law_constants(), {"wn_V": 0.5}, True)
    grid = ScheduleGrid(va=(55.0,), altitude=(3000.0,))
    with_ff = with_climb_feedforward(pd, cessna_model)
    assert pd.constants["ff_t_hdot"] == 0.0 and with_ff.constants["ff_t_hdot"] == pytest.approx(0.120, abs=0.002)
    sc = _climb(tmp_path, cessna, 400.0, 2700.0)
    rms = {}
    for name, p in (("ff", with_ff), ("none", pd)):
        tr = run(sc, ScheduledPIDController(cessna, sc.trim, ScheduledPIDGains(grid, (p,))), compute_delay=True)
        v = judge(tr)
        rms[name] = next((e["value"] for e in v.evidence if e["channel"] == "airspeed"), 0.0)
        assert v.verdict == ("settled" if name == "ff" else "not settled"), (name, v.detail)
    assert rms["none"] > 0.4
    frozen = [PIDController(cessna, tp, g, 0.01, compiled=False, climb_feedforward=k) for k in (0.0, 0.12)]
    (outer0, inner0), (outer1, inner1) = (pid_blocks(c, tp.x) for c in frozen)
    np.testing.assert_array_equal(inner1.D, inner0.D)
    fb = [i for i, n in enumerate(outer0.input_labels) if not n.endswith("_ref")]  # the measured outputs
    for z in np.exp(1j * 0.01 * np.array([0.01, 0.1, 1.0, 10.0])):  # the feedback's frequency response, unchanged
        g0, g1 = (_response(b, z)[:, fb] for b in (outer0, outer1))
        np.testing.assert_allclose(g1, g0, rtol=1e-12, atol=1e-12)
    alt = outer0.input_labels.index("altitude_ref")
    t = outer0.output_labels.index("delta_t")
    z = np.exp(0.01j)  # 1 rad/s: the reference's path to the throttle does change
    assert abs(_response(outer1, z)[t, alt] - _response(outer0, z)[t, alt]) > 1e-3


def _response(blk, z: complex) -> np.ndarray:
    """The transfer matrix of the discrete block at ``z``."""
    A, B, C, D = (np.asarray(m, dtype=complex) for m in (blk.A, blk.B, blk.C, blk.D))
    return C @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B) + D


def test_feedforward_is_the_gain_times_the_reference_rate(cessna, cessna_model):
    """In the hold zone a reference 6 m above the prefiltered one moves the throttle (its low-pass off) by
    ``ff_t_hdot`` times the prefiltered reference's rate ``a_h (h_c - h_f) / dt`` (1e-9); at the entry into the
    hold zone the throttle is continuous with it as without it (1e-12). (``ff_t_hdot = 0``, the
    fixed PID's default, is the law without it to the last bit: tests/test_pid_compiled.py flies it against the
    reference law, which has no such term.)"""
    from fwctl.model.frames import SCALAR

    tp = grid_trim(cessna, cessna_model, 55.0, 1524.0)
    c0 = PIDController(cessna, tp, design_pid(cessna, tp, dt=0.01), 0.01, compiled=False).law_constants()
    s = {k: 0.0 for k in pid_law.STATE}
    y = [0.0] * NOBS
    y[2], y[3], y[7], y[12] = -1524.0, 55.0, 0.0, 55.0
    s.update(h_f=1524.0, Va_f=55.0, zone=0.0, delta_t=c0["ff_t"], act_t=c0["ff_t"], theta_c=c0["ff_theta"])
    ref = [1530.0, 0.0, 55.0, 0.0]
    outs = []
    for k in (0.0, 0.25):
        s1 = dict(s)
        outs.append(pid_law.outer_loops(s1, y, ref, c0 | {"ff_t_hdot": k, "a_t": 1.0}, SCALAR)[2])
    rate = c0["a_h"] * (ref[0] - 1524.0) / 0.01
    assert outs[1] - outs[0] == pytest.approx(0.25 * rate, rel=1e-9)
    # entering the hold zone from the climb zone (full throttle, 6 m below the reference): the throttle integrator is
    # back-calculated with the feed-forward in, so the throttle is the same with and without it (bumpless)
    s.update(zone=1.0, delta_t=0.9, act_t=0.9)
    entry = []
    for k in (0.0, 0.25):
        s1 = dict(s)
        entry.append(pid_law.outer_loops(s1, y, ref, c0 | {"ff_t_hdot": k, "a_t": 1.0}, SCALAR)[2])
        assert s1["zone"] == 0.0
    assert entry[1] == pytest.approx(entry[0], abs=1e-12) and abs(entry[0] - 0.9) < 0.01


# -- the disk cache of the gain table -------------------------------------------------------------------------------
def test_cached_table_is_the_fresh_design_and_a_setting_invalidates_it(isolated_table_cache, aerosonde, monkeypatch):
    """The Aerosonde's gain table on one point (25 m/s, 100 m): designed once and written to the cache; a new process
    (the in-process caches emptied) reads it back without designing (the design function replaced by one that
    fails), equal to a fresh design (cache=False) in every constant and gain; a changed design setting (``wn_V``), a
    changed grid or a changed sample period is another key, designed anew; a corrupt file is a miss."""
    from fwctl.sim.harness import model_for

    model = model_for(aerosonde)
    grid, base = ScheduleGrid(va=(25.0,), altitude=(100.0,)), pid_design_for(aerosonde)
    first = design_table(aerosonde, model, grid, 0.01, base, grid_trim)
    files = sorted(isolated_table_cache.glob("pid_table_*.pkl"))
    assert len(files) == 1
    designed = []
    real = schedule_pid._design_table

    def counting(*args):  # noqa: ANN002, ANN202
        designed.append(args[2])
        return real(*args)

    monkeypatch.setattr(schedule_pid, "_design_table", counting)
    monkeypatch.setattr(schedule_pid, "_TABLES", {})
    again = design_table(aerosonde, model, grid, 0.01, base, grid_trim)
    assert designed == []  # read from the disk
    monkeypatch.setattr(schedule_pid, "_POINTS", {})
    fresh = design_table(aerosonde, model, grid, 0.01, base, grid_trim, cache=False)
    assert len(designed) == 1
    for t in (again, fresh):
        np.testing.assert_array_equal(t.table(), first.table())
        assert t.points[0].constants == first.points[0].constants and t.points[0].gains == first.points[0].gains
    assert first.points[0].constants["ff_t_hdot"] > 0.0
    n = len(designed)
    design_table(aerosonde, model, grid, 0.01, dataclasses.replace(base, wn_V=0.9 * base.wn_V), grid_trim)
    design_table(aerosonde, model, dataclasses.replace(grid, pid_climb_feedforward=False), 0.01, base, grid_trim)
    design_table(aerosonde, model, grid, 0.02, base, grid_trim)
    assert len(designed) == n + 3 and len(list(isolated_table_cache.glob("pid_table_*.pkl"))) == 4
    key = files[0].stem.removeprefix("pid_table_")
    files[0].write_bytes(b"not a pickle")
    monkeypatch.setattr(schedule_pid, "_TABLES", {})
    assert table_cache.load(key, ScheduledPIDGains, grid) is None
    design_table(aerosonde, model, grid, 0.01, base, grid_trim)
    assert len(designed) == n + 4  # designed again, and the file rewritten
    assert table_cache.load(key, ScheduledPIDGains, grid) is not None
