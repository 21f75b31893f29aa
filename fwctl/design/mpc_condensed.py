"""The linear MPC's QP condensed (states eliminated) and solved by DAQP, a dual active-set solver.

:func:`condense` eliminates the predicted states of the sparse QP of :func:`fwctl.design.mpc_qp.build_qp`: its
dynamics rows ``Sx Z + Sw W = b(v)`` (``Sx`` lower block-bidiagonal with ``-I`` on its diagonal, invertible) give
``Z = F W + Zv v + Z0``, so that with ``x = S W + x_c(v)``, ``S = [F; I]``, the QP in ``W = (du_0..du_{N-1},
s_1..s_N)`` alone is::

    min 1/2 W' H W + f(v)' W    s.t.  lo_W <= W <= hi_W  (input bounds, s >= 0),  b_lo(v) <= C W <= b_hi(v)

with ``H = S' P S``, ``f = f0 + Mf v`` and the bounds affine in the data vector ``v = (z0, r, du_prev)``: the same
problem as the sparse one (same optimum), with ``N (nu + ns)`` variables instead of ``(N + 1) nz + N (nu + ns)``.
The general rows ``C`` are the input-rate rows and the two-sided soft-constraint rows.

:class:`DaqpQP` holds a DAQP workspace set up once (``H`` and ``C`` never change): each step updates ``f`` and the
bounds and solves, starting from the previous working set (DAQP's warm start: the active constraints of the last
solution), and reconstructs the predicted states ``Z`` from ``W``. DAQP solves to its primal tolerance (1e-6 by
default) and exact dual feasibility, with no ADMM-like loose convergence: the recorded constrained steps of the
Cessna climbing turn and the Aerosonde (``tests/reference/mpc_qps.npz``) give first moves within 1e-6 of a 1e-10
reference (``tests/test_mpc_qp_backends.py``).

The condensed Hessian is dense, ``(N (nu + ns))^2`` (180 x 180 at the default N = 30): for long horizons the sparse
OSQP path (``MPCSettings(qp_solver="osqp")``) scales better, and the NMPC keeps its sparse QPs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import NDArray

from fwctl.design.mpc_qp import QPData

__all__ = ["CondensedQP", "DaqpQP", "condense"]

FloatArray = NDArray[np.float64]
#: DAQP's infinity (bounds beyond it are treated as absent).
DAQP_INF = 1e30


@dataclass(frozen=True)
class CondensedQP:
    """The condensed QP of :func:`condense`.

    Attributes
    ----------
    H : ndarray, shape (nw, nw)
        Hessian of the condensed variables ``W = (du, s)`` (positive definite: ``R > 0`` and ``weight_l2 > 0``).
    f0 : ndarray, shape (nw,)
    Mf : ndarray, shape (nw, nv)
        Linear cost ``f = f0 + Mf v``.
    w_lo, w_hi : ndarray, shape (nw,)
        Simple bounds on ``W`` (input bounds; slacks ``>= 0``) [deviations from trim].
    C : ndarray, shape (nc, nw)
        General constraint rows (input rates, soft constraints).
    c_lo0, c_hi0 : ndarray, shape (nc,)
    Mc_lo, Mc_hi : ndarray, shape (nc, nv)
        Their bounds ``c_lo = c_lo0 + Mc_lo v`` (and ``c_hi``), ``-inf`` / ``inf`` for a one-sided row.
    F : ndarray, shape (nZ, nw)
    Zv : ndarray, shape (nZ, nv)
    Z0 : ndarray, shape (nZ,)
        State reconstruction ``Z = F W + Zv v + Z0``.
    nu_total : int
        ``N nu``: the first ``nu_total`` entries of ``W`` are the inputs.
    """

    H: FloatArray
    f0: FloatArray
    Mf: FloatArray
    w_lo: FloatArray
    w_hi: FloatArray
    C: FloatArray
    c_lo0: FloatArray
    c_hi0: FloatArray
    Mc_lo: FloatArray
    Mc_hi: FloatArray
    F: FloatArray
    Zv: FloatArray
    Z0: FloatArray
    nu_total: int

    @property
    def nw(self) -> int:
        return self.H.shape[0]


def condense(qp: QPData, nz: int, N: int) -> CondensedQP:
    """Eliminate the predicted states of the sparse MPC QP (see the module docstring).

    Parameters
    ----------
    qp : QPData
        The sparse QP (:func:`fwctl.design.mpc_qp.build_qp`): variables ``(z_0..z_N, du, s)``, rows the
        dynamics (``(N + 1) nz`` equalities), the input bounds (``N nu``), the input rates, the soft rows and
        the slack bounds.
    nz : int
        Augmented state dimension.
    N : int
        Horizon.

    Raises
    ------
    ValueError
        If the QP's rows are not in that order (the dynamics rows must be equalities acting on the states).
    """
    nZ = (N + 1) * nz
    n, m = qp.n, qp.m
    nw = n - nZ
    A = sp.csr_matrix(qp.A)
    Aeq, Ain = A[:nZ], A[nZ:]
    if not (np.array_equal(qp.l0[:nZ], qp.u0[:nZ]) and np.array_equal(qp.Ml[:nZ], qp.Mu[:nZ])):
        raise ValueError("condense: the first (N + 1) nz rows of the QP must be the dynamics equalities")
    Sx = Aeq[:, :nZ].toarray()
    Sw = Aeq[:, nZ:].toarray()
    # Z = Sx^-1 (b - Sw W), b = l0 + Ml v (Sx is block lower-bidiagonal: a triangular solve)
    F = -scipy.linalg.solve_triangular(Sx, Sw, lower=True)
    Zv = scipy.linalg.solve_triangular(Sx, qp.Ml[:nZ], lower=True)
    Z0 = scipy.linalg.solve_triangular(Sx, qp.l0[:nZ], lower=True)
    Pu = sp.csr_matrix(qp.P)
    Pf = (Pu + Pu.T - sp.diags(Pu.diagonal())).toarray()  # OSQP takes the upper triangle
    S = np.vstack([F, np.eye(nw)])
    H = S.T @ Pf @ S
    H = 0.5 * (H + H.T)
    nv = qp.Ml.shape[1]
    Mq_full = np.hstack([np.zeros((n, nv - qp.Mq.shape[1])), qp.Mq])  # q depends on (r, du_prev)
    Pz = Pf[:, :nZ]
    f0 = S.T @ (Pz @ Z0 + qp.q0)
    Mf = S.T @ (Pz @ Zv + Mq_full)
    # inequality rows: A_in x = (Az F + Aw) W + Az (Zv v + Z0)
    Az, Aw = Ain[:, :nZ].toarray(), Ain[:, nZ:].toarray()
    Crow = Az @ F + Aw
    lo0, hi0 = qp.l0[nZ:] - Az @ Z0, qp.u0[nZ:] - Az @ Z0
    Mlo, Mhi = qp.Ml[nZ:] - Az @ Zv, qp.Mu[nZ:] - Az @ Zv
    # rows that bound one variable of W with unit coefficient and constant bounds become simple bounds
    w_lo, w_hi = np.full(nw, -np.inf), np.full(nw, np.inf)
    general = []
    for i in range(Crow.shape[0]):
        nzs = np.flatnonzero(Crow[i])
        simple = len(nzs) == 1 and Crow[i, nzs[0]] == 1.0 and not np.any(Mlo[i]) and not np.any(Mhi[i])
        if simple:
            j = nzs[0]
            w_lo[j] = max(w_lo[j], lo0[i])
            w_hi[j] = min(w_hi[j], hi0[i])
        else:
            general.append(i)
    g = np.array(general, dtype=int)
    del m
    return CondensedQP(H=H, f0=f0, Mf=Mf, w_lo=w_lo, w_hi=w_hi, C=Crow[g], c_lo0=lo0[g], c_hi0=hi0[g],
                       Mc_lo=Mlo[g], Mc_hi=Mhi[g], F=F, Zv=Zv, Z0=Z0, nu_total=int(qp.lo_u.size * N))  # fmt: skip


def _finite(b: FloatArray) -> FloatArray:
    return np.clip(b, -DAQP_INF, DAQP_INF)


@dataclass(frozen=True, slots=True)
class DaqpResult:
    """One DAQP solve: ``W``, the reconstructed states ``Z``, DAQP's exit flag, iterations and solve time [s]."""

    w: FloatArray
    z: FloatArray
    exitflag: int
    iterations: int
    solve_time: float


class DaqpQP:
    """A DAQP workspace for a condensed MPC QP: set up once, then :meth:`solve` per data vector.

    Parameters
    ----------
    cqp : CondensedQP
        The condensed problem.
    settings : dict, optional
        DAQP settings (``primal_tol``, ``dual_tol``, ``iter_limit``...); default DAQP's.

    Raises
    ------
    ImportError
        If the ``daqp`` package is not installed (``pip install daqp``).
    """

    def __init__(self, cqp: CondensedQP, settings: dict[str, Any] | None = None) -> None:
        import daqp

        self.cqp = c = cqp
        nv = c.Mf.shape[1]
        # one matrix product per step: f, then the general rows' lower and upper bounds
        self._M = np.vstack([c.Mf, c.Mc_lo, c.Mc_hi, c.Zv])
        self._b0 = np.concatenate([c.f0, c.c_lo0, c.c_hi0, c.Z0])
        self._Fu = np.ascontiguousarray(c.F[:, : c.nu_total])  # the slacks do not enter the dynamics
        if np.any(c.F[:, c.nu_total :]):
            raise ValueError("DaqpQP: the slacks of the condensed QP enter the predicted states")
        self._d = np.empty(self._M.shape[0])
        nw, nc = c.nw, c.C.shape[0]
        self._nw, self._nc = nw, nc
        self._lo = np.concatenate([_finite(c.w_lo), np.zeros(nc)])
        self._hi = np.concatenate([_finite(c.w_hi), np.zeros(nc)])
        self._f = np.zeros(nw)
        self._zc = np.empty(c.Zv.shape[0])
        self._v0 = np.zeros(nv)
        self._settings = dict(settings or {})
        self._daqp = daqp
        self.reset()

    def _split(self, d: FloatArray) -> None:
        nw, nc = self._nw, self._nc
        self._f[:] = d[:nw]
        self._lo[nw:] = _finite(d[nw : nw + nc])
        self._hi[nw:] = _finite(d[nw + nc : nw + 2 * nc])

    def reset(self) -> None:
        """Forget the working set: a new workspace set up on the data of ``v = 0``, as at construction (a cold
        start at the next solve; a run after a reset repeats the first one)."""
        c = self.cqp
        self._split(self._b0 + self._M @ self._v0)
        self._model = self._daqp.Model()
        self._model.setup(c.H, self._f, c.C, self._hi, self._lo, np.zeros(self._nw + self._nc, dtype=np.int32))
        if self._settings:
            self._model.settings = dict(self._settings)

    def solve(self, v: FloatArray) -> DaqpResult:
        """Solve for the data vector ``v = (z0, r, du_prev)``, warm-started from the last working set."""
        np.matmul(self._M, v, out=self._d)
        self._d += self._b0
        self._split(self._d)
        self._model.update(f=self._f, bupper=self._hi, blower=self._lo)
        w, _, exitflag, info = self._model.solve()
        w = np.asarray(w, dtype=float)
        z = self._Fu @ w[: self.cqp.nu_total]
        z += self._d[self._nw + 2 * self._nc :]
        return DaqpResult(w=w, z=z, exitflag=int(exitflag), iterations=int(info["iterations"]),
                          solve_time=float(info["solve_time"]))  # fmt: skip
