"""Saved runs: every time series of a :class:`~fwctl.sim.harness.Trajectory` and its metadata, on disk.

Two formats, chosen by the file's suffix:

* ``.npz`` (numpy archive): one array per series (``t``, ``x``, ``y``, ``u``, ``u_cmd``, ``ref``, ``wind``,
  ``yhat``, ``compute_time``, ``nees``, ``est_<name>``, ``u_trim``, ``u_min``, ``u_max``) and ``meta``, a
  JSON string;
* ``.csv``: one flat table, a row per plant step and a column per signal (``t``, ``x_pn`` ... ``x_r``,
  ``y_va`` ... , ``u_delta_e`` ..., ``u_cmd_*``, ``ref_altitude`` ..., ``wind_*``, ``yhat_*``, ``nees``,
  ``est_*``, ``compute_time`` at the controller's sample steps, empty elsewhere), preceded by ``# meta: {json}``.

Units are those of the Trajectory: SI and radians. The metadata holds the aircraft, controller, scenario,
estimator, seed, the start condition, the reference profile, the run's status and the versions of fwctl,
Python, numpy and CasADi. :func:`load_run` reads either format back into a Trajectory.
"""

from __future__ import annotations

import csv
import io
import json
import math
import platform
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.design.protocol import REF_NAMES
from fwctl.model.state import INPUT_NAMES, NOBS, NX, OBS_NAMES, STATE_NAMES, WIND_NAMES
from fwctl.sim.harness import Trajectory
from fwctl.sim.scenario import Reference, Step

__all__ = ["FORMAT", "RunFileError", "save_run", "load_run", "load_run_metadata", "run_metadata", "slug"]

FORMAT = "fwctl-run-1"  #: format tag written into every file's metadata
_SERIES = {"x": STATE_NAMES, "y": OBS_NAMES, "u": INPUT_NAMES, "u_cmd": INPUT_NAMES, "ref": REF_NAMES,
           "wind": WIND_NAMES}  # fmt: skip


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


def save_run(path: str | Path, tr: Trajectory, **meta: Any) -> Path:
    """Write a run to ``path`` (``.npz`` or ``.csv``, by suffix); returns the path.

    Parameters
    ----------
    path : str or Path
        Target file; its folder is created.
    tr : Trajectory
        The run.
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
        arrays: dict[str, NDArray[Any]] = {k: getattr(tr, k) for k in ("t", *_SERIES, "compute_time", "u_trim",
                                                                          "u_min", "u_max")}  # fmt: skip
        if md["y_states_from_x"]:
            arrays["y"] = tr.y[:, NX:]
        if tr.yhat is not None:
            arrays["yhat"] = tr.yhat
        if tr.nees is not None:
            arrays["nees"] = tr.nees
        arrays.update({f"est_{k}": np.asarray(v) for k, v in tr.est_errors.items()})
        with p.open("wb") as fh:
            np.savez_compressed(fh, meta=np.array(json.dumps(md)), **arrays)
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
            md = json.loads(str(z["meta"]))
            arr = {k: np.asarray(z[k]) for k in z.files if k != "meta"}
    elif p.suffix == ".csv":
        md, arr = _read_csv(p)
    else:
        raise RunFileError(f"{p}: a run file is .npz or .csv, got suffix {p.suffix!r}")
    if md.get("format") != FORMAT:
        raise RunFileError(f"{p}: not an fwctl run file (format {md.get('format')!r}, expected {FORMAT!r})")
    missing = [k for k in ("t", *_SERIES) if k not in arr]
    if missing:
        raise RunFileError(f"{p}: missing series {', '.join(missing)}")
    if md.get("y_states_from_x"):
        arr["y"] = np.hstack([arr["x"], arr["y"]])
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
            return dict(json.loads(str(z["meta"])))
    return _read_csv(p)[0]


def _read_csv(p: Path) -> tuple[dict[str, Any], dict[str, NDArray[np.float64]]]:
    text = p.read_text()
    first, _, rest = text.partition("\n")
    if not first.startswith("# meta: "):
        raise RunFileError(f"{p}: not an fwctl run (no '# meta:' first line)")
    md = json.loads(first[len("# meta: "):])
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
