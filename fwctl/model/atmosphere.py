"""International Standard Atmosphere (troposphere and lower stratosphere) and airspeed conversions.

The model follows seed 001, section 3 (eqs 81-96), with the two exponent typos corrected (see
docs/seed-notes.md section 6.2; the model itself: docs/conventions.md section 7):

* troposphere, ``h <= 11 km``: ``T = T0 + k h`` and ``P = P0 (T / T0) ** (-g / (k R))``
  (eq 89 prints the exponent ``-gamma / (gamma - 1)``, which makes pressure *rise* with altitude);
* isothermal layer, ``11 km < h <= 20 km``: ``T = T11`` and ``P = P11 exp(-g (h - 11000) / (R T11))``
  (eq 90 prints ``gamma`` where ``g`` belongs);
* ``rho = P / (R T)`` (eq 91), ``a = sqrt(gamma R T)`` (eq 92), ``M = V_TAS / a`` (eq 93);
* calibrated airspeed from the subsonic impact pressure (eqs 94-96).

With the seed's ``R = 287`` (not 287.053) the sea-level density is 1.2250 kg/m^3 to 3e-4 and
``rho(1524 m) = 1.0557`` kg/m^3 as printed in seed eq 128.

Every function accepts a float, a numpy array, or a CasADi ``SX``/``MX`` expression for the altitude
(and the airspeed), so the same formulas serve numeric simulation and the CasADi-traced dynamics.
The layer switch is written with ``fmin``/``fmax`` (exact in each layer, continuous at 11 km). The
numeric path checks the altitude range; the symbolic path cannot (the value is unknown while
tracing), so a symbolic caller is responsible for staying inside ``[h_min, h_max]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from types import SimpleNamespace
from typing import Any, Protocol, TypeAlias, runtime_checkable

import casadi as ca
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Atmosphere",
    "ConstantDensity",
    "ISA",
    "STANDARD_ATMOSPHERE",
    "Scalar",
    "cas_from_tas",
    "is_symbolic",
    "mach",
    "tas_from_cas",
]

#: A float, a numpy array, or a CasADi symbolic expression.
Scalar: TypeAlias = float | NDArray[np.float64] | ca.SX | ca.MX | ca.DM

_NUMPY = SimpleNamespace(
    exp=np.exp, sqrt=np.sqrt, fmin=np.minimum, fmax=np.maximum, expm1=np.expm1, log1p=np.log1p
)
#: Python floats (a scalar altitude): the same operations without a numpy array per call.
_MATH = SimpleNamespace(exp=math.exp, sqrt=math.sqrt, fmin=min, fmax=max, expm1=math.expm1, log1p=math.log1p)
_CASADI = SimpleNamespace(
    exp=ca.exp, sqrt=ca.sqrt, fmin=ca.fmin, fmax=ca.fmax, expm1=ca.expm1, log1p=ca.log1p
)


def is_symbolic(x: Any) -> bool:
    """Return True if ``x`` is a CasADi matrix type (``SX``, ``MX`` or ``DM``).

    Parameters
    ----------
    x : object
        Value to inspect.

    Returns
    -------
    bool
        True for CasADi types, which take the symbolic (unchecked) code path.
    """
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


def _ops(*args: Any) -> SimpleNamespace:
    """Select the numpy or CasADi elementary functions for the given operands."""
    return _CASADI if any(is_symbolic(a) for a in args) else _NUMPY


def _out(value: NDArray[np.float64], like: Any) -> Any:
    """Return a Python float when the numeric input was a scalar, else the array."""
    return float(value) if np.ndim(like) == 0 else value


def _as_float_array(x: Any, name: str) -> NDArray[np.float64]:
    """Convert a numeric argument to a float array, rejecting non-finite values."""
    arr = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return arr


@runtime_checkable
class Atmosphere(Protocol):
    """Air properties as functions of geometric altitude ``h`` [m] (``h = -pd``).

    Each method accepts a float, a numpy array (elementwise) or a CasADi ``SX``/``MX`` expression.
    """

    @property
    def gamma(self) -> float:
        """Ratio of specific heats [-]."""
        ...

    @property
    def R(self) -> float:  # noqa: N802 - the gas constant keeps its physical symbol
        """Specific gas constant of air [J/(kg K)]."""
        ...

    def density(self, h: Scalar) -> Scalar:
        """Air density rho [kg/m^3] at altitude ``h`` [m]."""
        ...

    def temperature(self, h: Scalar) -> Scalar:
        """Static temperature [K] at altitude ``h`` [m]."""
        ...

    def pressure(self, h: Scalar) -> Scalar:
        """Static pressure [Pa] at altitude ``h`` [m]."""
        ...

    def speed_of_sound(self, h: Scalar) -> Scalar:
        """Speed of sound [m/s] at altitude ``h`` [m]."""
        ...


@dataclass(frozen=True, slots=True)
class ISA:
    """International Standard Atmosphere, 0-20 km, with seed 001's constants (docs/seed-notes.md section 3.3).

    Parameters
    ----------
    T0 : float
        Sea-level temperature [K].
    P0 : float
        Sea-level pressure [Pa].
    R : float
        Specific gas constant [J/(kg K)]; the seed uses 287 (the standard value is 287.053).
    gamma : float
        Ratio of specific heats [-].
    lapse_rate : float
        Tropospheric temperature gradient ``k`` [K/m] (negative: temperature falls with altitude).
    g : float
        Gravitational acceleration [m/s^2].
    h_tropopause : float
        Top of the troposphere [m]; isothermal above.
    h_min, h_max : float
        Valid altitude range [m] of the numeric path; outside it a ``ValueError`` is raised.

    Notes
    -----
    Troposphere ``P = P0 (T/T0) ** (-g / (k R))``; isothermal layer
    ``P = P11 exp(-g (h - h_tropopause) / (R T11))``. The seed's printed exponents
    (``-gamma/(gamma-1)`` and ``-gamma/R``) are typos.
    """

    T0: float = 288.15
    P0: float = 101325.0
    R: float = 287.0
    gamma: float = 1.4
    lapse_rate: float = -0.0065
    g: float = 9.80665
    h_tropopause: float = 11000.0
    h_min: float = -500.0
    h_max: float = 20000.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"ISA.{f.name} must be finite, got {value!r}")
        for name in ("T0", "P0", "R", "g"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"ISA.{name} must be positive, got {getattr(self, name)!r}")
        if self.gamma <= 1.0:
            raise ValueError(f"ISA.gamma must exceed 1, got {self.gamma!r}")
        if self.lapse_rate >= 0.0:
            raise ValueError(f"ISA.lapse_rate must be negative [K/m], got {self.lapse_rate!r}")
        if not self.h_min < self.h_tropopause < self.h_max:
            raise ValueError(
                f"need h_min < h_tropopause < h_max, got {self.h_min}, {self.h_tropopause}, {self.h_max}"
            )
        if self.T0 + self.lapse_rate * self.h_tropopause <= 0.0:
            raise ValueError("temperature at the tropopause must stay positive")

    # ----- derived constants -------------------------------------------------------------------
    @property
    def pressure_exponent(self) -> float:
        """Tropospheric exponent ``-g / (k R)`` [-] (about 5.2559 for the seed's constants)."""
        return -self.g / (self.lapse_rate * self.R)

    @property
    def T11(self) -> float:  # noqa: N802
        """Temperature of the isothermal layer [K] (216.65 K)."""
        return self.T0 + self.lapse_rate * self.h_tropopause

    @property
    def P11(self) -> float:  # noqa: N802
        """Pressure at the tropopause [Pa]."""
        return self.P0 * (self.T11 / self.T0) ** self.pressure_exponent

    @property
    def rho0(self) -> float:
        """Sea-level density [kg/m^3]."""
        return self.P0 / (self.R * self.T0)

    @property
    def a0(self) -> float:
        """Sea-level speed of sound [m/s] (seed eq 94)."""
        return math.sqrt(self.gamma * self.R * self.T0)

    # ----- range check -------------------------------------------------------------------------
    def _check(self, h: Any) -> NDArray[np.float64]:
        arr = _as_float_array(h, "altitude h")
        if np.any(arr < self.h_min) or np.any(arr > self.h_max):
            bad = float(arr[(arr < self.h_min) | (arr > self.h_max)].ravel()[0])
            raise ValueError(
                f"altitude h = {bad:g} m is outside the ISA model range [{self.h_min:g}, {self.h_max:g}] m"
            )
        return arr

    # ----- Atmosphere protocol -----------------------------------------------------------------
    def _temperature(self, h: Any, ops: SimpleNamespace) -> Any:
        return self.T0 + self.lapse_rate * ops.fmin(h, self.h_tropopause)

    def _pressure(self, h: Any, ops: SimpleNamespace) -> Any:
        t_trop = self.T0 + self.lapse_rate * ops.fmin(h, self.h_tropopause)
        p_trop = self.P0 * (t_trop / self.T0) ** self.pressure_exponent
        # Equals 1 in the troposphere and P/P11 above it, so each layer is exact.
        strat = ops.exp(-self.g * ops.fmax(h - self.h_tropopause, 0.0) / (self.R * self.T11))
        return p_trop * strat

    def temperature(self, h: Scalar) -> Scalar:
        """Static temperature.

        Parameters
        ----------
        h : float, ndarray or casadi.SX/MX
            Geometric altitude [m], ``h = -pd``.

        Returns
        -------
        float, ndarray or casadi.SX/MX
            Temperature [K], same shape as ``h``.

        Raises
        ------
        ValueError
            Numeric ``h`` outside ``[h_min, h_max]`` or not finite.
        """
        if is_symbolic(h):
            return self._temperature(h, _CASADI)
        return _out(self._temperature(self._check(h), _NUMPY), h)

    def pressure(self, h: Scalar) -> Scalar:
        """Static pressure.

        Parameters
        ----------
        h : float, ndarray or casadi.SX/MX
            Geometric altitude [m].

        Returns
        -------
        float, ndarray or casadi.SX/MX
            Pressure [Pa], same shape as ``h``.

        Raises
        ------
        ValueError
            Numeric ``h`` outside ``[h_min, h_max]`` or not finite.
        """
        if is_symbolic(h):
            return self._pressure(h, _CASADI)
        return _out(self._pressure(self._check(h), _NUMPY), h)

    def density(self, h: Scalar) -> Scalar:
        """Air density ``rho = P / (R T)`` (seed eq 91).

        Parameters
        ----------
        h : float, ndarray or casadi.SX/MX
            Geometric altitude [m].

        Returns
        -------
        float, ndarray or casadi.SX/MX
            Density [kg/m^3], same shape as ``h``.

        Raises
        ------
        ValueError
            Numeric ``h`` outside ``[h_min, h_max]`` or not finite.
        """
        if isinstance(h, float) and self.h_min <= h <= self.h_max:  # a scalar in range (NaN is not): ~50x quicker
            return float(self._pressure(h, _MATH) / (self.R * self._temperature(h, _MATH)))
        if is_symbolic(h):
            ops, hh = _CASADI, h
        else:
            ops, hh = _NUMPY, self._check(h)
        rho = self._pressure(hh, ops) / (self.R * self._temperature(hh, ops))
        return rho if ops is _CASADI else _out(rho, h)

    def speed_of_sound(self, h: Scalar) -> Scalar:
        """Speed of sound ``a = sqrt(gamma R T)`` (seed eq 92).

        Parameters
        ----------
        h : float, ndarray or casadi.SX/MX
            Geometric altitude [m].

        Returns
        -------
        float, ndarray or casadi.SX/MX
            Speed of sound [m/s], same shape as ``h``.

        Raises
        ------
        ValueError
            Numeric ``h`` outside ``[h_min, h_max]`` or not finite.
        """
        if is_symbolic(h):
            return ca.sqrt(self.gamma * self.R * self._temperature(h, _CASADI))
        return _out(np.sqrt(self.gamma * self.R * self._temperature(self._check(h), _NUMPY)), h)


@dataclass(frozen=True, slots=True)
class ConstantDensity:
    """Atmosphere with the same density at every altitude (the Aerosonde model uses 1.2682 kg/m^3).

    Parameters
    ----------
    rho : float
        Density [kg/m^3], returned for any altitude.
    base : ISA
        Standard atmosphere whose *sea-level* temperature, pressure, gamma and R are returned at every
        altitude. Temperature and pressure are not consistent with ``rho`` through the gas law (for
        ``rho = 1.2682`` they are not); they only serve Mach number and airspeed conversions, for which
        this model gives ``CAS == TAS`` at every altitude.

    Notes
    -----
    The model is altitude independent, but it is only meaningful where the base ISA is: numeric altitudes
    outside ``[base.h_min, base.h_max]`` ([-500, 20000] m) or not finite raise ``ValueError``.
    """

    rho: float
    base: ISA = field(default_factory=ISA)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rho) and self.rho > 0.0):
            raise ValueError(f"ConstantDensity.rho must be positive and finite [kg/m^3], got {self.rho!r}")
        if not isinstance(self.base, ISA):
            raise ValueError(f"ConstantDensity.base must be an ISA, got {type(self.base).__name__}")

    @property
    def gamma(self) -> float:
        """Ratio of specific heats [-] of the base atmosphere."""
        return self.base.gamma

    @property
    def R(self) -> float:  # noqa: N802
        """Specific gas constant [J/(kg K)] of the base atmosphere."""
        return self.base.R

    def _const(self, h: Scalar, value: float) -> Scalar:
        if is_symbolic(h):
            return 0.0 * h + value
        arr = self.base._check(h)
        return _out(np.full(arr.shape, value), h)

    def density(self, h: Scalar) -> Scalar:
        """Constant density.

        Parameters
        ----------
        h : float, ndarray or casadi.SX/MX
            Geometric altitude [m] (ignored except for its shape).

        Returns
        -------
        float, ndarray or casadi.SX/MX
            ``rho`` [kg/m^3], same shape as ``h``.
        """
        return self._const(h, self.rho)

    def temperature(self, h: Scalar) -> Scalar:
        """ISA sea-level temperature at every altitude.

        Parameters
        ----------
        h : float, ndarray or casadi.SX/MX
            Geometric altitude [m] (ignored except for its shape).

        Returns
        -------
        float, ndarray or casadi.SX/MX
            ``base.T0`` [K], same shape as ``h``.
        """
        return self._const(h, self.base.T0)

    def pressure(self, h: Scalar) -> Scalar:
        """ISA sea-level pressure at every altitude.

        Parameters
        ----------
        h : float, ndarray or casadi.SX/MX
            Geometric altitude [m] (ignored except for its shape).

        Returns
        -------
        float, ndarray or casadi.SX/MX
            ``base.P0`` [Pa], same shape as ``h``.
        """
        return self._const(h, self.base.P0)

    def speed_of_sound(self, h: Scalar) -> Scalar:
        """ISA sea-level speed of sound at every altitude.

        Parameters
        ----------
        h : float, ndarray or casadi.SX/MX
            Geometric altitude [m] (ignored except for its shape).

        Returns
        -------
        float, ndarray or casadi.SX/MX
            ``base.a0`` [m/s], same shape as ``h``.
        """
        return self._const(h, self.base.a0)


#: The standard atmosphere with the seed's constants, the default of the airspeed conversions.
STANDARD_ATMOSPHERE = ISA()


def _check_speed(v: Any, name: str) -> NDArray[np.float64]:
    arr = _as_float_array(v, name)
    if np.any(arr < 0.0):
        raise ValueError(f"{name} must be non-negative [m/s], got {v!r}")
    return arr


def mach(tas: Scalar, h: Scalar, atm: Atmosphere = STANDARD_ATMOSPHERE) -> Scalar:
    """Mach number ``M = V_TAS / a(h)`` (seed eq 93).

    Parameters
    ----------
    tas : float, ndarray or casadi.SX/MX
        True airspeed [m/s].
    h : float, ndarray or casadi.SX/MX
        Geometric altitude [m].
    atm : Atmosphere, optional
        Atmosphere model; ``STANDARD_ATMOSPHERE`` (``ISA()``) when omitted.

    Returns
    -------
    float, ndarray or casadi.SX/MX
        Mach number [-], broadcast shape of ``tas`` and ``h``.

    Raises
    ------
    ValueError
        Numeric ``tas`` negative or not finite, or numeric ``h`` out of the atmosphere's range.
    """
    if is_symbolic(tas) or is_symbolic(h):
        return tas / atm.speed_of_sound(h)
    v = _check_speed(tas, "tas")
    m = v / np.asarray(atm.speed_of_sound(h))
    return float(m) if np.ndim(m) == 0 else m


def _sea_level(atm: Atmosphere) -> tuple[float, float]:
    """Return ``(P0, a0)`` of ``atm`` [Pa, m/s]."""
    return float(atm.pressure(0.0)), float(atm.speed_of_sound(0.0))


def cas_from_tas(tas: Scalar, h: Scalar, atm: Atmosphere = STANDARD_ATMOSPHERE) -> Scalar:
    """Calibrated airspeed from true airspeed via the subsonic impact pressure (seed eqs 93-96).

    ``qc = P ((1 + (gamma-1)/2 M^2) ** (gamma/(gamma-1)) - 1)`` and
    ``CAS = sqrt(2 a0^2/(gamma-1) ((qc/P0 + 1) ** ((gamma-1)/gamma) - 1))``.

    Parameters
    ----------
    tas : float, ndarray or casadi.SX/MX
        True airspeed [m/s], subsonic.
    h : float, ndarray or casadi.SX/MX
        Geometric altitude [m].
    atm : Atmosphere, optional
        Atmosphere model; ``STANDARD_ATMOSPHERE`` (``ISA()``) when omitted.

    Returns
    -------
    float, ndarray or casadi.SX/MX
        Calibrated airspeed [m/s]; equals ``tas`` at sea level.

    Raises
    ------
    ValueError
        Numeric ``tas`` negative, non-finite or not subsonic (the isentropic formula needs M < 1),
        or numeric ``h`` out of range.
    """
    g = atm.gamma
    p0, a0 = _sea_level(atm)
    symbolic = is_symbolic(tas) or is_symbolic(h)
    ops = _ops(tas, h)
    if not symbolic:
        tas = _check_speed(tas, "tas")
    m = mach(tas, h, atm)
    if not symbolic and np.any(np.asarray(m) >= 1.0):
        raise ValueError(f"cas_from_tas needs a subsonic airspeed (M < 1), got M = {np.max(m):.3f}")
    p = atm.pressure(h)
    # (1 + x) ** n - 1 written as expm1(n log1p(x)): no cancellation at low speed.
    qc = p * ops.expm1(g / (g - 1.0) * ops.log1p(0.5 * (g - 1.0) * m**2))
    cas = ops.sqrt(2.0 * a0**2 / (g - 1.0) * ops.expm1((g - 1.0) / g * ops.log1p(qc / p0)))
    if symbolic:
        return cas
    cas = np.asarray(cas, dtype=float)
    return float(cas) if cas.ndim == 0 else cas


def tas_from_cas(cas: Scalar, h: Scalar, atm: Atmosphere = STANDARD_ATMOSPHERE) -> Scalar:
    """True airspeed from calibrated airspeed (closed-form inverse of :func:`cas_from_tas`).

    ``qc = P0 ((1 + (gamma-1)/2 (CAS/a0)^2) ** (gamma/(gamma-1)) - 1)``,
    ``M = sqrt(2/(gamma-1) ((qc/P + 1) ** ((gamma-1)/gamma) - 1))`` and ``TAS = M a(h)``.

    Parameters
    ----------
    cas : float, ndarray or casadi.SX/MX
        Calibrated airspeed [m/s].
    h : float, ndarray or casadi.SX/MX
        Geometric altitude [m].
    atm : Atmosphere, optional
        Atmosphere model; ``STANDARD_ATMOSPHERE`` (``ISA()``) when omitted.

    Returns
    -------
    float, ndarray or casadi.SX/MX
        True airspeed [m/s].

    Raises
    ------
    ValueError
        Numeric ``cas`` negative or non-finite, a result that is not subsonic, or numeric ``h`` out
        of range.
    """
    g = atm.gamma
    p0, a0 = _sea_level(atm)
    symbolic = is_symbolic(cas) or is_symbolic(h)
    ops = _ops(cas, h)
    if not symbolic:
        cas = _check_speed(cas, "cas")
    qc = p0 * ops.expm1(g / (g - 1.0) * ops.log1p(0.5 * (g - 1.0) * (cas / a0) ** 2))
    p = atm.pressure(h)
    m = ops.sqrt(2.0 / (g - 1.0) * ops.expm1((g - 1.0) / g * ops.log1p(qc / p)))
    if not symbolic and np.any(np.asarray(m) >= 1.0):
        raise ValueError(f"tas_from_cas result is not subsonic (M = {np.max(m):.3f}); formula invalid")
    tas = m * atm.speed_of_sound(h)
    if symbolic:
        return tas
    tas = np.asarray(tas, dtype=float)
    return float(tas) if tas.ndim == 0 else tas
