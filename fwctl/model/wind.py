"""Steady wind, Dryden turbulence and discrete 1-cosine gusts.

Dryden gusts follow Beard & McLain, *Small Unmanned Aircraft*, sec. 4.4 (MIL-F-8785C transfer
functions, body-frame components driven by white noise)::

    H_u(s) = sigma_u sqrt(2 Va / (pi L_u)) / (s + Va/L_u)
    H_v(s) = sigma_v sqrt(3 Va / (pi L_v)) (s + Va/(sqrt(3) L_v)) / (s + Va/L_v)^2
    H_w(s) = sigma_w sqrt(3 Va / (pi L_w)) (s + Va/(sqrt(3) L_w)) / (s + Va/L_w)^2

so that ``|H_u(j omega)|^2`` is the Dryden spectrum
``Phi_u(omega) = sigma_u^2 (2 L_u / (pi Va)) / (1 + (L_u omega / Va)^2)``.

Noise convention. The Dryden spectra are normalised with ``sigma^2 = integral_0^inf Phi(omega) d omega``
(one-sided, omega in rad/s). In the usual two-sided convention ``var = (1/2 pi) integral Phi d omega``
the filters above therefore need white noise of intensity ``pi`` (``E[n(t) n(t+tau)] = pi delta(tau)``);
with unit intensity the gust variance would be ``sigma^2 / pi``. The filters here use intensity ``pi``
so that the gust standard deviation *is* ``sigma``. Each filter is discretised exactly (a sampled
Gauss-Markov process: ``x[k+1] = Ad x[k] + w[k]``, ``w ~ N(0, Qd)`` with Van Loan's ``Qd``), and the
initial state is drawn from the stationary covariance, so the samples have exactly the continuous
autocorrelation at the sample instants from ``t = 0`` on: no warm-up and no ``dt`` dependence.

Severity presets (Beard & McLain table 4.1 for light and moderate)::

    band    ref. alt.  L_u=L_v  L_w    light (u,v,w)     moderate (u,v,w)   severe (u,v,w)
    low       50 m     200 m    50 m   1.06, 1.06, 0.7   2.12, 2.12, 1.4    3.69, 3.69, 2.31
    medium   600 m     533 m   533 m   1.5 each          3.0 each           5.55 each

Severe is not in Beard & McLain; it comes from MIL-F-8785C:

* low altitude (sec. 3.7.2.3, figs. 10-11): ``sigma_w = 0.1 W20`` with the severe wind at 20 ft
  ``W20 = 45 kt`` (23.15 m/s), so ``sigma_w = 2.315`` m/s, and
  ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h_ft) ** 0.4`` at ``h = 50 m`` (164 ft), 3.69 m/s.
  The milspec scale lengths at 50 m (``L_w = h``, ``L_u = h / (0.177 + 0.000823 h_ft) ** 1.2``,
  202 m) agree with the tabulated 50 m and 200 m, which are kept.
* medium altitude (sec. 3.7.2.1, fig. 7, "severe" = probability of exceedance 1e-5 curve):
  ``sigma`` read at 600 m (1969 ft) by linear interpolation between the chart points
  17.6 ft/s at 1750 ft and 23.0 ft/s at 3750 ft (values as transcribed in JSBSim's ``FGWinds``),
  18.2 ft/s = 5.55 m/s. The chart peaks at 23-24 ft/s (7.0-7.2 m/s) near 4-8 kft.

The band is chosen from the aircraft's altitude: below ``BAND_SWITCH_ALTITUDE`` (300 m) the low
altitude preset, otherwise the medium altitude one (:func:`dryden_params`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from fwctl.model.state import NW, Wind

__all__ = [
    "BAND_SWITCH_ALTITUDE",
    "LEVELS",
    "LOW_ALTITUDE_REF",
    "MEDIUM_ALTITUDE_REF",
    "NO_TURBULENCE",
    "DiscreteGust",
    "DrydenGust",
    "DrydenParams",
    "WindField",
    "dryden_params",
    "one_minus_cosine",
    "wind_series",
]

#: Valid turbulence severity names.
LEVELS: tuple[str, ...] = ("none", "light", "moderate", "severe")
#: Altitude [m] below which the low-altitude presets apply.
BAND_SWITCH_ALTITUDE = 300.0
#: Reference altitudes [m] of the low- and medium-altitude presets (Beard & McLain table 4.1).
LOW_ALTITUDE_REF = 50.0
MEDIUM_ALTITUDE_REF = 600.0

_FT = 0.3048  # [m/ft]
_KT = 1852.0 / 3600.0  # [m/s per knot]
#: White-noise intensity that makes the Dryden filter output variance equal sigma^2 (module notes).
_NOISE_INTENSITY = math.pi


def _mil_low_altitude_severe(h: float) -> tuple[float, float]:
    """MIL-F-8785C low-altitude severe intensities ``(sigma_u = sigma_v, sigma_w)`` [m/s] at ``h`` [m]."""
    h_ft = h / _FT
    sigma_w = 0.1 * 45.0 * _KT  # 0.1 W20, W20 = 45 kt (severe)
    sigma_u = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
    return sigma_u, sigma_w


def _mil_medium_altitude_severe(h: float) -> float:
    """MIL-F-8785C fig. 7 severe (1e-5 exceedance) intensity [m/s] at ``h`` [m], 500-7500 ft."""
    alt_ft = (500.0, 1750.0, 3750.0, 7500.0)
    sigma_ftps = (15.6, 17.6, 23.0, 23.6)
    return float(np.interp(h / _FT, alt_ft, sigma_ftps)) * _FT


@dataclass(frozen=True, slots=True)
class DrydenParams:
    """Dryden turbulence scale lengths and intensities.

    Parameters
    ----------
    L_u, L_v, L_w : float
        Scale lengths [m] of the body-x, body-y and body-z gusts (positive).
    sigma_u, sigma_v, sigma_w : float
        Gust standard deviations [m/s] (non-negative; all zero means no turbulence).
    """

    L_u: float
    L_v: float
    L_w: float
    sigma_u: float
    sigma_v: float
    sigma_w: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"DrydenParams.{f.name} must be a finite number, got {value!r}")
        for name in ("L_u", "L_v", "L_w"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"DrydenParams.{name} must be positive [m], got {getattr(self, name)!r}")
        for name in ("sigma_u", "sigma_v", "sigma_w"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"DrydenParams.{name} must be >= 0 [m/s], got {getattr(self, name)!r}")

    @property
    def is_zero(self) -> bool:
        """True when all three intensities are zero (no turbulence)."""
        return self.sigma_u == 0.0 and self.sigma_v == 0.0 and self.sigma_w == 0.0


def _build_presets() -> dict[tuple[str, str], DrydenParams]:
    sev_uv, sev_w = _mil_low_altitude_severe(LOW_ALTITUDE_REF)
    sev_med = _mil_medium_altitude_severe(MEDIUM_ALTITUDE_REF)
    low = (200.0, 200.0, 50.0)
    med = (533.0, 533.0, 533.0)
    return {
        ("low", "none"): DrydenParams(*low, 0.0, 0.0, 0.0),
        ("low", "light"): DrydenParams(*low, 1.06, 1.06, 0.7),
        ("low", "moderate"): DrydenParams(*low, 2.12, 2.12, 1.4),
        ("low", "severe"): DrydenParams(*low, sev_uv, sev_uv, sev_w),
        ("medium", "none"): DrydenParams(*med, 0.0, 0.0, 0.0),
        ("medium", "light"): DrydenParams(*med, 1.5, 1.5, 1.5),
        ("medium", "moderate"): DrydenParams(*med, 3.0, 3.0, 3.0),
        ("medium", "severe"): DrydenParams(*med, sev_med, sev_med, sev_med),
    }


_PRESETS = _build_presets()


def dryden_params(level: str, altitude: float) -> DrydenParams:
    """Dryden preset for a severity level, with the altitude band chosen from the altitude.

    Parameters
    ----------
    level : str
        One of ``"none"``, ``"light"``, ``"moderate"``, ``"severe"`` (case-insensitive).
    altitude : float
        Aircraft altitude [m]; below ``BAND_SWITCH_ALTITUDE`` (300 m) the low-altitude (50 m)
        preset is used, otherwise the medium-altitude (600 m) one.

    Returns
    -------
    DrydenParams
        Scale lengths and intensities (see the module table).

    Raises
    ------
    ValueError
        Unknown level (the message lists the valid names) or non-finite altitude.
    """
    if not isinstance(level, str) or level.lower() not in LEVELS:
        raise ValueError(f"unknown turbulence level {level!r}; valid levels are {', '.join(LEVELS)}")
    if not math.isfinite(altitude):
        raise ValueError(f"altitude must be finite [m], got {altitude!r}")
    band = "low" if altitude < BAND_SWITCH_ALTITUDE else "medium"
    return _PRESETS[(band, level.lower())]


# --------------------------------------------------------------------------------------------------
# Dryden filters
# --------------------------------------------------------------------------------------------------


def _axis_continuous(
    sigma: float, L: float, Va: float, second_order: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Continuous ``(A, B, C)`` of one Dryden axis in cascade form (module docstring)."""
    a = Va / L
    if not second_order:
        k = sigma * math.sqrt(2.0 * Va / (math.pi * L))
        return np.array([[-a]]), np.array([[1.0]]), np.array([[k]])
    # x1' = -a x1 + n, x2' = -a x2 + x1, y = k (x1 + (b - a) x2) = k (s + b) / (s + a)^2 n.
    b = a / math.sqrt(3.0)
    k = sigma * math.sqrt(3.0 * Va / (math.pi * L))
    return np.array([[-a, 0.0], [1.0, -a]]), np.array([[1.0], [0.0]]), np.array([[k, k * (b - a)]])


def _psd_sqrt(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Lower factor ``L`` with ``L L^T = m`` for a symmetric positive semidefinite ``m``."""
    try:
        return np.asarray(scipy.linalg.cholesky(m, lower=True))
    except np.linalg.LinAlgError:
        w, v = np.linalg.eigh(m)
        return np.asarray(v * np.sqrt(np.clip(w, 0.0, None)))


def _van_loan_qd(a: NDArray[np.float64], bq: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """``Qd = int_0^dt expm(A s) Q expm(A^T s) ds`` for the noise covariance ``Q = bq``."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = bq
    m[n:, n:] = a.T
    e = scipy.linalg.expm(m * dt)
    ad = e[n:, n:].T
    qd = ad @ e[:n, n:]
    return 0.5 * (qd + qd.T)


@dataclass(slots=True)
class _DrydenState:
    """Mutable runtime state of :class:`DrydenGust`: the filter state, shape (5,)."""

    x: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.zeros(5))


class DrydenGust:
    """Exactly discretised Dryden gust generator (body-frame ``ug, vg, wg``).

    Parameters
    ----------
    params : DrydenParams
        Scale lengths and intensities.
    Va : float
        Airspeed [m/s] used in the filters: the trim (nominal) airspeed of the run, held constant
        (the filters are time invariant; gusts do not follow airspeed changes during the run).
    dt : float
        Sample period [s].
    rng : numpy.random.Generator
        Source of all randomness (seeded by the caller). The constructor draws the stationary
        initial state from it.

    Notes
    -----
    Filter state layout, shape (5,): ``[u, v1, v2, w1, w2]``; ``Ad`` is block lower triangular,
    ``x[k+1] = Ad x[k] + Ld z[k]`` with ``z ~ N(0, I_5)`` and ``Ld Ld^T = Qd``; output ``C x``.
    :meth:`sample` and repeated :meth:`step` consume the generator identically and give the same
    series (to rounding).
    """

    def __init__(self, params: DrydenParams, Va: float, dt: float, rng: np.random.Generator) -> None:
        if not isinstance(params, DrydenParams):
            raise TypeError(f"params must be a DrydenParams, got {type(params).__name__}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if not (math.isfinite(Va) and Va > 0.0):
            raise ValueError(f"Va must be positive and finite [m/s], got {Va!r}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be positive and finite [s], got {dt!r}")
        self._params = params
        self._Va = float(Va)
        self._dt = float(dt)
        self._rng = rng

        ad = np.zeros((5, 5))
        qd = np.zeros((5, 5))
        pinf = np.zeros((5, 5))
        c = np.zeros((3, 5))
        axes = (
            (slice(0, 1), params.sigma_u, params.L_u, False),
            (slice(1, 3), params.sigma_v, params.L_v, True),
            (slice(3, 5), params.sigma_w, params.L_w, True),
        )
        for row, (sl, sigma, L, second) in enumerate(axes):
            a, b, cc = _axis_continuous(sigma, L, self._Va, second)
            lam = math.exp(-self._Va / L * self._dt)
            # expm(A dt) in closed form: lam for the first-order axis, lam [[1, 0], [dt, 1]] otherwise.
            ad[sl, sl] = np.array([[lam, 0.0], [self._dt * lam, lam]]) if second else [[lam]]
            bq = _NOISE_INTENSITY * (b @ b.T)
            qd[sl, sl] = _van_loan_qd(a, bq, self._dt)
            pinf[sl, sl] = scipy.linalg.solve_continuous_lyapunov(a, -bq)
            c[row, sl] = cc[0]
        self._Ad = ad
        self._Qd = qd
        self._Pinf = 0.5 * (pinf + pinf.T)
        self._C = c
        self._Ld = np.zeros((5, 5))
        self._Linf = np.zeros((5, 5))
        for sl in (slice(0, 1), slice(1, 3), slice(3, 5)):
            self._Ld[sl, sl] = _psd_sqrt(self._Qd[sl, sl])
            self._Linf[sl, sl] = _psd_sqrt(self._Pinf[sl, sl])
        self._s = _DrydenState()
        self.reset()

    # ----- read-only views ---------------------------------------------------------------------
    @property
    def params(self) -> DrydenParams:
        """Turbulence parameters."""
        return self._params

    @property
    def Va(self) -> float:  # noqa: N802
        """Filter airspeed [m/s]."""
        return self._Va

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return self._dt

    @property
    def Ad(self) -> NDArray[np.float64]:  # noqa: N802
        """Discrete state matrix, shape (5, 5) (a copy)."""
        return self._Ad.copy()

    @property
    def Qd(self) -> NDArray[np.float64]:  # noqa: N802
        """Discrete process-noise covariance, shape (5, 5) (a copy)."""
        return self._Qd.copy()

    @property
    def P_stationary(self) -> NDArray[np.float64]:  # noqa: N802
        """Stationary state covariance, shape (5, 5) (a copy); ``C P C^T = diag(sigma^2)``."""
        return self._Pinf.copy()

    @property
    def C(self) -> NDArray[np.float64]:  # noqa: N802
        """Output matrix, shape (3, 5) (a copy)."""
        return self._C.copy()

    # ----- runtime -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Redraw the filter state from its stationary distribution (consumes 5 normal draws)."""
        self._s.x = self._Linf @ self._rng.standard_normal(5)

    def step(self) -> NDArray[np.float64]:
        """Advance one sample period.

        Returns
        -------
        ndarray, shape (3,)
            Gust ``(ug, vg, wg)`` in body axes [m/s] at the new sample.
        """
        x = self._Ad @ self._s.x + self._Ld @ self._rng.standard_normal(5)
        self._s.x = x
        return self._C @ x + 0.0  # + 0.0 turns -0.0 into 0.0 for zero intensities

    def sample(self, n: int) -> NDArray[np.float64]:
        """Advance ``n`` sample periods at once (same series as ``n`` calls of :meth:`step`).

        Parameters
        ----------
        n : int
            Number of samples (>= 0).

        Returns
        -------
        ndarray, shape (n, 3)
            Gusts ``(ug, vg, wg)`` in body axes [m/s], one row per sample.

        Raises
        ------
        ValueError
            ``n`` negative or not an integer.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        n = int(n)
        if n == 0:
            return np.zeros((0, 3))
        e = self._rng.standard_normal((n, 5)) @ self._Ld.T
        x0 = self._s.x
        ad = self._Ad
        states = np.empty((n, 5))
        for i in (0, 1, 3):  # first state of each axis: AR(1)
            lam = ad[i, i]
            states[:, i] = lfilter([1.0], [1.0, -lam], e[:, i], zi=[lam * x0[i]])[0]
        for i1, i2 in ((1, 2), (3, 4)):  # second state, driven by the first
            lam, mu = ad[i2, i2], ad[i2, i1]
            prev = np.concatenate(([x0[i1]], states[:-1, i1]))
            states[:, i2] = lfilter([1.0], [1.0, -lam], mu * prev + e[:, i2], zi=[lam * x0[i2]])[0]
        self._s.x = states[-1].copy()
        return states @ self._C.T + 0.0


# --------------------------------------------------------------------------------------------------
# Discrete gusts and the wind field
# --------------------------------------------------------------------------------------------------


def one_minus_cosine(t: ArrayLike, start: float, duration: float, amplitude: ArrayLike) -> Any:
    """Discrete 1-cosine gust ``0.5 A (1 - cos(2 pi (t - start) / duration))`` inside the window.

    Parameters
    ----------
    t : float or array_like, shape (n,)
        Time [s].
    start : float
        Gust onset [s].
    duration : float
        Gust length [s] (positive); the peak ``A`` is reached at ``start + duration / 2``.
    amplitude : float or array_like, shape (3,)
        Peak gust ``A`` [m/s] (scalar or vector).

    Returns
    -------
    float or ndarray
        Gust [m/s]; zero for ``t < start`` or ``t > start + duration``. Shape ``t.shape`` for a
        scalar amplitude, ``t.shape + (3,)`` for a vector one.

    Raises
    ------
    ValueError
        Non-positive or non-finite duration, non-finite start, times or amplitude.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"duration must be positive and finite [s], got {duration!r}")
    if not math.isfinite(start):
        raise ValueError(f"start must be finite [s], got {start!r}")
    tt = np.asarray(t, dtype=float)
    amp = np.asarray(amplitude, dtype=float)
    if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(amp))):
        raise ValueError("t and amplitude must be finite")
    tau = (tt - start) / duration
    shape = np.where((tau >= 0.0) & (tau <= 1.0), 0.5 * (1.0 - np.cos(2.0 * math.pi * tau)), 0.0)
    if amp.ndim == 0:
        out = shape * amp
        return float(out) if out.ndim == 0 else out
    return shape[..., None] * amp


_GUST_FRAMES = ("body", "ned")


def _vec3(value: Any, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers [m/s], got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True, slots=True)
class DiscreteGust:
    """One 1-cosine gust (:func:`one_minus_cosine`).

    Parameters
    ----------
    start : float
        Onset time [s].
    duration : float
        Length [s] (positive).
    amplitude : tuple of 3 float
        Peak gust vector [m/s].
    frame : str
        ``"body"`` (added to ``ug, vg, wg``) or ``"ned"`` (added to the steady ``wn, we, wd``).
    """

    start: float
    duration: float
    amplitude: tuple[float, float, float]
    frame: str = "body"

    def __post_init__(self) -> None:
        if not math.isfinite(self.start):
            raise ValueError(f"DiscreteGust.start must be finite [s], got {self.start!r}")
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f"DiscreteGust.duration must be positive [s], got {self.duration!r}")
        object.__setattr__(self, "amplitude", _vec3(self.amplitude, "DiscreteGust.amplitude"))
        if self.frame not in _GUST_FRAMES:
            raise ValueError(f"DiscreteGust.frame must be one of {_GUST_FRAMES}, got {self.frame!r}")


NO_TURBULENCE = _PRESETS[("low", "none")]


@dataclass(frozen=True, slots=True)
class WindField:
    """Wind settings of a run: steady NED wind, Dryden turbulence and discrete gusts.

    Parameters
    ----------
    steady_ned : tuple of 3 float
        Steady wind ``(wn, we, wd)`` [m/s] in NED (the direction the air moves *towards*).
    turbulence : DrydenParams
        Dryden parameters; all-zero intensities (the default) disable turbulence.
    seed : int
        Seed of the ``numpy.random.Generator`` that drives the turbulence (non-negative).
    gusts : tuple of DiscreteGust
        Discrete 1-cosine gusts (empty by default; several are summed).
    """

    steady_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: DrydenParams = NO_TURBULENCE
    seed: int = 0
    gusts: tuple[DiscreteGust, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "steady_ned", _vec3(self.steady_ned, "WindField.steady_ned"))
        if not isinstance(self.turbulence, DrydenParams):
            kind = type(self.turbulence).__name__
            raise ValueError(f"WindField.turbulence must be DrydenParams, got {kind}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"WindField.seed must be a non-negative integer, got {self.seed!r}")
        gusts = tuple(self.gusts)
        if not all(isinstance(g, DiscreteGust) for g in gusts):
            raise ValueError("WindField.gusts must contain DiscreteGust instances")
        object.__setattr__(self, "gusts", gusts)

    @classmethod
    def from_level(
        cls,
        level: str,
        altitude: float,
        *,
        steady_ned: tuple[float, float, float] = (0.0, 0.0, 0.0),
        seed: int = 0,
        gusts: tuple[DiscreteGust, ...] = (),
    ) -> WindField:
        """Wind field with the Dryden preset of ``level`` for the band of ``altitude``.

        Parameters
        ----------
        level : str
            Severity name (see :func:`dryden_params`).
        altitude : float
            Aircraft altitude [m] selecting the preset band.
        steady_ned : tuple of 3 float
            Steady NED wind [m/s].
        seed : int
            Turbulence seed.
        gusts : tuple of DiscreteGust
            Discrete gusts.

        Returns
        -------
        WindField
            The settings.
        """
        return cls(steady_ned, dryden_params(level, altitude), seed, gusts)


def wind_series(field: WindField, t: ArrayLike, Va: float) -> NDArray[np.float64]:
    """Precompute the wind 6-vector for every time sample of a run.

    Parameters
    ----------
    field : WindField
        Wind settings.
    t : array_like, shape (n,)
        Sample times [s], strictly increasing and uniformly spaced when turbulence is active
        (the spacing is the turbulence sample period).
    Va : float
        Airspeed [m/s] of the Dryden filters (the trim airspeed).

    Returns
    -------
    ndarray, shape (n, NW)
        Rows ``(wn, we, wd, ug, vg, wg)`` [m/s] in the layout of :class:`fwctl.model.state.Wind`:
        steady plus NED gusts in the first three columns, Dryden plus body gusts in the last three.
        Zero settings give exact zeros.

    Raises
    ------
    ValueError
        ``t`` not 1-D, not finite, not increasing or (with turbulence) not uniform; bad ``Va``.
    """
    if not isinstance(field, WindField):
        raise ValueError(f"field must be a WindField, got {type(field).__name__}")
    if not (math.isfinite(Va) and Va > 0.0):
        raise ValueError(f"Va must be positive and finite [m/s], got {Va!r}")
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1 or not np.all(np.isfinite(tt)):
        raise ValueError("t must be a 1-D array of finite times [s]")
    n = tt.shape[0]
    steps = np.diff(tt)
    if np.any(steps <= 0.0):
        raise ValueError("t must be strictly increasing")
    out = np.zeros((n, NW))
    ned = slice(Wind.WN, Wind.WD + 1)
    body = slice(Wind.UG, Wind.WG + 1)
    out[:, ned] = field.steady_ned
    if not field.turbulence.is_zero and n > 0:
        dt = float(steps.mean()) if n > 1 else 1.0  # a single sample is a stationary draw for any dt
        if n > 1 and np.max(np.abs(steps - dt)) > 1e-6 * dt:
            raise ValueError("t must be uniformly spaced when turbulence is active")
        gust = DrydenGust(field.turbulence, Va, dt, np.random.default_rng(field.seed))
        out[:, body] = gust.sample(n)
    for g in field.gusts:
        out[:, ned if g.frame == "ned" else body] += one_minus_cosine(tt, g.start, g.duration, g.amplitude)
    return out
