"""Closed-loop poles in continuous time, each labelled with what moves in it; the lightly damped ones.

A discrete closed-loop pole ``z`` of the sampled loop is reported as its exact continuous-time equivalent
``s = ln(z) / dt`` (one member per conjugate pair, ``imag >= 0``).

Labels come from the pole's *participation factors* ``p_k = |v_k w_k| / sum_k |v_k w_k|`` (right and left
eigenvectors, Perez-Arriaga, Verghese and Schweppe 1982): the share of each state, plant and controller, in the
mode, independent of the states' units. In this order:

1. a classical mode name (``short_period``, ``phugoid``, ``roll``, ``spiral``, ``dutch_roll``) when the body-axis
   states (u, w, q, theta, v, p, r, phi) carry at least 30 % of the participation (the rest may be the states of
   the loop that closes the mode, e.g. the PID's roll reference model in its closed-loop roll), the eigenvector's modal
   assurance criterion with that open-loop mode's (non-dimensional components, as :mod:`fwctl.model.modes`) is
   at least 0.5, and the closed-loop natural frequency is within a factor of 2 of the open-loop mode's (a
   closed loop that moves a mode further has made it another mode; one pole per mode, best match first);
2. the name of a single state that carries at least 60 % (``altitude``, ``bank``, ... or a controller state
   as ``block:state``, e.g. ``outer:int_h``);
3. otherwise the quantities that move in it: states are grouped by the quantity they are or that the controller
   loop they belong to closes (plant theta and q: ``pitch``; pd and the altitude loop's integrator and
   prefilter: ``altitude``; psi and the course loop's states: ``course``; the roll loop's states with phi and p:
   ``bank``; ...). One group with at least 70 %: its name; else the two largest, ``<inner>/<outer> cascade``
   (e.g. ``pitch/altitude cascade``: the PID's pitch attitude and altitude loops ringing together).

Labels are made unique by numbering repeats in order of frequency (``outer:int_chi #1``, ``#2``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

__all__ = ["Pole", "labelled_poles", "participation", "DAMPING_MIN"]

_PLANT_LABEL = {"pd": "altitude", "psi": "heading", "u": "airspeed", "w": "angle_of_attack", "theta": "pitch",
                "q": "pitch_rate", "v": "sideslip", "phi": "bank", "p": "roll_rate", "r": "yaw_rate"}  # fmt: skip
_LON = ("u", "w", "q", "theta")
_LAT = ("v", "p", "r", "phi")
#: Plant state -> quantity group of the cascade labels.
_PLANT_GROUP = {"pd": "altitude", "u": "airspeed", "w": "angle_of_attack", "theta": "pitch", "q": "pitch",
                "v": "sideslip", "phi": "bank", "p": "bank", "r": "yaw_rate", "psi": "course"}  # fmt: skip
#: Controller state (without its block) -> quantity its loop closes (PID, LQR, MPC and course-loop states).
_CTRL_GROUP = {"pre_chi": "course", "int_chi": "course", "pre_h": "altitude", "int_h": "altitude",
               "pre_va": "airspeed", "int_va": "airspeed", "int_phi": "bank", "phi_m": "bank", "phi_m_dot": "bank",
               "washout_r": "yaw_rate", "pre_beta": "sideslip", "int_beta": "sideslip", "int_altitude": "altitude",
               "int_course": "course", "int_airspeed": "airspeed", "int_sideslip": "sideslip", "int_bank": "bank",
               "wind_n": "airspeed_filter", "wind_e": "airspeed_filter", "wind_d": "airspeed_filter"}  # fmt: skip

#: Order of the groups in a cascade label: inner loops first.
_ORDER = ("pitch", "bank", "sideslip", "yaw_rate", "angle_of_attack", "airspeed", "altitude", "course")

#: Lowest damping ratio of a closed-loop pole inside the bandwidth [-]: the Level 1 lower bound of the short-period
#: damping in MIL-F-8785C (3.2.2.1.2, Category A and C flight phases: 0.35 <= zeta_sp <= 1.30), applied to every
#: closed-loop mode the loops shape, as is common flight-control practice for an automatic-control mode (it is
#: stricter than the open-loop phugoid's 0.04 and Dutch roll's 0.19 minima of the same specification).
DAMPING_MIN = 0.35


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


def participation(A: NDArray[np.float64]) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.complex128]]:
    """Eigenvalues, participation factors and right eigenvectors of a state matrix.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State matrix.

    Returns
    -------
    lam : ndarray, shape (n,)
        Eigenvalues.
    P : ndarray, shape (n, n)
        ``P[k, j] = |V[k, j] W[j, k]|`` normalized so that each column sums to 1 (``W = V^-1``): the share of
        state k in mode j.
    V : ndarray, shape (n, n)
        Right eigenvectors (columns).
    """
    lam, V = np.linalg.eig(np.asarray(A, dtype=float))
    W = np.linalg.inv(V)
    P = np.abs(V * W.T)
    return lam, P / np.maximum(P.sum(axis=0, keepdims=True), 1e-300), V


def _state_names(cl: control.StateSpace, blocks: tuple[control.StateSpace, ...]) -> tuple[list[str], list[str]]:
    """(label, group) of every closed-loop state: plant states by name, controller states as block:state."""
    names, groups = [], []
    for lab in cl.state_labels:
        if lab.startswith("plant_"):
            st = lab[len("plant_"):]
            if st.startswith("act_"):
                names.append(f"actuator:{st[4:]}")
                groups.append("actuator")
            elif st in _PLANT_GROUP:
                names.append(_PLANT_LABEL[st])
                groups.append(_PLANT_GROUP[st])
            else:  # delay buffers <input>_k-i
                names.append(f"delay:{st}")
                groups.append("delay")
            continue
        name, group = lab, lab
        for b in sorted(blocks, key=lambda b: -len(b.name)):  # interconnect names states <block>_<state>
            st = lab[len(b.name) + 1:]
            if lab.startswith(f"{b.name}_") and st in b.state_labels:
                name = f"{b.name}:{st}"
                group = _CTRL_GROUP.get(st, "input_memory" if st.startswith("prev_") else name)
                break
        names.append(name)
        groups.append(group)
    return names, groups


def _unique(labels: list[str]) -> list[str]:
    count = {lab: labels.count(lab) for lab in labels}
    seen: dict[str, int] = {}
    out = []
    for lab in labels:
        if count[lab] > 1:
            seen[lab] = seen.get(lab, 0) + 1
            out.append(f"{lab} #{seen[lab]}")
        else:
            out.append(lab)
    return out


def labelled_poles(cl: control.StateSpace, blocks: tuple[control.StateSpace, ...], ac: Any, lin: Any,
                   classical: list[Any] | None = None) -> list[Pole]:
    """Continuous-time equivalents of the closed-loop poles with unique mode labels (module docstring).

    Parameters
    ----------
    cl : control.StateSpace
        Closed loop (discrete, states named ``plant_<state>`` and ``<block>_<state>`` by interconnect).
    blocks : tuple of control.StateSpace
        The controller blocks (to name their states).
    ac : Aircraft
        Aircraft (chord and span for the non-dimensional eigenvector of the classical match).
    lin : LinearModel
        Linearization (trim airspeed).
    classical : list of fwctl.model.modes.Mode, optional
        Open-loop modes to match; without them no pole gets a classical name.

    Returns
    -------
    list of Pole
        Sorted by natural frequency; poles at ``z = 0`` (no continuous equivalent) are left out.
    """
    dt = cl.dt
    lam, P, V = participation(cl.A)
    labels = list(cl.state_labels)
    names, groups = _state_names(cl, blocks)
    Va = float(np.linalg.norm(np.asarray(lin.x0)[3:6]))
    sc = _scales(ac, Va)
    keep = [i for i in range(len(lam)) if lam[i].imag >= -1e-12 and abs(lam[i]) > 1e-12]

    def s_of(z: complex) -> complex:
        return complex(math.log(abs(z)), math.atan2(z.imag, z.real)) / dt if dt else z

    s_all = [s_of(complex(lam[i])) for i in keep]
    cand: list[tuple[float, int, str]] = []
    if classical:
        idx = {n: labels.index(f"plant_{n}") for n in _LON + _LAT}
        body = [idx[n] for n in _LON + _LAT]
        for mode in classical:
            axis = _LON if mode.name in ("short_period", "phugoid") else _LAT
            e = np.asarray(mode.eigenvector) * np.array([sc[n] for n in axis])
            rows = [idx[n] for n in axis]
            for j, i in enumerate(keep):
                ratio = abs(s_all[j]) / max(float(mode.wn), 1e-12)
                if P[body, i].sum() < 0.3 or not 0.5 <= ratio <= 2.0:
                    continue
                v = V[rows, i] * np.array([sc[n] for n in axis])
                den = float(np.vdot(e, e).real * np.vdot(v, v).real)
                mac = abs(np.vdot(e, v)) ** 2 / den if den > 0 else 0.0
                cand.append((float(mac), j, mode.name))
    taken: dict[int, str] = {}
    used: set[str] = set()
    for mac, j, name in sorted(cand, reverse=True):
        if mac >= 0.5 and j not in taken and name not in used:
            taken[j], used = name, used | {name}
    out = []
    for j, i in enumerate(keep):
        s = s_all[j]
        p = P[:, i]
        if j in taken:
            label = taken[j]
        elif p.max() >= 0.6:
            label = names[int(np.argmax(p))]
        else:
            share: dict[str, float] = {}
            for g, x in zip(groups, p, strict=True):
                share[g] = share.get(g, 0.0) + float(x)
            top = sorted(share.items(), key=lambda kv: (-kv[1], kv[0]))
            if top[0][1] >= 0.7 or len(top) == 1:
                label = top[0][0]
            else:  # inner loop first
                pair = sorted((top[0][0], top[1][0]), key=lambda g: (_ORDER.index(g) if g in _ORDER else 99, g))
                label = f"{pair[0]}/{pair[1]} cascade"
        wn = abs(s)
        out.append(Pole(mode=label, real=s.real, imag=abs(s.imag), wn=wn, zeta=-s.real / wn if wn > 0 else 1.0))
    out.sort(key=lambda p: (p.wn, p.mode))
    return [dataclasses.replace(p, mode=m) for p, m in zip(out, _unique([p.mode for p in out]), strict=True)]
