"""Dynamic modes: eigen-analysis of the longitudinal and lateral models, identified from eigenvectors,
with MIL-F-8785C flying-qualities levels.

Identification (not by sort order): eigenvectors are scaled to non-dimensional components
(u/Va, w/Va, q c/(2 Va), theta for the longitudinal model; v/Va, p b/(2 Va), r b/(2 Va), phi for the
lateral one). The altitude and heading states are left out: psi feeds back into nothing (its mode is a
pure integrator), and h feeds back only through the density gradient, whose slow "height mode" is not
one of the five classical modes.
Longitudinal: of the two oscillatory pairs, the short period is the one whose eigenvector carries the most
angle of attack relative to airspeed, |w| / (|u| + |w|); the phugoid the other. Lateral: the dutch roll is
the pair with the most sideslip content; of the real modes, the roll mode has the largest roll-rate share
|p| / (|p| + |r| + |v|) and the spiral the largest share of yaw rate among the rest.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from fwctl.model.linearize import LinearModel
from fwctl.model.params import Aircraft

__all__ = ["Mode", "modes", "flying_quality_level"]

_LN2 = math.log(2.0)


@dataclass(frozen=True, slots=True)
class Mode:
    """One dynamic mode.

    Attributes
    ----------
    name : str
        ``"short_period"``, ``"phugoid"``, ``"roll"``, ``"spiral"`` or ``"dutch_roll"``.
    eigenvalue : complex
        The eigenvalue (upper half-plane member of a pair) [1/s].
    wn : float
        Natural frequency |lambda| [rad/s].
    zeta : float
        Damping ratio -Re(lambda) / |lambda| [-] (1 or -1 for real modes).
    time_constant : float or None
        -1 / lambda [s] for real modes (negative if unstable); None for oscillatory modes.
    period : float or None
        2 pi / Im(lambda) [s] for oscillatory modes; None for real modes.
    t_half : float or None
        Time to half amplitude ln 2 / -Re(lambda) [s] for stable modes; None otherwise.
    t_double : float or None
        Time to double amplitude ln 2 / Re(lambda) [s] for unstable modes; None otherwise.
    level : int
        MIL-F-8785C flying-qualities level met (1 best, 4 = worse than level 3).
    eigenvector : ndarray
        Eigenvector (unit max-norm) in (u, w, q, theta) for longitudinal modes, (v, p, r, phi) for lateral.
    """

    name: str
    eigenvalue: complex
    wn: float
    zeta: float
    time_constant: float | None
    period: float | None
    t_half: float | None
    t_double: float | None
    level: int
    eigenvector: NDArray[np.complex128]

    def as_dict(self) -> dict:
        """JSON-friendly dict (eigenvalue as [re, im], eigenvector dropped)."""
        d = asdict(self)
        d["eigenvalue"] = [self.eigenvalue.real, self.eigenvalue.imag]
        d.pop("eigenvector")
        return d


def _make(name: str, lam: complex, vec: NDArray, level: int) -> Mode:
    wn = abs(lam)
    zeta = -lam.real / wn if wn > 0 else 1.0
    osc = abs(lam.imag) > 1e-9
    return Mode(
        name=name,
        eigenvalue=complex(lam.real, abs(lam.imag)),
        wn=float(wn),
        zeta=float(zeta),
        time_constant=None if osc else float(-1.0 / lam.real),
        period=float(2 * math.pi / abs(lam.imag)) if osc else None,
        t_half=float(_LN2 / -lam.real) if lam.real < 0 else None,
        t_double=float(_LN2 / lam.real) if lam.real > 0 else None,
        level=level,
        eigenvector=vec / np.max(np.abs(vec)),
    )


def _eig(A: NDArray, scale: NDArray) -> list[tuple[complex, NDArray, NDArray]]:
    lam, V = np.linalg.eig(A)
    out = []
    for i in range(len(lam)):
        if lam[i].imag < -1e-9:
            continue  # keep one member of each conjugate pair
        v = V[:, i]
        out.append((complex(lam[i]), v, np.abs(v) * scale / np.max(np.abs(v) * scale)))
    return out


def flying_quality_level(name: str, mode: dict, fq_class: str, category: str) -> int:
    """MIL-F-8785C level (1, 2, 3, or 4 if worse than level 3) of one mode.

    Criteria: short-period damping (3.2.2.1.2), phugoid damping / time to double (3.2.1.2), roll-mode time
    constant (3.3.1.2), spiral time to double (3.3.1.3), dutch-roll zeta, zeta wn and wn (3.3.1.1).
    """
    lam = mode["eigenvalue"]
    zeta, wn = mode["zeta"], mode["wn"]
    if name == "short_period":
        lo, hi = {"A": ((0.35, 1.30), (0.25, 2.0)), "C": ((0.35, 1.30), (0.25, 2.0))}.get(
            category, ((0.30, 2.0), (0.20, 2.0))
        )
        if lo[0] <= zeta <= lo[1]:
            return 1
        if hi[0] <= zeta <= hi[1]:
            return 2
        return 3 if zeta >= 0.15 else 4
    if name == "phugoid":
        if zeta >= 0.04:
            return 1
        if zeta >= 0.0:
            return 2
        return 3 if lam.real > 0 and _LN2 / lam.real >= 55.0 else 4
    if name == "roll":
        tau = -1.0 / lam.real if lam.real < 0 else math.inf
        if category == "B" or fq_class in ("II", "III"):
            limits = (1.4, 3.0, 10.0)
        else:
            limits = (1.0, 1.4, 10.0)
        return next((lvl for lvl, lim in enumerate(limits, start=1) if tau <= lim), 4)
    if name == "spiral":
        if lam.real <= 0:
            return 1
        t2 = _LN2 / lam.real
        limits = (20.0, 8.0, 4.0) if category == "B" else (12.0, 8.0, 4.0)
        return next((lvl for lvl, lim in enumerate(limits, start=1) if t2 >= lim), 4)
    if name == "dutch_roll":
        if category == "A":
            l1 = (0.19, 0.35, 1.0 if fq_class in ("I", "IV") else 0.4)
        elif category == "B":
            l1 = (0.08, 0.15, 0.4)
        else:
            l1 = (0.08, 0.15, 1.0 if fq_class in ("I", "IV") else 0.4)
        zwn = zeta * wn
        if zeta >= l1[0] and zwn >= l1[1] and wn >= l1[2]:
            return 1
        if zeta >= 0.02 and zwn >= 0.05 and wn >= 0.4:
            return 2
        return 3 if zeta >= 0.0 and wn >= 0.4 else 4
    raise ValueError(f"unknown mode {name!r}")


def modes(ac: Aircraft, lin: LinearModel) -> list[Mode]:
    """Identify the five classical modes of a linear model.

    Returns
    -------
    list of Mode
        short period, phugoid, roll, spiral, dutch roll (in that order).

    Raises
    ------
    ValueError
        If the eigenstructure does not show the classical modes (e.g. a real short-period pair).
    """
    tp = lin.trim
    Va = tp.Va
    c, b = ac.geometry.c, ac.geometry.b
    cls, cat = ac.flying_qualities_class, ac.flight_phase_category
    A_lon, _ = lin.lon_matrices
    A_lat, _ = lin.lat_matrices
    # -- longitudinal: (u, w, q, theta, h) -------------------------------------------------------
    lon = _eig(A_lon[:4, :4], np.array([1 / Va, 1 / Va, c / (2 * Va), 1.0]))
    osc = [e for e in lon if abs(e[0].imag) > 1e-9]
    if len(osc) < 2:
        raise ValueError(f"{ac.name}: longitudinal model has {len(osc)} oscillatory pairs, expected 2")
    sp_score = [e[2][1] / (e[2][0] + e[2][1]) for e in osc]
    i_sp = int(np.argmax(sp_score))
    sp = osc[i_sp]
    ph = max((e for j, e in enumerate(osc) if j != i_sp), key=lambda e: e[2][0] / (e[2][0] + e[2][1]))
    # -- lateral: (v, p, r, phi, psi) ------------------------------------------------------------
    lat = _eig(A_lat[:4, :4], np.array([1 / Va, b / (2 * Va), b / (2 * Va), 1.0]))
    osc_l = [e for e in lat if abs(e[0].imag) > 1e-9]
    real_l = [e for e in lat if abs(e[0].imag) <= 1e-9]
    if not osc_l or len(real_l) < 2:
        raise ValueError(f"{ac.name}: lateral model lacks the roll / spiral / dutch-roll structure")
    dr = max(osc_l, key=lambda e: e[2][0] / (e[2][0] + e[2][1] + e[2][2]))
    roll = max(real_l, key=lambda e: e[2][1] / (e[2][0] + e[2][1] + e[2][2]))
    rest = [e for e in real_l if e is not roll]
    spiral = max(rest, key=lambda e: e[2][2] / (e[2][0] + e[2][1] + e[2][2]))
    out = []
    for name, (lam, vec, _) in (
        ("short_period", sp), ("phugoid", ph), ("roll", roll), ("spiral", spiral), ("dutch_roll", dr)
    ):  # fmt: skip
        d = {"eigenvalue": lam, "wn": abs(lam), "zeta": -lam.real / abs(lam) if abs(lam) > 0 else 1.0}
        out.append(_make(name, lam, vec, flying_quality_level(name, d, cls, cat)))
    return out
