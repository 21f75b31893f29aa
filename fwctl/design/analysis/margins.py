"""Classical and disk margins, sensitivity peaks of a loop transfer function (discrete or continuous time).

* :func:`classical_margins`: gain, phase and delay margins with their crossover frequencies, found on a
  frequency grid and refined by root finding on the exact frequency response (the same definitions as
  ``control.stability_margins``: the gain margin closest to 0 dB, the phase margin smallest in magnitude; the
  delay margin is the smallest ``(PM mod 360 deg) / w_gc`` over the gain crossovers, 0 for an unstable loop).
* :func:`disk_margin` (one loop): ``control.disk_margins`` with the balanced skew (``sigma = 0``).
* :func:`simultaneous_disk_margin`: the balanced disk margin for independent, simultaneous complex
  gain-phase variations at every loop, ``alpha = 1 / max_w mu(S - I/2)`` with mu the structured singular
  value for a diagonal complex uncertainty. python-control computes mu with slycot's AB13MD, which is not a
  dependency here; this module computes the same D-scaled upper bound ``inf_D sigma_max(D M D^-1)`` itself
  (Perron scaling, then a local minimization over ``log D`` at the worst frequencies), which makes the
  returned ``alpha`` a guaranteed (conservative) margin on the frequency grid.
* :func:`sensitivity_peaks`: ``Ms = max_w sigma_max(S)``, ``Mt = max_w sigma_max(T)`` with ``S = (I + L)^-1``.
* :func:`refine_peak`: a peak found on the grid, refined by a bounded scalar maximization (scipy's
  ``minimize_scalar``, Brent's method on log-frequency) between the grid neighbours of each of the highest grid
  maxima: a 400-point grid over five decades reads a lightly damped peak (zeta = 0.075) ~1 % low, the refined
  peak is exact to the optimizer's tolerance. Ms, Mt and the single-loop disk margins are refined this way.

Gain margins: at every phase crossover (``L`` real and negative, ``L = -a``) the loop goes unstable when its
gain is multiplied by ``1 / a``. Crossovers with ``a < 1`` bound the gain *increase* (the upper gain margin
``20 log10(1 / a) > 0`` dB, the smallest of them), those with ``a > 1`` the gain *reduction* (the lower gain
margin, a negative dB number, the one closest to 0 dB); a conditionally stable loop has both.

Frequencies are in rad/s; a discrete system is evaluated at ``z = exp(j w dt)`` up to the Nyquist frequency.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import asdict, dataclass
from typing import Any

import control
import numpy as np
import scipy.linalg
import scipy.optimize
from numpy.typing import NDArray
from scipy.linalg.lapack import ztrtrs as _trtrs

__all__ = [
    "ClassicalMargins",
    "DiskMargin",
    "frequency_grid",
    "freqresp",
    "classical_margins",
    "disk_margin",
    "disk_from_alpha",
    "mu_upper_bound",
    "simultaneous_disk_margin",
    "sensitivity_peaks",
    "refine_peak",
    "is_stable",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def frequency_grid(dt: float, n: int = 500, w_min: float = 1e-3, w_max: float = 100.0) -> FloatArray:
    """Log-spaced frequencies [rad/s]: up to the Nyquist frequency ``pi / dt`` (inclusive) for dt > 0.

    Parameters
    ----------
    dt : float
        Sample period [s]; 0 for a continuous-time system (then up to ``w_max``).
    n : int
        Number of frequencies.
    w_min, w_max : float
        Lowest frequency and (continuous time) highest frequency [rad/s].
    """
    top = math.pi / dt * (1.0 - 1e-9) if dt else w_max  # python-control warns above the Nyquist frequency
    return np.logspace(math.log10(w_min), math.log10(top), n)


def _z(sys: Any, w: FloatArray) -> ComplexArray:
    dt = sys.dt
    return np.exp(1j * np.asarray(w) * dt) if dt else 1j * np.asarray(w)


class _Response:
    """Frequency-response evaluator of one system, its decomposition of A computed once.

    * Well-conditioned eigenvectors (``cond(V) < 1e8``): the modal form, ``G(z) = sum_k R_k / (z - lam_k) + D``
      with the residues ``R_k = (C v_k) (w_k^T B)`` precomputed (O(n) per frequency and output-input pair).
    * Otherwise (Jordan blocks: the delay buffers' and integrators' repeated poles make every loop with a
      computation delay defective): the complex Schur form ``A = U T U^H``, ``G(z) = (C U) (zI - T)^-1 (U^H B) + D``,
      one back substitution over the whole frequency grid at once (O(n^2) per frequency instead of a dense
      O(n^3) solve); for a few frequencies (the root finding and peak refinements, most of an analysis's
      evaluations) a LAPACK triangular solve on the same Schur form per frequency (``ztrtrs``, O(n^2): a sixth of a
      dense LU solve's time at n = 44), each followed by one step of iterative refinement with the residual of the
      original system, as on the grid.

    Both are exact to rounding; a test compares them with a dense solve per frequency.
    """

    def __init__(self, sys: control.StateSpace) -> None:
        self.dt = sys.dt
        self.A, self.B, self.C, self.D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
        self.modal = False
        n = self.A.shape[0]
        if n:
            lam, V = np.linalg.eig(self.A)
            if np.linalg.cond(V) < 1e8:
                self.modal, self.lam = True, lam
                CV, WB = self.C @ V, np.linalg.solve(V, self.B)
                self.R = (CV[:, :, None] * WB[None, :, :]).transpose(1, 0, 2).reshape(n, -1)  # (n, ny * nu)
            else:
                T, U = scipy.linalg.schur(self.A.astype(complex), output="complex")
                self.T, self.U, self.UB = T, U, U.conj().T @ self.B
                self.negA = -self.A.astype(complex)
                self.tdiag = np.diag(T).copy()
                # the few-frequency path: -T in LAPACK's (column-major) order, the products it needs
                self.negT_f = np.asfortranarray(-T)
                self.UH, self.CU = U.conj().T, self.C @ U
                self.Ac, self.Bc = self.A.astype(complex), self.B.astype(complex)

    def __call__(self, w: FloatArray) -> ComplexArray:
        z = _z(self, np.atleast_1d(np.asarray(w, dtype=float)))
        A, D = self.A, self.D
        ny, nu = D.shape
        if A.shape[0] == 0:
            return np.broadcast_to(D.astype(complex), (len(z),) + D.shape).copy()
        if self.modal:
            return ((1.0 / (z[:, None] - self.lam[None, :])) @ self.R).reshape(len(z), ny, nu) + D[None]
        if len(z) <= 4:  # a few frequencies (root finding, peak refinement): a triangular solve each
            return self._few(z)
        # the whole grid: back substitution on the Schur form, then one step of iterative refinement with the
        # residual of the original system (the Schur form is A's to rounding in norm; near a pole, at low frequency
        # next to the integrators, the refined solution is as accurate as a dense LU solve per frequency). The
        # columns of the (n, nz nu) right-hand sides are (frequency, input) pairs: every product is one GEMM.
        nz = len(z)
        zc = np.repeat(z, nu)  # (nz nu,)
        inv = 1.0 / (zc[None, :] - self.tdiag[:, None])  # (n, nz nu)
        Bt = np.tile(self.B, (1, nz))
        X = self.U @ _back_substitution(self.T, inv, np.tile(self.UB, (1, nz)))
        R = Bt - X * zc[None, :] + A @ X
        X = X + self.U @ _back_substitution(self.T, inv, self.U.conj().T @ R)
        return (self.C @ X).reshape(ny, nz, nu).transpose(1, 0, 2) + D[None]

    def _few(self, z: ComplexArray) -> ComplexArray:
        """The response at a few points ``z`` of the Schur path: per point ``(zI - T) y = U^H B`` by LAPACK's
        triangular solve, then one step of iterative refinement with the residual ``B - (zI - A) U y`` of the
        original system (next to the integrators, where the Schur form alone loses digits, the refined value is a
        dense LU solve's to ~1e-12 relative); a singular ``zI - T`` (z on a pole) is left to the dense solve."""
        n = self.A.shape[0]
        out = np.empty((len(z),) + self.D.shape, dtype=complex)
        for k, zk in enumerate(z):
            Tz = self.negT_f.copy(order="F")
            Tz.T.reshape(-1)[:: n + 1] = zk - self.tdiag  # the diagonal of zI - T (a view: Tz.T is C-contiguous)
            y, info = _trtrs(Tz, self.UB)
            if info != 0:
                Mz = self.negA.copy()
                Mz.flat[:: n + 1] += zk
                out[k] = self.C @ np.linalg.solve(Mz, self.B) + self.D
                continue
            X = self.U @ y
            y += _trtrs(Tz, self.UH @ (self.Bc - zk * X + self.Ac @ X))[0]
            out[k] = self.CU @ y + self.D
        return out


def _back_substitution(T: ComplexArray, inv: ComplexArray, Y: ComplexArray) -> ComplexArray:
    """``(z_k I - T)^-1 y_k`` for an upper-triangular T and every column k of ``Y`` (n, K), given
    ``inv[i, k] = 1 / (z_k - T[i, i])``: the rows from the last one up, each step over every column at once."""
    n = T.shape[0]
    X = np.empty_like(Y, dtype=complex)
    for i in range(n - 1, -1, -1):
        X[i] = (Y[i] + T[i, i + 1 :] @ X[i + 1 :]) * inv[i]
    return X


_RESPONSES: weakref.WeakKeyDictionary[control.StateSpace, _Response] = weakref.WeakKeyDictionary()


def _response(sys: control.StateSpace) -> _Response:
    """The evaluator of ``sys``, made once per system object (the margins, peaks and their refinements of one loop
    all evaluate it; systems are not modified once built)."""
    ev = _RESPONSES.get(sys)
    if ev is None:
        ev = _RESPONSES[sys] = _Response(sys)
    return ev


def freqresp(sys: control.StateSpace, w: FloatArray) -> ComplexArray:
    """Frequency response ``C (zI - A)^-1 B + D`` at each frequency, shape (nw, ny, nu).

    Parameters
    ----------
    sys : control.StateSpace
        Discrete (``z = exp(j w dt)``) or continuous (``s = j w``) system.
    w : ndarray, shape (nw,)
        Frequencies [rad/s].

    Notes
    -----
    Through the eigendecomposition of A when its eigenvectors are well conditioned (O(n) per frequency),
    otherwise by a linear solve per frequency.
    """
    return _response(sys)(w)


def is_stable(sys: control.StateSpace, A: FloatArray | None = None) -> bool:
    """Whether the state matrix (``A`` or the system's) is stable (|z| < 1, or Re(s) < 0)."""
    ev = np.linalg.eigvals(np.asarray(sys.A if A is None else A, dtype=float))
    if ev.size == 0:
        return True
    return bool(np.max(np.abs(ev)) < 1.0) if sys.dt else bool(np.max(ev.real) < 0.0)


@dataclass(frozen=True)
class ClassicalMargins:
    """Gain, phase and delay margins of one loop.

    Attributes
    ----------
    gain_margin_db : float
        Gain margin [dB], the one closest to 0 dB (negative: a lower gain margin); ``inf`` without a phase
        crossover (kept for compatibility: :attr:`gain_margin_upper_db` and :attr:`gain_margin_lower_db` say
        which side).
    phase_margin_deg : float
        Phase margin [deg] smallest in magnitude; ``inf`` without a gain crossover.
    delay_margin_s : float
        Smallest extra loop delay [s] that destabilizes the loop (``inf`` without a gain crossover, 0 if the
        closed loop is already unstable).
    crossover_rad_s : float
        Gain-crossover frequency [rad/s] of the phase margin (NaN if none).
    phase_crossover_rad_s : float
        Phase-crossover frequency [rad/s] of the gain margin (NaN if none).
    gain_crossovers, phase_crossovers : tuple of float
        Every crossover found [rad/s].
    gain_margin_upper_db : float
        How much the loop gain may rise before the closed loop goes unstable [dB], > 0; ``inf`` if never.
    gain_margin_lower_db : float
        How much it may fall (the gain-reduction margin) [dB], < 0; ``-inf`` if never.
    """

    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    crossover_rad_s: float
    phase_crossover_rad_s: float
    gain_crossovers: tuple[float, ...]
    phase_crossovers: tuple[float, ...]
    gain_margin_upper_db: float = math.inf
    gain_margin_lower_db: float = -math.inf


def _siso(L: control.StateSpace) -> control.StateSpace:
    if L.ninputs != 1 or L.noutputs != 1:
        raise ValueError(f"a single loop needs a SISO loop transfer, got {L.noutputs}x{L.ninputs}")
    return L


def classical_margins(L: control.StateSpace, w: FloatArray, closed_loop_stable: bool | None = None,
                      response: ComplexArray | None = None) -> ClassicalMargins:  # fmt: skip
    """Margins of a SISO loop transfer ``L`` (negative feedback: closed loop ``1 / (1 + L)``).

    Parameters
    ----------
    L : control.StateSpace
        SISO loop transfer (discrete or continuous).
    w : ndarray
        Search grid [rad/s], increasing (:func:`frequency_grid`); crossovers are refined between grid points.
    closed_loop_stable : bool, optional
        Nominal closed-loop stability (computed from ``L`` if omitted); an unstable loop has delay margin 0.
    response : ndarray, shape (nw,), optional
        ``L`` at ``w`` if already computed.
    """
    _siso(L)
    w = np.asarray(w, dtype=float)

    ev = _response(L)

    def resp(x: float) -> complex:
        return complex(ev(np.array([x]))[0, 0, 0])

    Lw = ev(w)[:, 0, 0] if response is None else np.asarray(response)
    mag = np.abs(Lw) - 1.0
    gcs = [scipy.optimize.brentq(lambda x: abs(resp(x)) - 1.0, w[i], w[i + 1], xtol=1e-12)
           for i in np.flatnonzero(np.sign(mag[:-1]) * np.sign(mag[1:]) < 0)]  # fmt: skip
    im = Lw.imag
    pcs = []
    for i in np.flatnonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0):
        x = scipy.optimize.brentq(lambda x: resp(x).imag, w[i], w[i + 1], xtol=1e-12)
        if resp(x).real < 0:
            pcs.append(x)
    if L.dt:  # z = -1 (the Nyquist frequency): L is real there, a phase crossover if negative
        w_ny = math.pi / L.dt
        L_ny = resp(w_ny)
        if w[-1] >= w_ny * (1.0 - 1e-6) and L_ny.real < 0 and not any(abs(x - w_ny) < 1e-6 * w_ny for x in pcs):
            pcs.append(w_ny)
    gm_db, w_pc = math.inf, math.nan
    upper, lower = math.inf, -math.inf
    for x in pcs:
        a = abs(resp(x))
        g = -20.0 * math.log10(a) if a > 0 else math.inf
        if abs(g) < abs(gm_db):
            gm_db, w_pc = g, x
        if g > 0:
            upper = min(upper, g)
        elif g < 0:
            lower = max(lower, g)
    pm, w_gc = math.inf, math.nan
    delays = []
    for x in gcs:
        p = (math.degrees(np.angle(resp(x))) % 360.0) - 180.0
        if abs(p) < abs(pm):
            pm, w_gc = p, x
        delays.append(math.radians(p % 360.0) / x)
    stable = closed_loop_stable
    if stable is None:
        stable = is_stable(L, _feedback_A(L))
    dm = (min(delays) if delays else math.inf) if stable else 0.0
    return ClassicalMargins(gain_margin_db=gm_db, phase_margin_deg=pm, delay_margin_s=dm, crossover_rad_s=w_gc,
                            phase_crossover_rad_s=w_pc, gain_crossovers=tuple(gcs), phase_crossovers=tuple(pcs),
                            gain_margin_upper_db=upper, gain_margin_lower_db=lower)


def _feedback_A(L: control.StateSpace) -> FloatArray:
    """State matrix of the negative-feedback closed loop of a square L: ``A - B (I + D)^-1 C``."""
    n = L.ninputs
    return np.asarray(L.A) - np.asarray(L.B) @ np.linalg.solve(np.eye(n) + np.asarray(L.D), np.asarray(L.C))


@dataclass(frozen=True)
class DiskMargin:
    """Balanced disk margin.

    Attributes
    ----------
    alpha : float
        Disk size [-]: the loop tolerates every simultaneous gain-phase factor in the disk of radius alpha
        (balanced: ``(1 + delta/2) / (1 - delta/2)`` with ``|delta| < alpha``).
    gain_db : float
        Disk-based gain margin [dB] (gain may change by this much, up or down, with no phase change).
    phase_deg : float
        Disk-based phase margin [deg].
    """

    alpha: float
    gain_db: float
    phase_deg: float

    def as_dict(self) -> dict[str, float]:
        """``{"alpha", "gain_db", "phase_deg"}``."""
        return asdict(self)


def disk_from_alpha(alpha: float) -> DiskMargin:
    """Gain [dB] and phase [deg] margins of a balanced disk of size ``alpha`` (python-control's formulas).

    Parameters
    ----------
    alpha : float
        Disk size [-], >= 0.
    """
    if alpha >= 2.0:
        return DiskMargin(alpha=float(alpha), gain_db=math.inf, phase_deg=90.0 if alpha == 2.0 else math.inf)
    g_min = (1 - 0.5 * alpha) / (1 + 0.5 * alpha)
    g_max = (1 + 0.5 * alpha) / (1 - 0.5 * alpha)
    gain_db = 20.0 * math.log10(min(1.0 / g_min, g_max))
    c = (1 + g_min * g_max) / (g_min + g_max)
    return DiskMargin(alpha=float(alpha), gain_db=gain_db, phase_deg=math.degrees(math.acos(min(c, 1.0))))


def disk_margin(L: control.StateSpace, w: FloatArray, response: ComplexArray | None = None,
                refine: bool = True) -> DiskMargin:
    """Balanced disk margin of one loop on the grid ``w`` [rad/s], its worst frequency refined.

    Parameters
    ----------
    L : control.StateSpace
        SISO loop transfer.
    w : ndarray
        Frequencies [rad/s].
    response : ndarray, shape (nw,), optional
        ``L`` at ``w`` if already computed.
    refine : bool
        Refine the worst frequency between grid points (:func:`refine_peak`).

    Notes
    -----
    ``alpha = 1 / max_w |S - 1/2|`` with ``S = 1 / (1 + L)``: what ``control.disk_margins(L, w, skew=0)``
    computes for a SISO loop (tests check the two agree), on a response evaluated once.
    """
    _siso(L)
    w = np.asarray(w, dtype=float)
    Lw = freqresp(L, w)[:, 0, 0] if response is None else np.asarray(response)
    v = np.abs(1.0 / (1.0 + Lw) - 0.5)
    peak = float(np.max(v))
    if refine:
        ev = _response(L)
        peak, _ = refine_peak(lambda x: np.abs(1.0 / (1.0 + ev(x)[:, 0, 0]) - 0.5), w, v, batched=ev.modal)
    return disk_from_alpha(float(1.0 / peak))


#: Points per bracket and iteration of :func:`refine_peak` (the bracket shrinks by (REFINE_POINTS - 1) / 2 a step).
REFINE_POINTS = 21
#: Spacing in ``log w`` at which :func:`refine_peak` stops [-].
REFINE_XATOL = 1e-7


def refine_peak(f: Any, w: FloatArray, values: FloatArray | None = None, n_peaks: int = 3, batched: bool = False
                ) -> tuple[float, float]:  # fmt: skip
    """The maximum of ``f`` over the grid's span, refined between grid points around its highest grid maxima.

    Parameters
    ----------
    f : callable
        ``f(w) -> ndarray`` of the same shape as ``w`` [rad/s] (real, e.g. ``|S(jw)|``).
    w : ndarray, shape (nw,)
        Increasing grid [rad/s] (> 0).
    values : ndarray, shape (nw,), optional
        ``f(w)`` if already computed.
    n_peaks : int
        Largest number of local grid maxima refined: the highest ones, within 10 % of the grid's maximum (a
        neighbouring peak may overtake the grid's highest).
    batched : bool
        Refine by a shrinking grid, every bracket in one call of ``f`` per step (for an ``f`` whose cost hardly grows
        with the number of frequencies: a modal evaluator); otherwise a bounded Brent search per bracket.

    Returns
    -------
    peak : float
        ``max f`` found (never below the grid's maximum).
    w_peak : float
        Its frequency [rad/s].

    Notes
    -----
    Each local grid maximum ``i`` is refined in ``log w`` on ``[w[i-1], w[i+1]]`` (a smooth peak lies in that
    bracket), to :data:`REFINE_XATOL` = 1e-7 in ``log w``: a peak of width ``zeta`` in ``log w`` is then exact to
    ~``(1e-7 / zeta)^2`` relative. Either by ``scipy.optimize.minimize_scalar(method="bounded")``, or (``batched``)
    by a shrinking grid: :data:`REFINE_POINTS` points across every bracket, each bracket narrowed to its best
    point's two neighbours, until the spacing is below ``REFINE_XATOL``: five or six calls of ``f`` in all, where
    the scalar search needs a call per point (a test checks the two agree).
    """
    w = np.asarray(w, dtype=float)
    v = np.asarray(f(w) if values is None else values, dtype=float)
    if v.shape != w.shape or w.size == 0:
        raise ValueError(f"values must have the grid's shape {w.shape}, got {v.shape}")
    n = len(w)
    left = np.concatenate([[-np.inf], v[:-1]])
    right = np.concatenate([v[1:], [-np.inf]])
    local = np.flatnonzero((v >= left) & (v >= right))
    best_i = int(np.argmax(v))
    best, w_best = float(v[best_i]), float(w[best_i])
    # a peak the grid reads low is low by a few per cent at most: only maxima within 10 % of the highest can win
    cand = [i for i in local[np.argsort(-v[local])][:n_peaks] if v[i] >= 0.9 * best]
    if not batched:
        for i in cand:
            lo, hi = math.log(w[max(i - 1, 0)]), math.log(w[min(i + 1, n - 1)])
            if hi <= lo:
                continue
            res = scipy.optimize.minimize_scalar(lambda x: -float(f(np.array([math.exp(x)]))[0]), bounds=(lo, hi),
                                                 method="bounded", options={"xatol": REFINE_XATOL})  # fmt: skip
            if -res.fun > best:
                best, w_best = float(-res.fun), math.exp(float(res.x))
        return best, w_best
    lo = np.array([math.log(w[max(i - 1, 0)]) for i in cand])
    hi = np.array([math.log(w[min(i + 1, n - 1)]) for i in cand])
    keep = hi > lo
    lo, hi = lo[keep], hi[keep]
    lo0, hi0 = lo.copy(), hi.copy()
    steps = np.arange(REFINE_POINTS)
    while lo.size:
        h = (hi - lo) / (REFINE_POINTS - 1)
        xs = lo[:, None] + h[:, None] * steps[None, :]  # (brackets, points) in log w
        vals = np.asarray(f(np.exp(xs.ravel())), dtype=float).reshape(xs.shape)
        vals = np.where(np.isnan(vals), -np.inf, vals)
        j = np.argmax(vals, axis=1)
        top = vals[np.arange(len(j)), j]
        k = int(np.argmax(top))
        if top[k] > best:
            best, w_best = float(top[k]), math.exp(float(xs[k, j[k]]))
        if float(np.max(h)) <= REFINE_XATOL:
            break
        x = xs[np.arange(len(j)), j]
        lo, hi = np.maximum(x - h, lo0), np.minimum(x + h, hi0)
    return best, w_best


def _sigma_max(M: ComplexArray) -> FloatArray:
    return np.linalg.svd(M, compute_uv=False)[..., 0]


def _perron_d(M: ComplexArray) -> FloatArray:
    """Safonov's Perron scaling of |M| (batched over the leading axis): d = sqrt(left / right Perron vector)."""
    P = np.abs(M) + 1e-12
    ev, V = np.linalg.eig(P)
    ew, U = np.linalg.eig(np.swapaxes(P, -1, -2))
    k = np.arange(P.shape[0])
    v = np.abs(V[k, :, np.argmax(ev.real, axis=-1)].real)
    u = np.abs(U[k, :, np.argmax(ew.real, axis=-1)].real)
    d = np.sqrt(np.maximum(u, 1e-300) / np.maximum(v, 1e-300))
    return d / d[:, :1]


def _perron_scaled(M: ComplexArray) -> FloatArray:
    """min(sigma_max(M), sigma_max(D M D^-1)) with the Perron scaling D: an upper bound of mu, batched."""
    if M.shape[-1] == 1:
        return np.abs(M[:, 0, 0])
    d = _perron_d(M)
    return np.minimum(_sigma_max(M), _sigma_max(d[:, :, None] * M / d[:, None, :]))


def _refine(M: ComplexArray) -> float:
    """min over diagonal D of sigma_max(D M D^-1) (local minimization over log D, D[0] = 1).

    ``sigma_max(e^X M e^-X)`` is convex in the diagonal X (Sezginer and Overton, 1990), and smooth wherever its
    largest singular value is simple, with the gradient ``sigma (|u_i|^2 - |v_i|^2)`` (u, v the singular vectors):
    L-BFGS with that gradient finds the minimum in a few steps (a test compares it with Nelder-Mead's). Where the
    two largest singular values meet at the minimum (the function is not smooth there), Nelder-Mead from the Perron
    scaling finds it instead.
    """
    n = M.shape[0]
    d = np.ones(n)

    def f(x: FloatArray) -> float:
        d[1:] = np.exp(x)
        return float(np.linalg.svd(M * (d[:, None] / d[None, :]), compute_uv=False)[0])

    def fg(x: FloatArray) -> tuple[float, FloatArray]:
        d[1:] = np.exp(x)
        U, sv, Vh = np.linalg.svd(M * (d[:, None] / d[None, :]))
        return float(sv[0]), sv[0] * (np.abs(U[1:, 0]) ** 2 - np.abs(Vh[0, 1:]) ** 2)

    x0 = np.log(_perron_d(M[None])[0])[1:]
    best = min(f(x0), float(_sigma_max(M)))
    res = scipy.optimize.minimize(fg, x0, jac=True, method="L-BFGS-B", options={"gtol": 1e-12, "ftol": 1e-15})
    d[1:] = np.exp(res.x)
    sv = np.linalg.svd(M * (d[:, None] / d[None, :]), compute_uv=False)
    smooth = np.isfinite(res.fun) and sv[0] - sv[1] > 1e-6 * sv[0] and np.max(np.abs(fg(res.x)[1])) < 1e-7 * sv[0]
    if smooth:
        return min(float(res.fun), best)
    res = scipy.optimize.minimize(f, x0, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-9,
                                                                        "maxiter": 400 * n})  # fmt: skip
    return min(float(res.fun), best)


def mu_upper_bound(M: ComplexArray, refine: int = 12) -> FloatArray:
    """Upper bound of mu for a diagonal complex (scalar-block) uncertainty at each frequency.

    Parameters
    ----------
    M : ndarray, shape (nw, n, n)
        Complex matrices (one per frequency).
    refine : int
        Number of the largest bounds improved by a local minimization over the D scales (the peak's bound
        is what a margin needs).

    Returns
    -------
    ndarray, shape (nw,)
        ``sigma_max(D M D^-1)`` for a D per frequency: always >= mu (and >= the spectral radius of M), exact
        for n = 1.
    """
    M = np.asarray(M, dtype=complex)
    if M.ndim != 3 or M.shape[1] != M.shape[2]:
        raise ValueError(f"M must have shape (nw, n, n), got {M.shape}")
    return _refined_bound(M, _perron_scaled(M), refine)


def _refined_bound(M: ComplexArray, perron: FloatArray, refine: int, exact: NDArray[np.bool_] | None = None
                   ) -> FloatArray:  # fmt: skip
    """:func:`mu_upper_bound` from the Perron-scaled bounds ``perron`` of ``M`` (computed once by the caller).

    ``exact``: where ``perron`` holds the Perron bound; elsewhere it holds an upper bound of it (``sigma_max``, see
    :func:`_lazy_perron`), replaced by the Perron bound whenever it would be chosen: the result is the same.
    """
    ub = np.array(perron, dtype=float)
    if M.shape[1] == 1:
        return ub
    known = np.ones(len(ub), dtype=bool) if exact is None else np.array(exact, dtype=bool)

    def top(excluded: set[int]) -> int | None:
        while True:
            order = [i for i in np.argsort(-ub) if i not in excluded]
            if not order:
                return None
            k = int(order[0])
            if known[k]:
                return k
            ub[k] = min(ub[k], float(_perron_scaled(M[k : k + 1])[0]))
            known[k] = True

    done: set[int] = set()
    for _ in range(min(refine, len(ub))):
        k = top(done)
        if k is None:
            break
        best_refined = max((ub[i] for i in done), default=0.0)
        if done and ub[k] <= best_refined:
            break
        ub[k] = min(ub[k], _refine(M[k]))
        done.add(k)
    top(set())  # the largest value left is a Perron bound (or refined)
    return ub


def _lazy_perron(M: ComplexArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Perron bounds of ``M`` (nw, n, n) where they can matter, ``sigma_max`` (>= them) elsewhere, and where each is.

    Exact at every frequency whose ``sigma_max`` reaches 90 % of the largest Perron bound and at its neighbours:
    what :func:`refine_peak` reads of them (the local maxima within 10 % of the highest) is then what it reads of
    the bounds at every frequency, and :func:`_refined_bound` computes any other it would choose. Two eigenvalue
    problems per frequency are spared where ``sigma_max`` is already below the peak.
    """
    s = _sigma_max(M)
    P, exact = s.copy(), np.zeros(len(s), dtype=bool)
    need = np.zeros(len(s), dtype=bool)
    need[int(np.argmax(s))] = True
    while need.any():
        idx = np.flatnonzero(need)
        P[idx] = _perron_scaled(M[idx])
        exact[idx] = True
        high = s >= 0.9 * float(np.max(P[exact]))
        near = high.copy()
        near[1:] |= high[:-1]
        near[:-1] |= high[1:]
        need = near & ~exact
    return P, exact


def simultaneous_disk_margin(Lw: ComplexArray, L: control.StateSpace | None = None,
                             w: FloatArray | None = None) -> DiskMargin:
    """Balanced disk margin for simultaneous independent variations at every loop of a square MIMO L.

    Parameters
    ----------
    Lw : ndarray, shape (nw, n, n)
        Frequency response of the loop transfer broken at all n points.
    L : control.StateSpace, optional
        That loop transfer: given with ``w``, the worst frequency is refined between grid points (the Perron
        bound maximized by :func:`refine_peak`, then its D scales minimized there).
    w : ndarray, shape (nw,), optional
        The grid of ``Lw`` [rad/s].
    """
    n = Lw.shape[1]
    eye = np.eye(n)[None]
    M = np.linalg.inv(eye + Lw) - 0.5 * eye
    perron, exact = _lazy_perron(M)  # once: the grid's bounds, and the values the peak is refined from
    worst = float(np.max(_refined_bound(M, perron, 12, exact)))
    if L is not None and w is not None:
        ev = _response(L)

        def m_at(x: FloatArray) -> ComplexArray:
            return np.linalg.inv(eye + ev(x)) - 0.5 * eye

        _, w_pk = refine_peak(lambda x: _perron_scaled(m_at(x)), w, perron)
        worst = max(worst, float(mu_upper_bound(m_at(np.array([w_pk])))[0]))
    return disk_from_alpha(float(1.0 / worst))


def sensitivity_peaks(Lw: ComplexArray, L: control.StateSpace | None = None, w: FloatArray | None = None,
                      refine_Mt: bool = True) -> tuple[float, float, FloatArray, FloatArray]:
    """Peaks ``Ms``, ``Mt`` and the singular values of S and T over frequency.

    Parameters
    ----------
    Lw : ndarray, shape (nw, n, n)
        Frequency response of the loop transfer (SISO: n = 1).
    L : control.StateSpace, optional
        The loop transfer whose response ``Lw`` is: given with ``w``, the peaks are refined between grid points
        (:func:`refine_peak`).
    w : ndarray, shape (nw,), optional
        The grid of ``Lw`` [rad/s].
    refine_Mt : bool
        With ``L`` and ``w``: refine ``Mt`` too (default); False refines ``Ms`` alone and reads ``Mt`` on the grid.

    Returns
    -------
    Ms, Mt : float
        ``max_w sigma_max(S)``, ``max_w sigma_max(T)`` [-].
    sigma_S, sigma_T : ndarray, shape (nw, n)
        Singular values of ``S = (I + L)^-1`` and ``T = I - S`` at each frequency (on the grid).
    """
    n = Lw.shape[1]
    eye = np.eye(n)[None]
    if n == 1:  # one loop: the singular values are the magnitudes
        S = 1.0 / (1.0 + Lw)
        sS, sT = np.abs(S[:, 0]), np.abs(1.0 - S[:, 0])
    else:
        S = np.linalg.inv(eye + Lw)
        sS = np.linalg.svd(S, compute_uv=False)
        sT = np.linalg.svd(eye - S, compute_uv=False)
    Ms, Mt = float(sS[:, 0].max()), float(sT[:, 0].max())
    if L is not None and w is not None:
        ev = _response(L)

        def s_max(x: FloatArray) -> FloatArray:
            if n == 1:
                return np.abs(1.0 / (1.0 + ev(x)[:, 0, 0]))
            return _sigma_max(np.linalg.inv(eye + ev(x)))

        def t_max(x: FloatArray) -> FloatArray:
            if n == 1:
                Lx = ev(x)[:, 0, 0]
                return np.abs(Lx / (1.0 + Lx))
            return _sigma_max(eye - np.linalg.inv(eye + ev(x)))

        Ms = refine_peak(s_max, w, sS[:, 0], batched=ev.modal)[0]
        if refine_Mt:
            Mt = refine_peak(t_max, w, sT[:, 0], batched=ev.modal)[0]
    return Ms, Mt, sS, sT
