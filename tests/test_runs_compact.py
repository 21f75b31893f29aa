"""Compact saved runs: the size of a run file and its round trip through ``load_run``, compact and exact."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import fwctl.sim
from fwctl.model.state import NX
from fwctl.sim.runner import fly
from fwctl.sim.runs import RESOLUTION, load_run_metadata, save_run

SERIES = ("t", "x", "y", "u", "u_cmd", "ref", "wind", "yhat", "nees", "compute_time")


@pytest.fixture(scope="module")
def ekf_run(aerosonde):
    """The heaviest kind of run: EKF estimates in turbulence (every series present, all of them noisy)."""
    return fly(aerosonde, "pid", "altitude-step", wind="moderate", estimator="ekf", duration=12.0, seed=3).trajectory


def _step(key: str) -> np.ndarray:
    return np.asarray(RESOLUTION[key])


def test_compact_run_is_within_half_a_step_of_the_flown_one(tmp_path, ekf_run):
    tr = ekf_run
    back = fwctl.sim.load_run(save_run(tmp_path / "r.npz", tr, seed=3))
    for key in SERIES:
        a, b = getattr(tr, key), getattr(back, key)
        assert b.shape == a.shape and b.dtype == np.float64, key
        if key in ("t", "ref"):  # never quantized
            np.testing.assert_array_equal(b, a, err_msg=key)
            continue
        q = _step(key)
        err = np.abs(b - a).reshape(len(a), -1)
        assert np.all(err <= 0.5 * q * (1 + 1e-9) + 1e-15 * np.abs(a).reshape(len(a), -1)), key
        assert np.any(err > 0), f"{key}: nothing was quantized"
    assert back.est_errors.keys() == tr.est_errors.keys() and len(tr.est_errors) == 8
    # The errors are recomputed from the loaded estimate and observation: within the sum of their half steps.
    assert load_run_metadata(tmp_path / "r.npz")["est_from_yhat"]
    for k, v in tr.est_errors.items():
        assert np.max(np.abs(back.est_errors[k] - v)) <= RESOLUTION[f"est_{k}"][0] * (1 + 1e-9), k
    for k in ("u_trim", "u_min", "u_max"):
        np.testing.assert_array_equal(getattr(back, k), getattr(tr, k))
    assert (back.diverged, back.reason, back.reference) == (tr.diverged, tr.reason, tr.reference)
    assert back.controller_stats == json.loads(json.dumps(tr.controller_stats))


def test_exact_run_is_bit_for_bit(tmp_path, ekf_run):
    tr = ekf_run
    back = fwctl.sim.load_run(save_run(tmp_path / "r.npz", tr, exact=True))
    for key in SERIES:
        np.testing.assert_array_equal(getattr(back, key), getattr(tr, key), err_msg=key)
    for k, v in tr.est_errors.items():
        np.testing.assert_array_equal(back.est_errors[k], v, err_msg=k)
    assert all(c["step"] is None for c in load_run_metadata(tmp_path / "r.npz")["codec"].values())


def test_errors_that_are_not_the_estimates_are_stored(tmp_path, ekf_run):
    """A user's estimator whose errors are not its estimate minus the true observation keeps them as saved."""
    errs = {k: np.asarray(v) + 0.01 for k, v in ekf_run.est_errors.items()}
    tr = dataclasses.replace(ekf_run, est_errors=errs)
    for exact in (False, True):
        p = save_run(tmp_path / f"u{exact}.npz", tr, exact=exact)
        assert not load_run_metadata(p)["est_from_yhat"]
        back = fwctl.sim.load_run(p)
        for k, v in errs.items():
            half = 0.0 if exact else 0.5 * RESOLUTION[f"est_{k}"][0]
            assert np.max(np.abs(back.est_errors[k] - v)) <= half * (1 + 1e-9), k


def test_recomputed_heading_error_wraps_at_pi(tmp_path, ekf_run):
    """A heading flown at 180 deg: estimate and truth on opposite sides of +-pi give a small error, not 2 pi."""
    from fwctl.model.frames import wrap_pi
    from fwctl.model.state import Obs

    x, y, yh = ekf_run.x.copy(), ekf_run.y.copy(), ekf_run.yhat.copy()
    psi = np.pi - 2e-4  # [rad]
    e = np.asarray(ekf_run.est_errors["psi"])
    x[:, Obs.PSI] = y[:, Obs.PSI] = psi
    yh[:, Obs.PSI] = wrap_pi(psi + e)
    errs = {**ekf_run.est_errors, "psi": np.asarray(wrap_pi(yh[:, Obs.PSI] - psi), dtype=float)}
    tr = dataclasses.replace(ekf_run, x=x, y=y, yhat=yh, est_errors=errs)
    assert np.any(yh[:, Obs.PSI] < 0) and np.max(np.abs(errs["psi"])) < 0.1  # the case: both sides of +-pi
    p = save_run(tmp_path / "w.npz", tr)
    assert load_run_metadata(p)["est_from_yhat"]
    back = fwctl.sim.load_run(p)
    assert np.max(np.abs(back.est_errors["psi"] - errs["psi"])) <= RESOLUTION["est_psi"][0] * (1 + 1e-9)


def test_compact_run_size_bound(tmp_path, ekf_run):
    """Bytes per plant step of the heaviest run kind. Measured: the 60 s runs of the comparison 5-51 B a step (calm
    truth runs to EKF runs in moderate turbulence), this 12 s EKF run 64 and 345 exact (5.4x); zlib of the float64
    series (format fwctl-run-1) 170-400. The comparison's 144 runs in 30 MB leave ~150 B a step on average: the
    bound asks for 90 on this worst kind and a 4x gain on the exact coding."""
    tr = ekf_run
    compact = save_run(tmp_path / "c.npz", tr).stat().st_size
    exact = save_run(tmp_path / "e.npz", tr, exact=True).stat().st_size
    n = len(tr.t)
    assert compact / n <= 90.0, f"{compact} bytes for {n} steps"
    assert exact >= 4 * compact, (exact, compact)


def test_non_finite_and_huge_series_are_kept_exact(tmp_path, ekf_run):
    """A diverged run's NaN or a value beyond 2**50 steps of its channel falls back to the exact coding."""
    x = ekf_run.x.copy()
    x[-3:, 9] = np.nan
    u = ekf_run.u.copy()
    u[-1, 0] = 1e12
    tr = dataclasses.replace(ekf_run, x=x, u=u, diverged=True, reason="non-finite state")
    p = save_run(tmp_path / "d.npz", tr)
    back = fwctl.sim.load_run(p)
    np.testing.assert_array_equal(back.x, x)
    np.testing.assert_array_equal(back.u, u)
    codec = load_run_metadata(p)["codec"]
    assert codec["x"]["step"] is None and codec["u"]["step"] is None and codec["u_cmd"]["step"] is not None


def test_truth_run_keeps_only_the_observations_extra_channels(tmp_path, aerosonde):
    tr = fly(aerosonde, "lqr", "course-step", duration=3.0).trajectory
    p = save_run(tmp_path / "t.npz", tr)
    md = load_run_metadata(p)
    assert md["y_states_from_x"] and md["codec"]["y"]["shape"] == [len(tr.t), tr.y.shape[1] - NX]
    back = fwctl.sim.load_run(p)
    np.testing.assert_array_equal(back.y[:, :NX], back.x)
    assert np.max(np.abs(back.y - tr.y)) <= 0.5 * max(RESOLUTION["y"]) * (1 + 1e-9)


def test_format_1_files_still_load(tmp_path, ekf_run):
    """A run written by the previous format (one ``np.savez_compressed`` array per series) reads back exactly."""
    tr = ekf_run
    md = json.loads(json.dumps({**load_run_metadata(save_run(tmp_path / "n.npz", tr)), "format": "fwctl-run-1"}))
    md.pop("codec")
    md.pop("est_from_yhat")
    md["y_states_from_x"] = False
    arrays = {k: getattr(tr, k) for k in (*SERIES, "u_trim", "u_min", "u_max")}
    arrays |= {f"est_{k}": v for k, v in tr.est_errors.items()}
    np.savez_compressed(tmp_path / "old.npz", meta=np.array(json.dumps(md)), **arrays)
    back = fwctl.sim.load_run(tmp_path / "old.npz")
    for key in SERIES:
        np.testing.assert_array_equal(getattr(back, key), getattr(tr, key), err_msg=key)


def test_empty_and_single_sample_series_round_trip(tmp_path, ekf_run):
    """A run that ended at its first step: one sample per series, no controller sample timed."""
    n1 = {k: getattr(ekf_run, k)[:1] for k in ("t", "x", "y", "u", "u_cmd", "ref", "wind", "yhat", "nees")}
    tr = dataclasses.replace(ekf_run, **n1, compute_time=np.zeros(0), est_errors={}, diverged=True, reason="x")
    for exact in (False, True):
        back = fwctl.sim.load_run(save_run(tmp_path / f"one{exact}.npz", tr, exact=exact))
        assert back.compute_time.shape == (0,) and back.est_errors == {}
        for key in n1:
            assert getattr(back, key).shape == getattr(tr, key).shape, key
        np.testing.assert_array_equal(back.t, tr.t)
