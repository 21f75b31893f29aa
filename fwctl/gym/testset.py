"""The fixed-wing-gym test sets: 100 attitude-reference scenarios of the Skywalker X8 per wind level, plain JSON.

The benchmark's own files (``test_set_wind_<level>_step20-20-3.npy``) are NumPy object arrays, i.e.
pickles, and loading a pickle runs code. They were converted once with :func:`convert_npy` into
``fwctl/data/gym_test_set.json`` (no wind; fixed-wing-gym 877e4ba) and ``fwctl/data/gym_test_set_<level>.json``
for ``light``, ``moderate``, ``severe`` (the scenarios with their steady winds, fixed-wing-gym b00938c; the gust
noise is a formula, :func:`fwctl.gym.turbulence.turbulence_noise`, so it is not stored), every float written
with its shortest round-trip repr, so the values are bit-for-bit those of the ``.npy``. :func:`load_test_set`
reads them. A ``.npy`` is read only when the caller passes ``allow_pickle=True`` (the CLI's ``--allow-pickle``).

A scenario's stored ``Va`` is the airspeed relative to the steady wind (NED, rotated into body axes with the
initial attitude) and is checked against the body velocity. Its ``alpha`` and ``beta`` are checked only in calm
air: in the wind sets they are not PyFly's (they differ by up to 2.8 rad, docs/x8.md section 13.2),
and nothing reads them (the initial air data are recomputed from the body velocity and the wind).

Data from PyFly and fixed-wing-gym, MIT License, Copyright (c) 2019 eivindeb.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.frames import mat_t_vec, rotation_body_to_ned
from fwctl.model.state import NX, X

__all__ = [
    "AttitudeScenario",
    "GymDataError",
    "SHIPPED_LEVELS",
    "STATE_KEYS",
    "TARGET_KEYS",
    "convert_npy",
    "load_test_set",
    "scenarios_from_records",
]

ATTRIBUTION = "Data from PyFly and fixed-wing-gym, MIT License, Copyright (c) 2019 eivindeb."
#: Keys of a scenario's initial state, as fixed-wing-gym names them (SI units, radians, NED, body velocity).
STATE_KEYS = ("roll", "pitch", "yaw", "omega_p", "omega_q", "omega_r", "position_n", "position_e", "position_d",
              "velocity_u", "velocity_v", "velocity_w", "Va", "alpha", "beta", "elevator", "aileron", "throttle",
              "wind_n", "wind_e", "wind_d")  # fmt: skip
#: Keys of a scenario's target: roll [rad], pitch [rad], airspeed [m/s].
TARGET_KEYS = ("roll", "pitch", "Va")
_TO_X = {"position_n": X.PN, "position_e": X.PE, "position_d": X.PD, "velocity_u": X.U, "velocity_v": X.V,
         "velocity_w": X.W, "roll": X.PHI, "pitch": X.THETA, "yaw": X.PSI, "omega_p": X.P, "omega_q": X.Q,
         "omega_r": X.R}  # fmt: skip
_ZERO_KEYS = ("elevator", "aileron", "throttle")
#: The shipped test sets by wind level (files under ``fwctl/data``).
SHIPPED_LEVELS = {"none": "gym_test_set.json", "light": "gym_test_set_light.json",
                  "moderate": "gym_test_set_moderate.json", "severe": "gym_test_set_severe.json"}  # fmt: skip


class GymDataError(ValueError):
    """A test-set file is missing, unreadable, of the wrong kind, or holds an invalid scenario."""


@dataclass(frozen=True)
class AttitudeScenario:
    """One scenario: an arbitrary initial state and constant roll / pitch / airspeed targets.

    Attributes
    ----------
    index : int
        Position in the test set (0-based).
    x0 : ndarray, shape (12,)
        Initial airframe state (X layout); actuators start at 0.
    target : tuple of 3 float
        Initial targets: roll [rad], pitch [rad], airspeed [m/s] (the airspeed target then follows the
        protocol's schedule, :func:`fwctl.gym.protocol.airspeed_target_update`).
    wind : tuple of 3 float
        Steady wind (north, east, down) [m/s], constant over the episode.
    """

    index: int
    x0: NDArray[np.float64]
    target: tuple[float, float, float]
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _finite(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
        raise GymDataError(f"{where}: must be a number, got {v!r}")
    f = float(v)
    if not math.isfinite(f):
        raise GymDataError(f"{where}: must be finite, got {v!r}")
    return f


def scenarios_from_records(records: list[dict[str, Any]], source: str = "<records>") -> list[AttitudeScenario]:
    """Validate fixed-wing-gym scenario records (``{"state": {...}, "target": {...}}``) into scenarios.

    A record's optional ``"index"`` (default: its position) names the scenario, and with it the gust noise
    it flies in a wind level (:func:`fwctl.gym.turbulence.turbulence_noise`), so that a file holding a
    subset of a shipped set keeps each scenario's gusts.

    Raises
    ------
    GymDataError
        On a missing or unknown key, a non-finite value, a redundant air-data value inconsistent with the
        body velocity and the wind (Va; in calm air also alpha and beta), or a non-zero initial actuator
        value (the protocol starts the actuators at 0).
    """
    if not isinstance(records, list) or not records:
        raise GymDataError(f"{source}: expected a non-empty list of scenarios")
    out = []
    for i, rec in enumerate(records):
        where = f"{source}: scenario {i}"
        if not isinstance(rec, dict) or set(rec) - {"index"} != {"state", "target"}:
            raise GymDataError(f"{where}: expected the keys 'state' and 'target'")
        st, tg = rec["state"], rec["target"]
        for name, d, keys in (("state", st, STATE_KEYS), ("target", tg, TARGET_KEYS)):
            if not isinstance(d, dict) or set(d) != set(keys):
                got = sorted(d) if isinstance(d, dict) else d
                raise GymDataError(f"{where}: {name} needs exactly the keys {list(keys)}, got {got}")
        s = {k: _finite(st[k], f"{where}: state.{k}") for k in STATE_KEYS}
        t = tuple(_finite(tg[k], f"{where}: target.{k}") for k in TARGET_KEYS)
        x0 = np.zeros(NX)
        for k, ix in _TO_X.items():
            x0[ix] = s[k]
        wind = (s["wind_n"], s["wind_e"], s["wind_d"])
        R = rotation_body_to_ned(x0[X.PHI], x0[X.THETA], x0[X.PSI])
        wb = mat_t_vec(R, wind)  # NED -> body: R_nb = R_bn^T
        u, v, w = x0[X.U] - wb[0], x0[X.V] - wb[1], x0[X.W] - wb[2]
        Va = math.sqrt(u * u + v * v + w * w)
        if not (Va > 0 and t[2] > 0):
            raise GymDataError(f"{where}: airspeed and airspeed target must be > 0")
        derived = {"Va": Va, "alpha": math.atan2(w, u), "beta": math.asin(v / Va)}
        if any(wind):  # the wind sets' stored alpha and beta are not PyFly's (module docstring)
            del derived["alpha"], derived["beta"]
        for k, val in derived.items():
            if abs(val - s[k]) > 1e-9 * max(1.0, abs(val)):
                raise GymDataError(f"{where}: state.{k} = {s[k]} disagrees with the body velocity ({val})")
        for k in _ZERO_KEYS:
            if s[k] != 0.0:
                raise GymDataError(f"{where}: state.{k} = {s[k]}: the protocol starts with the actuators at 0")
        index = rec.get("index", i)
        if isinstance(index, bool) or not isinstance(index, int) or index < 0:
            raise GymDataError(f"{where}: index must be an integer >= 0, got {index!r}")
        out.append(AttitudeScenario(index=index, x0=x0, target=(t[0], t[1], t[2]), wind=wind))
    if len({sc.index for sc in out}) != len(out):
        raise GymDataError(f"{source}: scenario indices must be unique")
    return out


def _records_from_csv(path: Path) -> list[dict[str, Any]]:
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(row for row in fh if not row.startswith("#")))
    out = []
    for r in rows:
        try:
            out.append({"state": {k: float(r[k]) for k in STATE_KEYS},
                        "target": {k: float(r["target_" + k]) for k in TARGET_KEYS}})  # fmt: skip
        except (KeyError, TypeError, ValueError) as exc:
            raise GymDataError(f"{path}: CSV needs the columns {list(STATE_KEYS)} and target_roll, "
                               f"target_pitch, target_Va with numbers ({exc})") from None  # fmt: skip
    return out


def _records_from_npy(path: Path) -> list[dict[str, Any]]:
    try:
        arr = np.load(path, allow_pickle=True)
    except (OSError, ValueError, EOFError) as exc:
        raise GymDataError(f"{path}: not a readable .npy file ({exc})") from None
    return [dict(state=dict(d["state"]), target=dict(d["target"])) for d in arr.tolist()]


def load_test_set(path: str | Path | None = None, *, level: str = "none", allow_pickle: bool = False
                  ) -> list[AttitudeScenario]:  # fmt: skip
    """Load a test set: a shipped one (default), a JSON or CSV file, or a ``.npy`` with ``allow_pickle``.

    Parameters
    ----------
    path : str or Path, optional
        File to read; ``None`` reads the shipped set of ``level``.
    level : str
        Wind level of the shipped set (:data:`SHIPPED_LEVELS`: ``none``, ``light``, ``moderate``, ``severe``);
        only with ``path=None``.
    allow_pickle : bool
        Accept a ``.npy`` file (a pickle: loading it can run arbitrary code, so only for a trusted file).

    Raises
    ------
    GymDataError
        Missing file, a ``.npy`` without ``allow_pickle``, an unknown extension, or invalid content.
    """
    if path is None:
        if level not in SHIPPED_LEVELS:
            raise GymDataError(f"no shipped test set for level {level!r}; valid: {', '.join(SHIPPED_LEVELS)}")
        name = SHIPPED_LEVELS[level]
        text = (resources.files("fwctl") / "data" / name).read_text(encoding="utf-8")
        return scenarios_from_records(json.loads(text)["scenarios"], name)
    p = Path(path)
    if not p.is_file():
        raise GymDataError(f"{p}: no such test-set file")
    suffix = p.suffix.lower()
    if suffix == ".npy":
        if not allow_pickle:
            raise GymDataError(f"{p}: a .npy test set is a pickle and loading it runs code; convert it to JSON "
                               "or pass allow_pickle (--allow-pickle) if you trust the file")  # fmt: skip
        return scenarios_from_records(_records_from_npy(p), str(p))
    if suffix == ".json":
        try:
            raw = json.loads(p.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise GymDataError(f"{p}: invalid JSON ({exc})") from None
        recs = raw.get("scenarios") if isinstance(raw, dict) else raw
        return scenarios_from_records(recs, str(p))
    if suffix == ".csv":
        return scenarios_from_records(_records_from_csv(p), str(p))
    raise GymDataError(f"{p}: unknown test-set format {suffix!r} (use .json or .csv; .npy with allow_pickle)")


_ABOUT = {
    "none": "The 100 no-turbulence scenarios of the fixed-wing-gym attitude-control benchmark "
            "(test_set_wind_none_step20-20-3.npy, fixed-wing-gym 877e4ba)",
    **{lv: f"The 100 {lv}-turbulence scenarios of the fixed-wing-gym attitude-control benchmark, with their steady "
           f"winds (test_set_wind_{lv}_step20-20-3.npy, fixed-wing-gym b00938c; the gust noise is "
           f"numpy.random.RandomState(S + i).standard_normal((4, 1500)), S = {s}, i the index, not stored)"
       for lv, s in (("light", 1000), ("moderate", 2000), ("severe", 3000))},
}  # fmt: skip


def convert_npy(npy_path: str | Path, out_path: str | Path, level: str = "none") -> int:
    """Convert a fixed-wing-gym ``.npy`` test set (a pickle: trusted files only) to the plain JSON format.

    Parameters
    ----------
    npy_path, out_path : str or Path
        Source ``.npy`` and the JSON to write.
    level : str
        Its wind level (for the description written into the file).

    Returns
    -------
    int
        Number of scenarios written.
    """
    recs = _records_from_npy(Path(npy_path))
    scenarios_from_records(recs, str(npy_path))  # validate before writing
    doc = {
        "about": (_ABOUT[level] + ", converted once from the pickle to plain JSON by "
                  "fwctl.gym.testset.convert_npy; floats are exact. SI units, radians, NED position and wind, "
                  "body-axis velocity (ground-relative); Va is relative to the wind."),
        "license": ATTRIBUTION,
        "scenarios": [{"index": i, "state": {k: float(r["state"][k]) for k in STATE_KEYS},
                       "target": {k: float(r["target"][k]) for k in TARGET_KEYS}} for i, r in enumerate(recs)],
    }  # fmt: skip
    Path(out_path).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return len(recs)
