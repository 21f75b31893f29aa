"""The benchmark's wind levels and PyFly's "Dryden" gust series, as the benchmark actually runs it.

docs/x8.md section 13. Each level (light, moderate, severe) has 100
scenarios with a steady NED wind (7, 15, 23 m/s; shipped with the test sets) and a gust series per scenario:

* the noise: ``numpy.random.RandomState(S + i).standard_normal((4, 1500))`` with S = 1000, 2000, 3000 and i
  the scenario index (:func:`turbulence_noise`; the published noise is lost, so the benchmark's gusts and
  results belong to this noise, not to the published rows);
* PyFly's ``DrydenGustModel`` (MIL-F-8785C low-altitude form, computed in feet) built **with its constructor
  arguments shifted**: PyFly calls ``DrydenGustModel(turbulence_sim_length, dt, b)`` against the signature
  ``(dt, b, h)``, so the model runs with dt = 1500 s, b = 0.01 m, h = 2.1 m (and V_a = 25 m/s). Its filters
  then have poles so fast against the 1501 s sample spacing that the gusts are nearly white and small (a few
  cm/s, <= 0.03 rad/s in roll). :class:`PyFlyDryden` builds the filters from any arguments;
  :meth:`PyFlyDryden.as_pyfly_runs` (the benchmark's, the default of :func:`gust_series`) reproduces the shift,
  :meth:`PyFlyDryden.as_intended` gives the call PyFly meant (dt = 0.01 s, b = 2.1 m, h = 100 m: gusts about 25x
  larger and strongly correlated), for orientation only. This is a model of *the benchmark*; fwctl's own
  Dryden turbulence (:mod:`fwctl.model.wind`) is the standard one and is not used here.

The series is simulated as PyFly does, ``scipy.signal.lti(num, den).output(U, T)`` (``lsim``: zero initial
state, first-order hold, exact discretisation) on ``T = linspace(0, n dt, n)`` with the input
``sqrt(pi / dt) noise``. Rows map to filters as u <- noise[0], v <- noise[1], w <- noise[2], p <- noise[3],
q <- noise[1] (with the w-filter's parameters), r <- noise[2] (with the v-filter's). Sample k is the gust over
plant step k (and in the air data stored at its end); sample 0 is exactly 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy import linalg, signal

__all__ = [
    "LEVELS",
    "NOISE_SEEDS",
    "NOISE_SHAPE",
    "PyFlyDryden",
    "gust_series",
    "turbulence_noise",
]

#: Wind levels of ``fwctl gym --turbulence``.
LEVELS = ("none", "light", "moderate", "severe")
#: S of the noise formula RandomState(S + i) per level.
NOISE_SEEDS = {"light": 1000, "moderate": 2000, "severe": 3000}
#: Shape of one scenario's noise (PyFly's ``turbulence_sim_length`` = the benchmark's 1500-step time-out).
NOISE_SHAPE = (4, 1500)
#: PyFly's unit conversions (exactly its constants).
_FT_PER_M = 3.281
_MS_PER_KNOT = 0.5144
#: W20 [kn] of MIL-F-8785C per intensity.
_W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}


def _check_level(level: str, allow_none: bool = False) -> None:
    valid = LEVELS if allow_none else LEVELS[1:]
    if level not in valid:
        raise ValueError(f"unknown turbulence level {level!r}; valid: {', '.join(valid)}")


def turbulence_noise(level: str, index: int) -> NDArray[np.float64]:
    """The benchmark's gust noise of scenario ``index``: ``RandomState(S + index).standard_normal((4, 1500))``.

    Parameters
    ----------
    level : str
        ``light``, ``moderate`` or ``severe`` (S = 1000, 2000, 3000).
    index : int
        Scenario index, 0-based.
    """
    _check_level(level)
    if isinstance(index, bool) or not isinstance(index, int | np.integer) or index < 0:
        raise ValueError(f"scenario index must be an integer >= 0, got {index!r}")
    return np.random.RandomState(NOISE_SEEDS[level] + int(index)).standard_normal(size=NOISE_SHAPE)


@dataclass(frozen=True)
class PyFlyDryden:
    """PyFly's ``DrydenGustModel(dt, b, h, V_a, intensity)``: six shaping filters (MIL-F-8785C, in feet).

    Attributes
    ----------
    intensity : str
        ``light``, ``moderate`` or ``severe`` (W20 = 15, 30, 45 kn).
    dt : float
        The model's noise sample time [s] (PyFly's benchmark passes 1500, its ``turbulence_sim_length``).
    b : float
        Wingspan [m] (the benchmark passes 0.01, the simulator's dt).
    h : float
        Altitude [m] (the benchmark passes 2.1, the X8's wingspan).
    V_a : float
        Airspeed [m/s] (PyFly's default 25).
    """

    intensity: str
    dt: float
    b: float
    h: float
    V_a: float = 25.0

    def __post_init__(self) -> None:
        _check_level(self.intensity)
        for name in ("dt", "b", "h", "V_a"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"PyFlyDryden.{name} must be a finite number > 0, got {v!r}")

    @classmethod
    def as_pyfly_runs(cls, intensity: str, sim_length: int = 1500, sim_dt: float = 0.01,
                      span: float = 2.1) -> PyFlyDryden:  # fmt: skip
        """The model as PyFly's ``Wind`` builds it (arguments shifted): dt = sim_length, b = sim_dt, h = span."""
        return cls(intensity, dt=float(sim_length), b=float(sim_dt), h=float(span))

    @classmethod
    def as_intended(cls, intensity: str, sim_dt: float = 0.01, span: float = 2.1, altitude: float = 100.0
                    ) -> PyFlyDryden:  # fmt: skip
        """The call PyFly meant: dt = sim_dt [s], b = span [m], h = altitude [m] (not the benchmark)."""
        return cls(intensity, dt=float(sim_dt), b=float(span), h=float(altitude))

    def filters(self) -> dict[str, tuple[list[float], list[float]]]:
        """(numerator, denominator) in descending powers of s of H_u, H_v, H_w [m/s], H_p, H_q, H_r [rad/s]."""
        ft = _FT_PER_M
        h, b, V = self.h * ft, self.b * ft, self.V_a * ft
        W20 = _W20_KNOTS[self.intensity] * _MS_PER_KNOT * ft
        sigma_w = 0.1 * W20
        sigma_u = sigma_w / (0.177 + 0.000823 * h) ** 0.4
        sigma_v = sigma_u
        L_u = h / (0.177 + 0.000823 * h) ** 1.2
        L_v, L_w = L_u, h
        K_u = sigma_u * math.sqrt(2 * L_u / (math.pi * V))
        K_v = sigma_v * math.sqrt(L_v / (math.pi * V))
        K_w = sigma_w * math.sqrt(L_w / (math.pi * V))
        T_u, T_v1, T_v2 = L_u / V, math.sqrt(3.0) * L_v / V, L_v / V
        T_w1, T_w2 = math.sqrt(3.0) * L_w / V, L_w / V
        K_p = sigma_w * math.sqrt(0.8 / V) * (math.pi / (4 * b)) ** (1 / 6) / L_w ** (1 / 3)
        K_q = K_r = 1 / V
        T_p = T_q = 4 * b / (math.pi * V)
        T_r = 3 * b / (math.pi * V)
        c = 1 / ft  # ft/s -> m/s, on the linear filters only (as PyFly)
        return {
            "u": ([c * K_u], [T_u, 1.0]),
            "v": ([c * K_v * T_v1, c * K_v], [T_v2**2, 2 * T_v2, 1.0]),
            "w": ([c * K_w * T_w1, c * K_w], [T_w2**2, 2 * T_w2, 1.0]),
            "p": ([K_p], [T_p, 1.0]),
            "q": ([-K_w * K_q * T_w1, -K_w * K_q, 0.0],
                  [T_q * T_w2**2, T_w2**2 + 2 * T_q * T_w2, T_q + 2 * T_w2, 1.0]),
            "r": ([K_v * K_r * T_v1, K_v * K_r, 0.0],
                  [T_r * T_v2**2, T_v2**2 + 2 * T_r * T_v2, T_r + 2 * T_v2, 1.0]),
        }  # fmt: skip

    def series(self, noise: NDArray[np.float64]) -> NDArray[np.float64]:
        """Gust series of one episode, shape (n, 6): (u_g, v_g, w_g) [m/s] and (p_g, q_g, r_g) [rad/s], body axes.

        Parameters
        ----------
        noise : ndarray, shape (4, n)
            Standard normal numbers (PyFly's ``turbulence_noise``), scaled by sqrt(pi / dt) here.
        """
        n_arr = np.asarray(noise, dtype=float)
        if n_arr.ndim != 2 or n_arr.shape[0] != 4 or n_arr.shape[1] < 2 or not np.all(np.isfinite(n_arr)):
            raise ValueError(f"gust noise must be a finite array of shape (4, n >= 2), got shape {n_arr.shape}")
        n = n_arr.shape[1]
        u = math.sqrt(math.pi / self.dt) * n_arr
        t = np.linspace(0.0, n * self.dt, n)
        step = float(t[1] - t[0])
        rows = {"u": 0, "v": 1, "w": 2, "p": 3, "q": 1, "r": 2}
        out = np.empty((n, 6))
        for j, (name, (num, den)) in enumerate(self.filters().items()):
            out[:, j] = _lsim_foh(_foh(tuple(num), tuple(den), step), u[rows[name]])
        return out


@lru_cache(maxsize=64)
def _foh(num: tuple[float, ...], den: tuple[float, ...], dt: float) -> tuple[NDArray[np.float64], ...]:
    """(Ad, Bd0, Bd1, C, D) of ``scipy.signal.lsim``'s first-order-hold discretisation of num / den at dt.

    The same state space (``tf2ss``) and the same matrix exponential as ``lsim``, computed once per filter and
    sample spacing (the exponential of the benchmark's stiff filters is the slow part of ``lsim``).
    """
    ss = signal.lti(list(num), list(den)).to_ss()
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    ns, ni = A.shape[0], B.shape[1]
    M = np.vstack([np.hstack([A * dt, B * dt, np.zeros((ns, ni))]),
                   np.hstack([np.zeros((ni, ns + ni)), np.identity(ni)]),
                   np.zeros((ni, ns + 2 * ni))])  # fmt: skip
    expMT = linalg.expm(M.T)
    Ad = expMT[:ns, :ns]
    Bd1 = expMT[ns + ni :, :ns]
    Bd0 = expMT[ns : ns + ni, :ns] - Bd1
    return Ad, Bd0, Bd1, C, D


def _lsim_foh(mats: tuple[NDArray[np.float64], ...], u: NDArray[np.float64]) -> NDArray[np.float64]:
    """``lsim`` with interpolation from zero initial state, given :func:`_foh`'s matrices (same arithmetic)."""
    Ad, Bd0, Bd1, C, D = mats
    U = u[:, np.newaxis]
    xout = np.zeros((U.shape[0], Ad.shape[0]))
    if not np.any(Ad):  # exp(A dt) underflowed to 0 (the benchmark's filters): x_i = u_{i-1} Bd0 + u_i Bd1
        xout[1:] = U[:-1] @ Bd0 + U[1:] @ Bd1
    else:
        for i in range(1, U.shape[0]):
            xout[i] = xout[i - 1] @ Ad + U[i - 1] @ Bd0 + U[i] @ Bd1
    return np.squeeze(xout @ C.T) + np.squeeze(U @ D.T)


def gust_series(level: str, index: int, dryden: str = "pyfly", n: int = NOISE_SHAPE[1]) -> NDArray[np.float64]:
    """The gusts of scenario ``index`` of a level, shape (n, 6) (zeros for ``none``).

    Parameters
    ----------
    level : str
        One of :data:`LEVELS`.
    index : int
        Scenario index (the noise seed is S + index).
    dryden : str
        ``"pyfly"``: PyFly's model with its shifted arguments, the benchmark (:meth:`PyFlyDryden.as_pyfly_runs`);
        ``"intended"``: the arguments PyFly meant (:meth:`PyFlyDryden.as_intended`), not the benchmark.
    n : int
        Samples (the first n of the 1500; one per plant step).
    """
    _check_level(level, allow_none=True)
    if dryden not in ("pyfly", "intended"):
        raise ValueError(f"unknown Dryden variant {dryden!r}; valid: pyfly (the benchmark's), intended")
    if not (isinstance(n, int) and 1 <= n <= NOISE_SHAPE[1]):
        raise ValueError(f"need 1 <= n <= {NOISE_SHAPE[1]} gust samples, got {n!r}")
    if level == "none":
        return np.zeros((n, 6))
    model = PyFlyDryden.as_pyfly_runs(level) if dryden == "pyfly" else PyFlyDryden.as_intended(level)
    return model.series(turbulence_noise(level, index))[:n]
