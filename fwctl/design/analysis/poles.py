"""Closed-loop poles in continuous time, each labelled with the mode it belongs to.

A discrete closed-loop pole ``z`` of the sampled loop is reported as its exact continuous-time equivalent
``s = ln(z) / dt`` (one member per conjugate pair, ``imag >= 0``). Labels follow the idea of
:mod:`fwctl.model.modes`: eigenvectors in non-dimensional components (u, v, w / Va; p, r b / (2 Va);
q c / (2 Va); angles; altitude / (Va 1 s)); controller states weighted by their effect on the actuator
commands (the norm of their column of the block's output matrix). A pole takes a classical mode's name
(``short_period``, ``phugoid``, ``roll``, ``spiral``, ``dutch_roll``) when its eigenvector's modal assurance
criterion with that open-loop mode's eigenvector is at least 0.5 (one pole per mode, best match first);
the match ignores altitude and heading, as :mod:`fwctl.model.modes` does, and a pole whose controller
components outweigh its body-axis motion (u, w, q, theta, v, p, r, phi) matches none. Any other pole is
named after its dominant component (for an oscillatory pole, heading and altitude excluded: they integrate the
yaw rate and the climb rate of every lateral and longitudinal oscillation): a plant quantity (``altitude``, ``heading``,
``airspeed``, ...) or a controller state as ``block:state`` (e.g. ``outer:int_h``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import control
import numpy as np

__all__ = ["Pole", "labelled_poles"]

_PLANT_LABEL = {"pd": "altitude", "psi": "heading", "u": "airspeed", "w": "angle_of_attack", "theta": "pitch",
                "q": "pitch_rate", "v": "sideslip", "phi": "bank", "p": "roll_rate", "r": "yaw_rate"}  # fmt: skip
_LON = ("u", "w", "q", "theta")
_LAT = ("v", "p", "r", "phi")


@dataclass(frozen=True)
class Pole:
    """One closed-loop pole.

    Attributes
    ----------
    mode : str
        Label (see the module docstring).
    real, imag : float
        Continuous-time equivalent ``s`` [1/s] (``imag >= 0``).
    wn : float
        Natural frequency ``|s|`` [rad/s].
    zeta : float
        Damping ratio ``-Re(s) / |s|`` [-].
    """

    mode: str
    real: float
    imag: float
    wn: float
    zeta: float

    def as_dict(self) -> dict[str, Any]:
        """``{"mode", "real", "imag", "wn", "zeta"}``."""
        return asdict(self)


def _scales(ac: Any, Va: float) -> dict[str, float]:
    c, b = ac.geometry.c, ac.geometry.b
    return {"pd": 1 / Va, "u": 1 / Va, "v": 1 / Va, "w": 1 / Va, "phi": 1.0, "theta": 1.0, "psi": 1.0,
            "p": b / (2 * Va), "q": c / (2 * Va), "r": b / (2 * Va)}  # fmt: skip


def labelled_poles(cl: control.StateSpace, blocks: tuple[control.StateSpace, ...], ac: Any, lin: Any,
                   classical: list[Any] | None = None) -> list[Pole]:
    """Continuous-time equivalents of the closed-loop poles with mode labels.

    Parameters
    ----------
    cl : control.StateSpace
        Closed loop (discrete, states named ``plant_<state>`` and ``<block>_<state>`` by interconnect).
    blocks : tuple of control.StateSpace
        The controller blocks (for the weights of their states).
    ac : Aircraft
        Aircraft (chord and span for the scaling).
    lin : LinearModel
        Linearization (trim airspeed).
    classical : list of fwctl.model.modes.Mode, optional
        Open-loop modes to match; without them every pole is named by its dominant component.

    Returns
    -------
    list of Pole
        Sorted by natural frequency; poles at ``z = 0`` (no continuous equivalent) are left out.
    """
    dt = cl.dt
    A = np.asarray(cl.A, dtype=float)
    lam, V = np.linalg.eig(A)
    labels = list(cl.state_labels)
    Va = float(np.linalg.norm(np.asarray(lin.x0)[3:6]))
    sc = _scales(ac, Va)
    weight = np.ones(len(labels))
    names: list[str] = []
    for k, lab in enumerate(labels):
        if lab.startswith("plant_"):
            st = lab[len("plant_"):]
            # actuator states: a small weight (a mode is theirs only when nothing else moves); delay buffers: none
            weight[k] = 1e-3 if st.startswith("act_") else sc.get(st, 0.0)
            names.append(f"actuator:{st[4:]}" if st.startswith("act_") else st)
            continue
        name = lab
        for b in sorted(blocks, key=lambda b: -len(b.name)):  # interconnect names states <block>_<state>
            st = lab[len(b.name) + 1:]
            if lab.startswith(f"{b.name}_") and st in b.state_labels:
                weight[k] = float(np.linalg.norm(np.asarray(b.C)[:, b.state_labels.index(st)])) or 1e-6
                name = f"{b.name}:{st}"
                break
        names.append(name)
    keep = [i for i in range(len(lam)) if lam[i].imag >= -1e-12 and abs(lam[i]) > 1e-12]
    S = V[:, keep] * weight[:, None]
    cand: list[tuple[float, int, str]] = []
    if classical:
        idx = {n: labels.index(f"plant_{n}") for n in _LON + _LAT}
        body = [idx[n] for n in _LON + _LAT]
        ctrl_rows = [k for k, lab in enumerate(labels) if not lab.startswith("plant_")]
        for mode in classical:
            axis = _LON if mode.name in ("short_period", "phugoid") else _LAT
            e = np.asarray(mode.eigenvector) * np.array([sc[n] for n in axis])
            rows = [idx[n] for n in axis]
            for j in range(S.shape[1]):
                s8 = S[body, j]
                e8 = float(np.vdot(s8, s8).real)
                ec = float(np.vdot(S[ctrl_rows, j], S[ctrl_rows, j]).real)
                if e8 < ec:  # a controller mode: its body-axis motion is not the mode's
                    continue
                mac = abs(np.vdot(e, S[rows, j])) ** 2 / (np.vdot(e, e).real * e8)
                cand.append((float(mac), j, mode.name))
    taken: dict[int, str] = {}
    used: set[str] = set()
    for mac, j, name in sorted(cand, reverse=True):
        if mac >= 0.5 and j not in taken and name not in used:
            taken[j], used = name, used | {name}
    out = []
    for j, i in enumerate(keep):
        z = complex(lam[i])
        s = complex(math.log(abs(z)), math.atan2(z.imag, z.real)) / dt if dt else z
        if j in taken:
            label = taken[j]
        else:  # dominant component; an oscillation is not named after heading or altitude, its integrals
            mag = np.abs(S[:, j])
            if abs(z.imag) > 1e-9:
                mag = np.where([n in ("psi", "pd") for n in names], 0.0, mag)
            k = int(np.argmax(mag))
            label = _PLANT_LABEL.get(names[k], names[k])
        wn = abs(s)
        out.append(Pole(mode=label, real=s.real, imag=abs(s.imag), wn=wn, zeta=-s.real / wn if wn > 0 else 1.0))
    return sorted(out, key=lambda p: (p.wn, p.mode))
