"""Saved runs: every time series of a :class:`~fwctl.sim.harness.Trajectory` and its metadata, on disk.

Two formats, chosen by the file's suffix:

* ``.npz`` (numpy archive, format ``fwctl-run-4``): one entry per series (``t``, ``x``, ``y``, ``u``,
  ``u_cmd``, ``ref``, ``wind``, ``yhat``, ``compute_time``, ``nees``, ``est_<name>``; ``u_trim``, ``u_min``,
  ``u_max`` as plain arrays) and ``meta``, LZMA-compressed JSON. Each series is coded by
  :mod:`fwctl.sim.run_codec` (``codec`` in the metadata): quantized to a fixed step per channel
  (:data:`RESOLUTION`, the default) or kept bit for bit (``exact=True``), the estimate predicted from the true
  observation and the gust from the state and air data, differenced along time, split into byte planes and
  LZMA-compressed. Read the entries with :func:`load_run`, not with ``np.load`` alone;
* ``.csv``: one flat table, a row per plant step and a column per signal (``t``, ``x_pn`` ... ``x_r``,
  ``y_va`` ... , ``u_delta_e`` ..., ``u_cmd_*``, ``ref_altitude`` ..., ``wind_*``, ``yhat_*``, ``nees``,
  ``est_*``, ``compute_time`` at the controller's sample steps, empty elsewhere), preceded by ``# meta: {json}``;
  always exact.

``save_run(..., every=k)`` keeps every k-th sample (``every`` in the metadata; the comparison saves its
turbulent runs so, :data:`fwctl.studies.compare.TURBULENT_EVERY`).

Units are those of the Trajectory: SI and radians. The metadata holds the aircraft, controller, scenario,
estimator, seed, the start condition, the reference profile, the actuator rate limits, the computation delay,
the run's status and the versions of fwctl, Python, numpy and CasADi, plus what the caller adds (the
comparison: the flown metrics and verdict). :func:`load_run` reads either format back into a Trajectory, and
the ``.npz`` formats of earlier versions: ``fwctl-run-1`` (one ``np.savez_compressed`` array per series),
``-2`` and ``-3`` (one difference order per series, no prediction, finer steps for the channels that are only
looked at); another format is refused with its name.

Notes
-----
Why quantize: a run's float64 series carry ~7 bytes of entropy per sample (turbulence, sensor noise and the
low mantissa bits of integrated states), so no lossless coding gets far below the 1-2 MB of a 60 s run. The
steps are what the metrics and verdicts need where they read a channel (a loaded run gives the flown verdict
and metrics within half a step; ``tests/test_runs_compact.py``) and coarser, from a fifth of the sensor noise to
about the noise itself, for the channels that are only looked at. A loaded value is within half a step of the
flown one. Non-finite values, or a series too large for its step (a diverged run), are kept exact. Measured on
the main job's 464 runs (``fwctl compare``): ``fwctl-run-3`` 55 MB; this format ~31 MB with every sample
(extrapolated from the 144 runs of one seed), 21.6 MB with the turbulent runs at every second sample (as the
comparison saves them). What is left is noise: the turbulence in the air data (Va, alpha, beta: 19 % of the
bytes) and the sensor noise in the estimate (20 %), each at the step the metrics need.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import lzma
import math
import platform
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.protocol import REF_NAMES
from fwctl.model.frames import wrap_pi
from fwctl.model.state import INPUT_NAMES, NOBS, NX, OBS_NAMES, STATE_NAMES, WIND_NAMES, Obs
from fwctl.sim.harness import Trajectory
from fwctl.sim.run_codec import LZMA_PRESET, decode, encode
from fwctl.sim.scenario import Reference, Step

__all__ = ["FORMAT", "RESOLUTION", "RunFileError", "save_run", "load_run", "load_run_metadata", "run_metadata",
           "slug", "strided"]  # fmt: skip

FORMAT = "fwctl-run-4"  #: format tag written into every file's metadata
_FORMATS = ("fwctl-run-1", "fwctl-run-2", "fwctl-run-3", FORMAT)  # formats load_run reads
_SERIES = {"x": STATE_NAMES, "y": OBS_NAMES, "u": INPUT_NAMES, "u_cmd": INPUT_NAMES, "ref": REF_NAMES,
           "wind": WIND_NAMES}  # fmt: skip

_POS, _VEL, _ANG, _RATE = 1e-3, 1e-3, 1e-4, 2e-3  # [m], [m/s], [rad], [rad/s]
_SURF, _CMD, _WIND = 1e-4, 2e-3, 1e-2  # [rad] and throttle [-], [m/s]
_EST_POS, _EST_VEL, _EST_RATE, _EST_AIR = 1e-2, 5e-2, 5e-3, 5e-3  # estimates: [m], [m/s], [rad/s], [rad]
_X_STEP = (_POS,) * 3 + (1e-2,) * 3 + (_ANG,) * 3 + (_RATE,) * 3
_OBS_STEP = _X_STEP + (_VEL, _ANG, _ANG, _ANG)
_YHAT_STEP = (_EST_POS,) * 3 + (_EST_VEL,) * 3 + (_ANG,) * 3 + (_EST_RATE,) * 3 + (1e-2, _EST_AIR, _EST_AIR, _ANG)
_EST_STEP = {"phi": _ANG, "theta": _ANG, "psi": _ANG, "chi": _ANG, "pn": _EST_POS, "pe": _EST_POS, "h": _EST_POS,
             "Va": 1e-2}  # fmt: skip

#: Quantization step of each channel in a compact ``.npz`` run (SI units, radians), by what reads it.
#:
#: * What the metrics and verdicts read keeps the steps of ``fwctl-run-3``: altitude (``pd``) 1 mm, bank and
#:   pitch 1e-4 rad (0.006 deg), airspeed 1 mm/s, alpha, beta and course 1e-4 rad, the applied inputs 1e-4 rad
#:   (a twentieth of a hobby servo's 0.1 deg; throttle 1e-4), compute time 100 ns. The estimates that the
#:   estimation errors are taken from: angles and course 1e-4 rad, position 1 cm and airspeed 1 cm/s (the errors'
#:   RMS are 0.04-0.2 m and m/s; the GPS position noise is 0.2 m).
#: * The other channels are for looking at: north and east position 1 mm, body velocities 1 cm/s (a fifth of the
#:   GPS ground-speed noise, 0.05 m/s), heading 1e-4 rad, body rates 2e-3 rad/s (about the gyro noise, 2.3e-3
#:   rad/s; 0.11 deg/s); the estimate's body velocities 5 cm/s (the GPS ground-speed noise), rates 5e-3 rad/s,
#:   alpha and beta 5e-3 rad (0.3 deg): what the controller saw, at about its own noise; the commands 2e-3 rad
#:   (0.11 deg, a hobby servo's resolution), wind 1 cm/s (1/100 of the light turbulence's ~1 m/s sigma), NEES
#:   0.5 (of a 17-dof statistic, mean ~17).
#:
#: ``t`` and ``ref`` are always exact, and so is a series without an entry (``est_<name>`` of a user's estimator).
RESOLUTION: dict[str, tuple[float, ...]] = {
    "x": _X_STEP, "y": _OBS_STEP, "yhat": _YHAT_STEP, "u": (_SURF,) * 4, "u_cmd": (_CMD,) * 4,
    "wind": (_WIND,) * 6, "compute_time": (1e-7,), "nees": (0.5,),
    **{f"est_{k}": (v,) for k, v in _EST_STEP.items()},
}  # fmt: skip
#: The prediction (:data:`fwctl.sim.run_codec.BASES`) each series is coded against: the estimate against the true
#: observation, the turbulence against the kinematics of the state and air data.
_BASE = {"yhat": "obs", "wind": "air"}
#: The order series are coded and decoded in (a prediction reads series coded before it); others follow.
_ORDER = ("t", "x", "y", "u", "u_cmd", "ref", "compute_time", "yhat", "nees", "wind")


def _coding_order(keys: dict[str, Any]) -> list[str]:
    return [k for k in _ORDER if k in keys] + [k for k in keys if k not in _ORDER]


class RunFileError(ValueError):
    """A run file cannot be written or read (unknown suffix, missing series, not an fwctl run)."""


def slug(name: str) -> str:
    """A file-name-safe form of a scenario path or controller reference (``a/b/my run.toml`` -> ``my_run``)."""
    stem = Path(name).stem if name.endswith(".toml") else name
    if ":" in name:
        mod, _, attr = name.rpartition(":")
        stem = f"{Path(mod).stem}-{attr}"
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem)


def _versions() -> dict[str, str]:
    import casadi

    import fwctl

    return {"fwctl": fwctl.__version__, "python": platform.python_version(), "numpy": np.__version__,
            "casadi": casadi.__version__}  # fmt: skip


def run_metadata(tr: Trajectory, **extra: Any) -> dict[str, Any]:
    """The metadata saved with a run: names, status, reference profile, versions, plus ``extra`` fields.

    Parameters
    ----------
    tr : Trajectory
        The run.
    **extra
        JSON-serializable fields (e.g. ``seed``, ``estimator``, ``wind``, ``start``, ``controller_dt``).

    Returns
    -------
    dict
    """
    ref = tr.reference
    meta: dict[str, Any] = {
        "format": FORMAT,
        "aircraft": tr.aircraft,
        "controller": tr.controller,
        "scenario": tr.scenario,
        "diverged": tr.diverged,
        "reason": tr.reason,
        "controller_stats": _plain(tr.controller_stats),
        "estimator_stats": _plain(tr.estimator_stats),
        "rate_max": None if tr.rate_max is None else np.asarray(tr.rate_max, dtype=float).tolist(),
        "compute_delay": bool(tr.compute_delay),
        "estimator_inputs": tr.estimator_inputs,
        "reference": None if ref is None else {"base": list(ref.base),
                                              "steps": [[s.channel, s.time, s.delta, s.ramp] for s in ref.steps],
                                              "follow": [[s.channel, s.time, s.delta, s.ramp] for s in ref.follow]},
        "versions": _versions(),
    }  # fmt: skip
    meta.update(_plain(extra))
    return meta


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(d, default=lambda o: o.item() if isinstance(o, np.generic) else str(o)))


def strided(tr: Trajectory, every: int) -> Trajectory:
    """``tr`` with every ``every``-th sample of its time series (from the first; the last too when it falls on
    the stride), as :func:`save_run` stores it with ``every``; the controller's compute times too when there is
    one per sample."""
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"every must be an int >= 1, got {every!r}")
    if every == 1:
        return tr
    n = len(tr.t)
    cut = slice(None, None, every)

    def pick(a: Any) -> Any:
        return a[cut] if a is not None and len(a) == n else a

    return dataclasses.replace(
        tr, t=tr.t[cut], x=tr.x[cut], y=tr.y[cut], u=tr.u[cut], u_cmd=tr.u_cmd[cut], ref=tr.ref[cut],
        wind=tr.wind[cut], yhat=pick(tr.yhat), nees=pick(tr.nees), compute_time=pick(tr.compute_time),
        est_errors={k: pick(np.asarray(v)) for k, v in tr.est_errors.items()},
    )  # fmt: skip


def save_run(path: str | Path, tr: Trajectory, *, exact: bool = False, every: int = 1, **meta: Any) -> Path:
    """Write a run to ``path`` (``.npz`` or ``.csv``, by suffix); returns the path.

    Parameters
    ----------
    path : str or Path
        Target file; its folder is created.
    tr : Trajectory
        The run.
    exact : bool
        ``.npz`` only: keep every series bit for bit (about 5x larger) instead of quantizing it to
        :data:`RESOLUTION` (a CSV is always exact).
    every : int
        Keep every ``every``-th sample of the flight (:func:`strided`; ``every`` in the metadata): 2 halves the
        file of a turbulent run (the noise of turbulence and sensors is in every sample, so a coarser step would
        not); 1 (default) keeps every sample.
    **meta
        Extra metadata (see :func:`run_metadata`); ``controller_dt`` [s] places the compute times in a CSV.

    Raises
    ------
    RunFileError
        For a suffix other than ``.npz`` or ``.csv``.
    """
    p = Path(path)
    if p.suffix not in (".npz", ".csv"):
        raise RunFileError(f"{p}: a run is saved as .npz or .csv, got suffix {p.suffix!r}")
    tr = strided(tr, every)
    p.parent.mkdir(parents=True, exist_ok=True)
    md = run_metadata(tr, **meta)
    md["every"] = every
    # The observation repeats the 12 states: store only its air data and course when it does.
    md["y_states_from_x"] = bool(tr.y.shape == (len(tr.t), NOBS) and np.array_equal(tr.y[:, :NX], tr.x))
    if p.suffix == ".npz":
        series: dict[str, NDArray[Any]] = {k: getattr(tr, k) for k in ("t", *_SERIES, "compute_time")}
        if md["y_states_from_x"]:
            series["y"] = tr.y[:, NX:]
        if tr.yhat is not None:
            series["yhat"] = tr.yhat
        if tr.nees is not None:
            series["nees"] = tr.nees
        md["est_from_yhat"] = _errors_derivable(tr, exact)
        if not md["est_from_yhat"]:
            series.update({f"est_{k}": np.asarray(v) for k, v in tr.est_errors.items()})
        codec: dict[str, dict[str, Any]] = {}
        blobs: dict[str, NDArray[np.uint8]] = {}
        ctx: dict[str, NDArray[np.float64]] = {}
        for key in _coding_order(series):
            step = None if exact else RESOLUTION.get(key)
            if key == "y" and step is not None and md["y_states_from_x"]:
                step = step[NX:]
            a = np.asarray(series[key], dtype=float)
            blobs[key], codec[key], ctx[key] = encode(a, step, _BASE.get(key), ctx)
        md["codec"] = codec
        plain = {k: np.asarray(getattr(tr, k), dtype=float) for k in ("u_trim", "u_min", "u_max")}
        with p.open("wb") as fh:
            meta = np.frombuffer(lzma.compress(json.dumps(md).encode(), preset=LZMA_PRESET), dtype=np.uint8)
            np.savez(fh, meta=meta, **plain, **blobs)
        return p
    md.update(u_trim=tr.u_trim.tolist(), u_min=tr.u_min.tolist(), u_max=tr.u_max.tolist())
    cols, data = _flat(tr, meta.get("controller_dt"), md["y_states_from_x"])
    md["compute_time_every"] = _ctrl_every(tr, meta.get("controller_dt"))
    with p.open("w", newline="") as fh:
        fh.write(f"# meta: {json.dumps(md)}\n")
        w = csv.writer(fh)
        w.writerow(cols)
        for row in data:
            w.writerow(["" if math.isnan(v) else repr(float(v)) for v in row])
    return p


def _meta(entry: NDArray[Any]) -> dict[str, Any]:
    """The metadata of an ``.npz`` run: LZMA-compressed UTF-8 JSON bytes (``fwctl-run-3``) or a string entry."""
    if entry.dtype == np.uint8:
        return dict(json.loads(lzma.decompress(entry.tobytes()).decode()))
    return dict(json.loads(str(entry)))


_EST_ANGLES = {"phi": Obs.PHI, "theta": Obs.THETA, "psi": Obs.PSI, "chi": Obs.CHI}


def _obs_errors(yhat: NDArray[np.float64], y: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Estimate minus truth of every sample, as :func:`fwctl.estimation.truth.obs_errors` computes each one from
    the estimated and the true observation (angles wrapped to (-pi, pi] [rad], pn, pe, h [m], Va [m/s])."""
    out = {k: np.asarray(wrap_pi(yhat[:, i] - y[:, i]), dtype=float) for k, i in _EST_ANGLES.items()}
    out |= {"pn": yhat[:, Obs.PN] - y[:, Obs.PN], "pe": yhat[:, Obs.PE] - y[:, Obs.PE],
            "h": -(yhat[:, Obs.PD] - y[:, Obs.PD]), "Va": yhat[:, Obs.VA] - y[:, Obs.VA]}  # fmt: skip
    return {k: out[k] for k in ("phi", "theta", "psi", "chi", "pn", "pe", "h", "Va")}


def _errors_derivable(tr: Trajectory, exact: bool) -> bool:
    """Whether the run's estimation errors are those of its estimate and true observation at every sample (the
    errors of fwctl's estimators), so that :func:`load_run` recomputes them instead of storing them: bit for bit
    for an exact file, to 1e-12 otherwise (the loaded errors are then within one step of the estimate's and the
    observation's rounding)."""
    if tr.yhat is None or not tr.est_errors or tr.yhat.shape != tr.y.shape:
        return False
    want = _obs_errors(tr.yhat, tr.y)
    if set(tr.est_errors) != set(want):
        return False
    for k, v in tr.est_errors.items():
        v = np.asarray(v, dtype=float)
        if v.shape != want[k].shape:
            return False
        if not (np.array_equal(v, want[k]) if exact else np.allclose(v, want[k], rtol=0.0, atol=1e-12)):
            return False
    return True


def _ctrl_every(tr: Trajectory, controller_dt: float | None) -> int | None:
    n = len(tr.t)
    if len(tr.compute_time) == 0 or n < 2:
        return None
    if controller_dt:
        return max(1, int(round(controller_dt / float(tr.t[1] - tr.t[0]))))
    return max(1, int(math.ceil(n / len(tr.compute_time))))


def _flat(tr: Trajectory, controller_dt: float | None, y_dedup: bool) -> tuple[list[str], NDArray[np.float64]]:
    n = len(tr.t)
    cols, blocks = ["t"], [tr.t[:, None]]
    for key, names in _SERIES.items():
        if key == "y" and y_dedup:
            cols += [f"y_{nm}" for nm in names[NX:]]
            blocks.append(tr.y[:, NX:])
            continue
        cols += [f"{key}_{nm}" for nm in names]
        blocks.append(getattr(tr, key))
    if tr.yhat is not None:
        cols += [f"yhat_{nm}" for nm in OBS_NAMES]
        blocks.append(tr.yhat)
    if tr.nees is not None:
        cols.append("nees")
        blocks.append(tr.nees[:, None])
    for k, v in tr.est_errors.items():
        cols.append(f"est_{k}")
        col = np.full(n, np.nan)
        col[: len(v)] = v
        blocks.append(col[:, None])
    every = _ctrl_every(tr, controller_dt)
    ct = np.full(n, np.nan)
    if every is not None:
        idx = np.arange(0, n, every)[: len(tr.compute_time)]
        ct[idx] = tr.compute_time[: len(idx)]
    cols.append("compute_time")
    blocks.append(ct[:, None])
    return cols, np.hstack(blocks)


def load_run(path: str | Path) -> Trajectory:
    """Read a run saved by :func:`save_run` (or by ``fwctl simulate --save``, ``compare``, ``montecarlo``).

    Parameters
    ----------
    path : str or Path
        A ``.npz`` or ``.csv`` run file.

    Returns
    -------
    Trajectory
        With the saved series, names, status and reference profile; ``meta`` of the file is available from
        :func:`load_run_metadata`.

    Raises
    ------
    RunFileError
        If the file is missing, has another suffix, or is not an fwctl run.
    """
    p = Path(path)
    if not p.is_file():
        raise RunFileError(f"{p}: no such run file")
    if p.suffix == ".npz":
        with np.load(p, allow_pickle=False) as z:
            if "meta" not in z:
                raise RunFileError(f"{p}: not an fwctl run (no 'meta' entry)")
            md = _meta(z["meta"])
            codec = md.get("codec", {})
            arr: dict[str, NDArray[Any]] = {}
            for k in _coding_order(dict.fromkeys(z.files)):
                if k != "meta":
                    arr[k] = decode(np.asarray(z[k]), codec[k], arr) if k in codec else np.asarray(z[k])
    elif p.suffix == ".csv":
        md, arr = _read_csv(p)
    else:
        raise RunFileError(f"{p}: a run file is .npz or .csv, got suffix {p.suffix!r}")
    if md.get("format") not in _FORMATS:
        raise RunFileError(
            f"{p}: not an fwctl run file (format {md.get('format')!r}, expected one of {', '.join(_FORMATS)})"
        )
    missing = [k for k in ("t", *_SERIES) if k not in arr]
    if missing:
        raise RunFileError(f"{p}: missing series {', '.join(missing)}")
    if md.get("y_states_from_x"):
        arr["y"] = np.hstack([arr["x"], arr["y"]])
    if md.get("est_from_yhat"):
        arr.update({f"est_{k}": v for k, v in _obs_errors(arr["yhat"], arr["y"]).items()})
    ref = md.get("reference")
    return Trajectory(
        t=arr["t"], x=arr["x"], y=arr["y"], u=arr["u"], u_cmd=arr["u_cmd"], ref=arr["ref"], wind=arr["wind"],
        yhat=arr.get("yhat"), compute_time=arr.get("compute_time", np.zeros(0)), diverged=bool(md["diverged"]),
        reason=md["reason"], scenario=md["scenario"], controller=md["controller"], aircraft=md["aircraft"],
        u_trim=np.asarray(arr.get("u_trim", md.get("u_trim")), dtype=float),
        u_min=np.asarray(arr.get("u_min", md.get("u_min")), dtype=float),
        u_max=np.asarray(arr.get("u_max", md.get("u_max")), dtype=float),
        reference=None if ref is None else Reference(
            tuple(ref["base"]), tuple(Step(int(s[0]), *s[1:]) for s in ref["steps"]),
            tuple(Step(int(s[0]), *s[1:]) for s in ref.get("follow", []))),
        controller_stats=md.get("controller_stats", {}), estimator_stats=md.get("estimator_stats", {}),
        nees=arr.get("nees"), est_errors={k[4:]: v for k, v in arr.items() if k.startswith("est_")},
        rate_max=None if md.get("rate_max") is None else np.asarray(md["rate_max"], dtype=float),
        compute_delay=bool(md.get("compute_delay", False)), estimator_inputs=md.get("estimator_inputs", "commanded"),
    )  # fmt: skip


def load_run_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata dict of a saved run (see :func:`run_metadata`)."""
    p = Path(path)
    if p.suffix == ".npz":
        with np.load(p, allow_pickle=False) as z:
            return _meta(z["meta"])
    return _read_csv(p)[0]


def _read_csv(p: Path) -> tuple[dict[str, Any], dict[str, NDArray[np.float64]]]:
    text = p.read_text()
    first, _, rest = text.partition("\n")
    if not first.startswith("# meta: "):
        raise RunFileError(f"{p}: not an fwctl run (no '# meta:' first line)")
    md = json.loads(first[len("# meta: ") :])
    rows = list(csv.reader(io.StringIO(rest)))
    cols, body = rows[0], rows[1:]
    data = np.array([[float(v) if v != "" else np.nan for v in r] for r in body], dtype=float).reshape(-1, len(cols))
    col = {c: data[:, i] for i, c in enumerate(cols)}
    arr: dict[str, NDArray[np.float64]] = {"t": col["t"]}
    for key, names in (*_SERIES.items(), ("yhat", OBS_NAMES)):
        if key == "y" and md.get("y_states_from_x"):
            names = names[NX:]
        keys = [f"{key}_{nm}" for nm in names]
        if all(k in col for k in keys):
            arr[key] = np.column_stack([col[k] for k in keys])
    if "nees" in col:
        arr["nees"] = col["nees"]
    for c in cols:
        if c.startswith("est_"):
            v = col[c]
            arr[c] = v[~np.isnan(v)]
    ct = col.get("compute_time")
    if ct is not None:
        arr["compute_time"] = ct[~np.isnan(ct)]
    return md, arr
