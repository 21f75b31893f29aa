"""Saved runs: every time series of a :class:`~fwctl.sim.harness.Trajectory` and its metadata, on disk.

Two formats, chosen by the file's suffix:

* ``.npz`` (numpy archive): one entry per series (``t``, ``x``, ``y``, ``u``, ``u_cmd``, ``ref``, ``wind``,
  ``yhat``, ``compute_time``, ``nees``, ``est_<name>``; ``u_trim``, ``u_min``, ``u_max`` as plain arrays) and
  ``meta``, a JSON string. Each series is encoded (:data:`RESOLUTION`, ``codec`` in the metadata): quantized to
  a fixed step per channel (``compact``, the default) or kept bit for bit (``exact=True``), then differenced
  along time, its bytes split into planes and LZMA-compressed. Read the entries with :func:`load_run`, not
  with ``np.load`` alone;
* ``.csv``: one flat table, a row per plant step and a column per signal (``t``, ``x_pn`` ... ``x_r``,
  ``y_va`` ... , ``u_delta_e`` ..., ``u_cmd_*``, ``ref_altitude`` ..., ``wind_*``, ``yhat_*``, ``nees``,
  ``est_*``, ``compute_time`` at the controller's sample steps, empty elsewhere), preceded by ``# meta: {json}``;
  always exact.

Units are those of the Trajectory: SI and radians. The metadata holds the aircraft, controller, scenario,
estimator, seed, the start condition, the reference profile, the run's status and the versions of fwctl,
Python, numpy and CasADi. :func:`load_run` reads either format back into a Trajectory (and the format
``fwctl-run-1`` of earlier versions: one ``np.savez_compressed`` array per series).

Notes
-----
Why the compact default: a run's float64 series carry ~7 bytes of entropy per sample (turbulence, sensor noise
and the low mantissa bits of integrated states), so no lossless coding gets far below the 1-2 MB of a 60 s run:
measured on the 18 runs of ``fwctl compare --aircraft aerosonde --controllers pid`` (calm, light and moderate
turbulence, true state and EKF), zlib of every series as in ``fwctl-run-1`` 24.6 MB, the exact coding here
20.1 MB, float32 and zlib 7.9 MB, the compact coding 2.7 MB. A loaded value is within half a step of
:data:`RESOLUTION` of the flown one. Non-finite values, or a series too large for its step (a diverged run),
are kept exact.
"""

from __future__ import annotations

import csv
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
from fwctl.sim.scenario import Reference, Step

__all__ = ["FORMAT", "RESOLUTION", "RunFileError", "save_run", "load_run", "load_run_metadata", "run_metadata",
           "slug"]  # fmt: skip

FORMAT = "fwctl-run-3"  #: format tag written into every file's metadata
_FORMATS = ("fwctl-run-1", "fwctl-run-2", FORMAT)  # formats load_run reads
_SERIES = {"x": STATE_NAMES, "y": OBS_NAMES, "u": INPUT_NAMES, "u_cmd": INPUT_NAMES, "ref": REF_NAMES,
           "wind": WIND_NAMES}  # fmt: skip

_POS, _VEL, _ANG, _RATE = 1e-3, 1e-3, 1e-4, 1e-4  # [m], [m/s], [rad], [rad/s]
_SURF, _WIND = 1e-4, 1e-2  # [rad] and throttle [-], [m/s]
_OBS_STEP = (_POS,) * 3 + (_VEL,) * 3 + (_ANG,) * 3 + (_RATE,) * 3 + (_VEL, _ANG, _ANG, _ANG)
_EST_STEP = {"phi": _ANG, "theta": _ANG, "psi": _ANG, "chi": _ANG, "pn": _POS, "pe": _POS, "h": _POS, "Va": _VEL}

#: Quantization step of each channel in a compact ``.npz`` run (SI units, radians): states, observations and
#: estimates (position 1 mm, velocity and airspeed 1 mm/s, angles 1e-4 rad = 0.006 deg, rates 1e-4 rad/s), inputs
#: (surfaces 1e-4 rad = 0.006 deg, a twentieth of a hobby servo's 0.1 deg resolution; throttle 1e-4), wind
#: (1 cm/s, 1/100 of the light turbulence's ~1 m/s sigma), compute time (100 ns), NEES (1e-3) and estimation
#: errors (as their channel). The rms of the rounding (step / sqrt(12)) of the states and observations is 80x or
#: more below the sensor noise of :class:`~fwctl.model.sensor_params.SensorParams` (gyros 2.3e-3 rad/s, GPS ground
#: speed 0.05 m/s, position 0.2 m), and every rounding is below the printed precision of every metric. ``t`` and
#: ``ref`` are always exact, and so is a series without an entry (``est_<name>`` of a user's estimator).
RESOLUTION: dict[str, tuple[float, ...]] = {
    "x": _OBS_STEP[:NX], "y": _OBS_STEP, "yhat": _OBS_STEP, "u": (_SURF,) * 4, "u_cmd": (_SURF,) * 4,
    "wind": (_WIND,) * 6, "compute_time": (1e-7,), "nees": (1e-3,),
    **{f"est_{k}": (v,) for k, v in _EST_STEP.items()},
}  # fmt: skip
#: LZMA preset: 1 saves a heavy run in ~56 ms of CPU (zlib of the float64 series took 69 ms) for 5 % more bytes
#: than the default 6 (157 ms).
_LZMA_PRESET = 1
_MAX_INT = 2.0**50  # largest |value / step| quantized (exact integers in float64, no int64 overflow in differences)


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
        "reference": None if ref is None else {"base": list(ref.base),
                                              "steps": [[s.channel, s.time, s.delta, s.ramp] for s in ref.steps],
                                              "follow": [[s.channel, s.time, s.delta, s.ramp] for s in ref.follow]},
        "versions": _versions(),
    }  # fmt: skip
    meta.update(_plain(extra))
    return meta


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    return json.loads(json.dumps(d, default=lambda o: o.item() if isinstance(o, np.generic) else str(o)))


def save_run(path: str | Path, tr: Trajectory, *, exact: bool = False, **meta: Any) -> Path:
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
    p.parent.mkdir(parents=True, exist_ok=True)
    md = run_metadata(tr, **meta)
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
        for key, a in series.items():
            step = None if exact else RESOLUTION.get(key)
            if key == "y" and step is not None and md["y_states_from_x"]:
                step = step[NX:]
            blobs[key], codec[key] = _encode(np.asarray(a, dtype=float), step)
        md["codec"] = codec
        plain = {k: np.asarray(getattr(tr, k), dtype=float) for k in ("u_trim", "u_min", "u_max")}
        with p.open("wb") as fh:
            meta = np.frombuffer(lzma.compress(json.dumps(md).encode(), preset=_LZMA_PRESET), dtype=np.uint8)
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
            arr = {k: _decode(np.asarray(z[k]), codec[k]) if k in codec else np.asarray(z[k])
                   for k in z.files if k != "meta"}  # fmt: skip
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


def _encode(a: NDArray[np.float64], step: tuple[float, ...] | None) -> tuple[NDArray[np.uint8], dict[str, Any]]:
    """One series as LZMA-compressed byte planes of its differences along time, and how to decode it.

    With ``step`` (one per column), the integers ``round(a / step)``; without, or when ``a`` holds a non-finite
    value or one beyond :data:`_MAX_INT` steps, the bit patterns of ``a`` (exact). The order of the difference
    (1 or 2) is the one with the smaller sum of magnitudes.
    """
    cols = a.reshape(len(a), int(np.prod(a.shape[1:], dtype=int)) if a.ndim > 1 else 1)
    q = None if step is None else np.asarray(step, dtype=float)
    if q is not None and (q.shape != (cols.shape[1],) or not np.isfinite(cols).all()
                          or (cols.size and float(np.max(np.abs(cols) / q)) >= _MAX_INT)):  # fmt: skip
        q = None
    ints = cols.view(np.int64) if q is None else np.rint(cols / q).astype(np.int64)
    with np.errstate(over="ignore"):  # bit patterns: wrapping differences, undone by wrapping sums
        d1 = np.diff(ints, axis=0, prepend=np.zeros((1, ints.shape[1]), np.int64))
        d2 = np.diff(d1, axis=0, prepend=np.zeros((1, ints.shape[1]), np.int64))
        zz = [((d << 1) ^ (d >> 63)).view(np.uint64) for d in (d1, d2)]  # zigzag: small magnitudes, small numbers
    order = 1 if float(np.sum(zz[0], dtype=float)) <= float(np.sum(zz[1], dtype=float)) else 2
    planes = np.ascontiguousarray(zz[order - 1].T).view(np.uint8).reshape(ints.shape[1], -1, 8).transpose(0, 2, 1)
    blob = np.frombuffer(lzma.compress(np.ascontiguousarray(planes).tobytes(), preset=_LZMA_PRESET), dtype=np.uint8)
    return blob, {"shape": list(a.shape), "order": order, "step": None if q is None else q.tolist()}


def _decode(blob: NDArray[np.uint8], spec: dict[str, Any]) -> NDArray[np.float64]:
    """Inverse of :func:`_encode`."""
    shape = tuple(int(n) for n in spec["shape"])
    n = shape[0] if shape else 0
    m = int(np.prod(shape[1:], dtype=int)) if len(shape) > 1 else 1
    planes = np.frombuffer(lzma.decompress(blob.tobytes()), dtype=np.uint8).reshape(m, 8, n)
    zz = np.ascontiguousarray(planes.transpose(0, 2, 1)).view(np.uint64).reshape(m, n).T
    d = ((zz >> np.uint64(1)) ^ (np.uint64(0) - (zz & np.uint64(1)))).view(np.int64)
    with np.errstate(over="ignore"):
        for _ in range(int(spec["order"])):
            d = np.cumsum(d, axis=0, dtype=np.int64)
    if spec["step"] is None:
        out = np.ascontiguousarray(d).view(np.float64)
    else:
        out = d * np.asarray(spec["step"], dtype=float)
    return out.reshape(shape)
