"""Compact saved runs (format ``fwctl-run-4``): the size of a run file, its round trip through ``load_run``
(compact, exact and strided), the metrics and verdict of a loaded run, and the formats it still reads."""

from __future__ import annotations

import dataclasses
import json
import lzma
import math

import numpy as np
import pytest

import fwctl.sim
from fwctl.model.state import NX, Wind
from fwctl.sim.metrics import compute_metrics
from fwctl.sim.runner import fly
from fwctl.sim.runs import FORMAT, RESOLUTION, RunFileError, load_run_metadata, save_run, strided
from fwctl.sim.verdict import judge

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


def test_compact_run_size_per_simulated_second(tmp_path, ekf_run):
    """Bytes per simulated second of the heaviest run kind (EKF estimates in moderate turbulence, every series
    noisy). Measured: this run 2.3 kB/s (fwctl-run-3: 6.4 kB/s), 1.6 kB/s with every second sample, 28 kB/s
    exact; a calm truth run 0.6 kB/s. The main job (464 runs, ~35,000 simulated seconds, 80 % of them turbulent)
    has ~0.7 kB/s on average for its runs within 30 MB: the bound leaves 50 % above this worst kind, and the exact
    coding must stay 8x larger (the quantization is what makes the file small)."""
    tr = ekf_run
    seconds = float(tr.t[-1] - tr.t[0])
    compact = save_run(tmp_path / "c.npz", tr).stat().st_size
    exact = save_run(tmp_path / "e.npz", tr, exact=True).stat().st_size
    half = save_run(tmp_path / "h.npz", tr, every=2).stat().st_size
    assert compact / seconds <= 3500.0, f"{compact} bytes for {seconds} s"
    assert exact >= 8 * compact, (exact, compact)
    assert half <= 0.8 * compact, (half, compact)


def test_predictions_are_used(tmp_path, ekf_run):
    """The estimate is coded against the true observation and the gust against the state and air data (the
    predictions that make a turbulent EKF run small); the steady wind is coded on its own."""
    codec = load_run_metadata(save_run(tmp_path / "p.npz", ekf_run))["codec"]
    assert codec["wind"]["base"] == "air" and codec["wind"]["base_cols"] == [Wind.UG, Wind.VG, Wind.WG]
    assert codec["yhat"]["base"] == "obs" and len(codec["yhat"]["base_cols"]) >= 8
    assert codec["x"]["base"] is None and all(o in (0, 1, 2) for o in codec["x"]["order"])


def _flat(d: dict, pre: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{pre}{k}.") if isinstance(v, dict) else {f"{pre}{k}": v})
    return out


#: How far a metric of a loaded run may be from the flown run's (absolute, in the metric's unit). A mean, RMS or
#: peak moves by at most half its channel's step (1 mm, 1e-4 rad, 1 mm/s, 1e-4 of an input); a time read off a
#: band crossing by a few samples; a share of time by a few samples of the run (1201 here).
METRIC_TOL = {"rise_time": 0.05, "settling_time": 0.05, "overshoot": 2e-3, "steady_state_error": 1e-3,
              "rms_error": 1e-3, "control_effort": 1e-4, "saturation": 5.0 / 1201, "saturation_fraction": 5.0 / 1201,
              "phi_max_used": 1e-4, "alpha_max_used": 1e-4, "max_bank": 1e-4, "sideslip_rms": 1e-4,
              "total_variation": 2e-3, "estimation": 5e-3, "nees_mean": 0.05, "compute_time": 1e-7,
              "duration_flown": 0.0}  # fmt: skip


def _tol(key: str) -> float:
    parts = key.split(".")
    if parts[0].startswith("controller_"):  # the controller's counters, saved as they are
        return 0.0
    for p in (parts[-1], parts[0]):
        if p in METRIC_TOL:
            return METRIC_TOL[p]
    if any(p.startswith("compute_time") for p in parts):
        return METRIC_TOL["compute_time"]
    raise KeyError(key)


@pytest.mark.parametrize("kind", ["ekf", "calm"])
def test_loaded_run_gives_the_flown_verdict_and_metrics(tmp_path, ekf_run, aerosonde, kind):
    """The metrics and verdict recomputed from a loaded run are the flown run's: the same verdict and detail,
    every metric within :data:`METRIC_TOL` (the rate limits, saved with the run, count the rate saturation)."""
    tr = ekf_run if kind == "ekf" else fly(aerosonde, "lqr", "airspeed-step", duration=12.0).trajectory
    back = fwctl.sim.load_run(save_run(tmp_path / "m.npz", tr))
    np.testing.assert_array_equal(back.rate_max, tr.rate_max)
    assert (back.compute_delay, back.estimator_inputs) == (tr.compute_delay, tr.estimator_inputs)
    v0, v1 = judge(tr), judge(back)
    assert (v1.verdict, v1.detail) == (v0.verdict, v0.detail)
    m0, m1 = _flat(compute_metrics(tr)), _flat(compute_metrics(back))
    m0 = {k: v for k, v in m0.items() if not k.startswith("estimator_compute_time")}  # not saved: wall time
    assert m1.keys() == m0.keys()
    for k, a in m0.items():
        b = m1[k]
        if isinstance(a, float) and isinstance(b, float):
            assert abs(a - b) <= _tol(k), f"{k}: flown {a!r}, loaded {b!r}"
        else:
            assert a == b, k


def test_strided_run(tmp_path, ekf_run):
    """``every=2`` keeps samples 0, 2, 4 ... of every series (within half a step), says so in the metadata, and
    its verdict is the flown run's; a stride that is not a positive int is refused."""
    tr = ekf_run
    p = save_run(tmp_path / "s.npz", tr, every=2)
    back, want = fwctl.sim.load_run(p), strided(tr, 2)
    assert load_run_metadata(p)["every"] == 2 and len(back.t) == math.ceil(len(tr.t) / 2)
    np.testing.assert_array_equal(back.t, tr.t[::2])
    for key in ("x", "u", "wind", "yhat", "nees", "compute_time"):
        q = np.asarray(RESOLUTION[key])
        err = np.abs(getattr(back, key) - getattr(want, key)).reshape(len(back.t), -1)
        assert np.all(err <= 0.5 * q * (1 + 1e-9) + 1e-12), key
    assert judge(back).verdict == judge(tr).verdict
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="every must be an int >= 1"):
            save_run(tmp_path / "bad.npz", tr, every=bad)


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


def _v3_entry(a: np.ndarray, step: list | None) -> tuple[np.ndarray, dict]:
    """A series as ``fwctl-run-3`` wrote it: first differences of the integers, zigzagged, byte planes, LZMA."""
    cols = a.reshape(len(a), -1)
    ints = cols.view(np.int64) if step is None else np.rint(cols / np.asarray(step)).astype(np.int64)
    d = np.diff(ints, axis=0, prepend=np.zeros((1, ints.shape[1]), np.int64))
    zz = ((d << 1) ^ (d >> 63)).view(np.uint64)
    planes = np.ascontiguousarray(zz.T).view(np.uint8).reshape(ints.shape[1], -1, 8).transpose(0, 2, 1)
    blob = np.frombuffer(lzma.compress(np.ascontiguousarray(planes).tobytes()), dtype=np.uint8)
    return blob, {"shape": list(a.shape), "order": 1, "step": step}


def test_format_3_files_still_load(tmp_path, ekf_run):
    """A run written by ``fwctl-run-3`` (one difference order per series, no prediction) reads back to within half
    its steps; a file of an unknown format is refused with its format named."""
    tr = ekf_run
    md = {**load_run_metadata(save_run(tmp_path / "n.npz", tr)), "format": "fwctl-run-3"}
    steps = {"x": [1e-3] * 6 + [1e-4] * 6, "y": [1e-3, 1e-4, 1e-4, 1e-4], "u": [1e-4] * 4, "u_cmd": [1e-4] * 4,
             "wind": [1e-2] * 6, "yhat": [1e-3] * 6 + [1e-4] * 6 + [1e-3, 1e-4, 1e-4, 1e-4], "t": None,
             "ref": None}  # fmt: skip
    arrays = {"x": tr.x, "y": tr.y[:, NX:], "u": tr.u, "u_cmd": tr.u_cmd, "wind": tr.wind, "yhat": tr.yhat,
              "t": tr.t, "ref": tr.ref}  # fmt: skip
    blobs, md["codec"] = {}, {}
    for k, a in arrays.items():
        blobs[k], md["codec"][k] = _v3_entry(np.asarray(a, dtype=float), steps[k])
    meta = np.frombuffer(lzma.compress(json.dumps(md).encode()), dtype=np.uint8)
    plain = {k: getattr(tr, k) for k in ("u_trim", "u_min", "u_max")}
    np.savez(tmp_path / "v3.npz", meta=meta, **plain, **blobs)
    back = fwctl.sim.load_run(tmp_path / "v3.npz")
    np.testing.assert_array_equal(back.t, tr.t)
    for k in ("x", "u", "wind", "yhat"):
        assert np.max(np.abs(getattr(back, k) - getattr(tr, k))) <= 0.5 * max(steps[k]) * (1 + 1e-9), k
    v9 = np.frombuffer(lzma.compress(json.dumps({**md, "format": "fwctl-run-9"}).encode()), dtype=np.uint8)
    np.savez(tmp_path / "v9.npz", meta=v9, **plain, **blobs)
    with pytest.raises(RunFileError, match=f"format 'fwctl-run-9', expected one of .*{FORMAT}"):
        fwctl.sim.load_run(tmp_path / "v9.npz")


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
