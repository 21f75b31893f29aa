"""The NMPC's real-time-iteration QP condensed over the inputs and solved by DAQP (``NMPCSettings.qp_solver="daqp"``).

The RTI's sparse QP (:mod:`fwctl.design.nmpc_qp`, variables ``(z_0..z_N, u_0..u_N-1, s)`` as deviations from the
shifted trajectory) has the stage form::

    min  sum_k (1/2 z_k' Q_k z_k + qz_k' z_k) + 1/2 u' Mu u + qu' u + sum (w1 s + 1/2 w2 s^2)
    s.t. z_0 = gap,  z_k+1 = A_k z_k + B_k u_k + c_k,  u_lo <= u <= u_hi,  r_lo <= D u <= r_hi,
         lo_k - s_k <= S_k z_k <= hi_k + s_k (k = 1..N),  s >= 0

With the dynamics ``z_k = zf_k + Gamma_k u`` (``zf`` the free response from ``gap`` with the offsets ``c_k``,
``Gamma_k+1 = [A_k Gamma_k, B_k]``) it becomes a QP in the ``N nu`` inputs alone::

    min 1/2 u' H u + f' u,  H = Mu + sum_k Gamma_k' Q_k Gamma_k,  f = qu + sum_k Gamma_k' (Q_k zf_k + qz_k)

with the input bounds as simple bounds, the rate rows ``D u`` and the soft rows ``S_k Gamma_k u`` (only those with
a finite bound: the bank rows from ``NMPCSettings.bank_bound_from`` on, the angle-of-attack rows) as general rows.
The soft rows are DAQP soft constraints with the NMPC's slack penalties per row (linear ``w1``, reciprocal
quadratic ``1 / w2``): the exact equivalent of the slacks (a row's two sides are never violated together, so one
slack per row or one per side is the same problem). The matrices (``Gamma``, ``H``, the soft rows) depend on the
preparation's linearization only and are built in the preparation phase (:meth:`CondensedRTI.prepare`), with
DAQP's LDP (the Cholesky factor of ``H``, the rows through its inverse: ~0.45 ms in Python, the largest cost); the
vectors (``zf``, ``f``, the bounds) depend on the measured state and are set in the feedback
(:meth:`CondensedRTI.solve`, ~0.1 ms with the solve).

DAQP (a dual active-set solver) is warm-started from the last working set (the one workspace's constraint states
kept from one sample to the next); after a failed solve the next one starts cold. The solution is returned in the
sparse QP's layout: the states reconstructed, ``z = zf + Gamma u``, the slacks as the soft rows' violations, so that
the RTI takes it over (trajectory, shift) as it takes OSQP's. The DAQP path gives no duals: the RTI's OSQP dual warm
start is not used. Measured on 1284 QPs recorded from the NMPC (``experiments/nmpc_qp_probe``): first moves within
2.6e-5 of a 1e-10 reference, 1 iteration at the median, at most 18 (``tests/test_nmpc_condensed.py`` checks the
first moves on QPs of the running NMPC against Clarabel).

Measured (``fwctl.bench.nmpc.qp_solver_rows``, 20 s of the climbing turn, process CPU time, load 6-7 on the 2-core
machine): the Python NMPC step's median 1.66-1.89 ms with DAQP against 1.70-1.76 ms with OSQP on the Aerosonde
(OSQP needs 3 iterations there), 1.68-2.78 ms against 4.3-6.1 ms on the Cessna (OSQP 48 iterations at the median);
DAQP 1 iteration at the median, at most 9 / 18.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from fwctl.design.mpc_condensed import DAQP_INF
from fwctl.design.nmpc_qp import QPLayout

__all__ = ["DAQP_EXITFLAGS", "CondensedRTI", "stage_maps"]

FloatArray = NDArray[np.float64]
#: DAQP's constraint sense flag of a soft constraint.
_DAQP_SOFT = 8
#: DAQP's exit flags (``> 0`` solved).
DAQP_EXITFLAGS: dict[int, str] = {
    1: "solved",
    2: "solved (soft constraints violated)",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "initial working set overdetermined",
    -7: "time limit",
}


def stage_maps(P: sp.csc_matrix, A: sp.csc_matrix, L: QPLayout) -> dict[str, tuple[NDArray[np.intp], ...]]:
    """Where the stage blocks of the RTI's QP sit in its CSC ``data`` arrays.

    Returns, per block, ``(src, dst)`` (and for ``Q`` a second ``dst`` for the mirrored lower triangle): the
    positions in ``P.data`` / ``A.data`` and the flat indices into ``Q (N+1, nz, nz)``, ``A (N, nz, nz)``,
    ``B (N, nz, nu)`` and ``S (N, ns, nz)`` (the soft rows of nodes 1..N).
    """
    nz, nu, ns = L.nz, L.nu, L.ns

    def triplets(M: sp.csc_matrix) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
        cols = np.repeat(np.arange(M.shape[1]), np.diff(M.indptr))
        return np.asarray(M.indices, dtype=np.intp), cols, np.arange(M.nnz)

    r, c, pos = triplets(P)
    q = (r < L.iu) & (c < L.iu)
    if np.any(r[q] // nz != c[q] // nz):
        raise ValueError("stage_maps: the cost couples states of different nodes")
    k, i, j = r[q] // nz, r[q] % nz, c[q] % nz
    out: dict[str, tuple[NDArray[np.intp], ...]] = {
        "Q": (pos[q], k * nz * nz + i * nz + j, k * nz * nz + j * nz + i)
    }
    r, c, pos = triplets(A)
    dyn = (r >= nz) & (r < L.iin)
    kr, ir = r // nz - 1, r % nz
    a = dyn & (c < L.iu) & (c // nz == kr)
    out["A"] = (pos[a], kr[a] * nz * nz + ir[a] * nz + c[a] % nz)
    b = dyn & (c >= L.iu) & (c < L.is_)
    kb = (c - L.iu) // nu
    if np.any(kb[b] != kr[b]):
        raise ValueError("stage_maps: an input acts on another stage's dynamics")
    out["B"] = (pos[b], kr[b] * nz * nu + ir[b] * nu + (c[b] - L.iu) % nu)
    s = (r >= L.ish) & (r < L.isl) & (c < L.iu)
    ks, js = (r - L.ish) // ns, (r - L.ish) % ns
    if np.any(c[s] // nz != ks[s] + 1):
        raise ValueError("stage_maps: a soft row of node k acts on another node's state")
    out["S"] = (pos[s], ks[s] * ns * nz + js[s] * nz + c[s] % nz)
    return out


class CondensedRTI:
    """The condensed QP of one :class:`~fwctl.design.nmpc.RTISolver` and its DAQP workspace.

    Parameters
    ----------
    L : QPLayout
        The sparse QP's layout.
    P, A : scipy.sparse.csc_matrix
        The sparse QP's matrices (their patterns; the values come with every :meth:`prepare`).
    Mu : ndarray, shape (N nu, N nu)
        The constant input block of the cost.
    soft_rows : ndarray of bool, shape (N ns,)
        The soft rows that have a finite bound on either side (fixed by the design).
    weight_l1, weight_l2 : float
        The slacks' linear and quadratic penalties.
    settings : dict, optional
        DAQP settings (``iter_limit``, ``primal_tol``...), default DAQP's.
    warm : casadi.Function
        The compiled free response of :func:`~fwctl.design.nmpc_problem.warm_function` (the RTI's own, for its
        OSQP warm start: one expression of the recursion for both paths).
    ja : ndarray
        The buffer the preparation writes the dynamics Jacobians' nonzeros to (``warm``'s first argument).

    Attributes
    ----------
    settings : dict
        The DAQP settings applied to the workspace at its next setup (:meth:`reset`).
    """

    def __init__(self, L: QPLayout, P: sp.csc_matrix, A: sp.csc_matrix, Mu: FloatArray, soft_rows: NDArray[np.bool_],
                 weight_l1: float, weight_l2: float, *, warm: Any, ja: FloatArray,
                 settings: dict[str, Any] | None = None) -> None:
        import daqp

        if not weight_l2 > 0.0:
            raise ValueError(f"the DAQP path needs a positive quadratic slack penalty, got {weight_l2}")
        self._daqp = daqp
        self.lay = L
        N, nz, nu, ns = L.N, L.nz, L.nu, L.ns
        n = N * nu
        self._maps = stage_maps(P, A, L)
        self._Mu = np.asarray(Mu, dtype=float)
        self._soft = np.flatnonzero(soft_rows)
        nsoft = self._soft.size
        self._w1, self._w2 = float(weight_l1), float(weight_l2)
        self.settings: dict[str, Any] = dict(settings or {})
        # stage blocks (dense) and the condensed matrices
        self._Q = np.zeros((N + 1, nz, nz))
        self._A = np.zeros((N, nz, nz))
        self._B = np.zeros((N, nz, nu))
        self._S = np.zeros((N, ns, nz))
        self._G = np.zeros((N + 1, nz, n))  # Gamma_k, k = 0..N (Gamma_0 = 0)
        self._QG = np.zeros((N + 1, nz, n))
        self._H = np.zeros((n, n))
        # general rows: the rates (u_k - u_k-1; the first from the input now, in its bounds), then the soft rows
        D = np.eye(n) - np.eye(n, k=-nu)
        self._C = np.vstack([D, np.zeros((nsoft, n))])
        self._m = 2 * n + nsoft
        self._lo, self._hi = np.zeros(self._m), np.zeros(self._m)
        self._sense = np.zeros(self._m, dtype=np.int32)
        self._sense[2 * n:] = _DAQP_SOFT
        self._zf = np.zeros((N + 1, nz))
        # (ja, c, gap) -> zf through the function's buffer interface
        self._c, self._gap = np.zeros(N * nz), np.zeros(nz)
        self._wbuf, self._weval = warm.buffer()
        for i, arr in enumerate((ja, self._c, self._gap)):
            self._wbuf.set_arg(i, memoryview(arr))
        self._wbuf.set_res(0, memoryview(self._zf.reshape(-1)))
        self._x = np.zeros(L.n)
        self._model: Any = None
        self._cold = True

    def reset(self) -> None:
        """Forget the working set: the next :meth:`solve` sets up a new workspace (a cold start)."""
        self._model = None
        self._cold = True

    def prepare(self, P_data: FloatArray, A_data: FloatArray) -> bool:
        """Condense the matrices of the sparse QP whose values are ``P_data``, ``A_data``; False if not finite."""
        L, mp = self.lay, self._maps
        N, nu = L.N, L.nu
        Qf = self._Q.reshape(-1)
        src, d_up, d_lo = mp["Q"]
        Qf[d_up] = P_data[src]
        Qf[d_lo] = P_data[src]
        for name, arr in (("A", self._A), ("B", self._B), ("S", self._S)):
            src, dst = mp[name]
            arr.reshape(-1)[dst] = A_data[src]
        G, A, B = self._G, self._A, self._B
        for k in range(N):  # Gamma_k+1 = [A_k Gamma_k, B_k]
            w = k * nu
            np.matmul(A[k], G[k, :, :w], out=G[k + 1, :, :w])
            G[k + 1, :, w: w + nu] = B[k]
        np.matmul(self._Q, G, out=self._QG)
        n = N * nu
        Gf, QGf = G.reshape(-1, n), self._QG.reshape(-1, n)
        H = np.matmul(Gf.T, QGf, out=self._H)
        H += self._Mu
        H += H.T
        H *= 0.5
        self._C[n:] = np.matmul(self._S, G[1:]).reshape(-1, n)[self._soft]
        ok = bool(np.isfinite(H).all() and np.isfinite(self._C).all())
        if ok and self._model is not None:  # DAQP's LDP (Cholesky of H, the rows through its inverse) formed here
            flag = int(self._model.update(H=H, A=self._C, sense=self._sense if self._cold else None))
            self._cold = False
            if flag < 0:
                self.reset()
        return ok

    def solve(self, q: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray | None, str, int]:
        """Solve the prepared QP with the sparse QP's vectors ``q``, ``lo``, ``hi`` (the RTI's layout).

        Returns
        -------
        x : ndarray or None
            The solution in the sparse QP's layout (states reconstructed, slacks the soft rows' violations);
            None if DAQP failed.
        status : str
            ``"solved"``..., or ``"daqp: <cause> (exitflag <flag>)"`` for a failure.
        iterations : int
            DAQP's iterations.
        """
        L = self.lay
        N, nz, nu = L.N, L.nz, L.nu
        n = N * nu
        zf = self._zf
        np.negative(lo[:nz], out=self._gap)  # free response zf_k+1 = A_k zf_k + c_k, zf_0 = gap: the compiled
        np.negative(lo[nz: L.iin], out=self._c)  # recursion
        self._weval()
        wz = np.matmul(self._Q, zf[:, :, None])[:, :, 0]
        wz += q[: L.iu].reshape(N + 1, nz)
        f = q[L.iu: L.is_] + self._G.reshape(-1, n).T @ wz.reshape(-1)
        sz = np.matmul(self._S, zf[1:, :, None]).reshape(-1)  # soft rows' values at the free response
        lo_b, hi_b = self._lo, self._hi
        lo_b[:n], hi_b[:n] = lo[L.iin: L.irate], hi[L.iin: L.irate]
        lo_b[n: 2 * n], hi_b[n: 2 * n] = lo[L.irate: L.ish], hi[L.irate: L.ish]
        s = self._soft
        lo_b[2 * n:] = lo[L.isl: L.iss][s] - sz[s]
        hi_b[2 * n:] = hi[L.ish: L.isl][s] - sz[s]
        np.clip(lo_b, -DAQP_INF, DAQP_INF, out=lo_b)
        np.clip(hi_b, -DAQP_INF, DAQP_INF, out=hi_b)
        if not (np.isfinite(f).all() and np.isfinite(lo_b).all() and np.isfinite(hi_b).all()):
            return None, "daqp: non-finite QP data", 0
        if self._model is None:
            flag = self._setup(f)
        else:
            flag = int(self._model.update(f=f, bupper=hi_b, blower=lo_b))
        self._cold = False
        if flag < 0:
            self._model, self._cold = None, True
            return None, f"daqp: setup / update failed (exitflag {flag})", 0
        u, _, exitflag, info = self._model.solve()
        exitflag, iters = int(exitflag), int(info["iterations"])
        u = np.asarray(u, dtype=float)
        if exitflag <= 0 or not np.isfinite(u).all():
            self._cold = True  # the next solve starts from an empty working set
            cause = DAQP_EXITFLAGS.get(exitflag, "failed") if exitflag <= 0 else "non-finite solution"
            return None, f"daqp: {cause} (exitflag {exitflag})", iters
        x = self._x
        z = x[: L.iu].reshape(N + 1, nz)
        np.matmul(self._G, u, out=z)
        z += zf
        x[L.iu: L.is_] = u
        sv = np.matmul(self._S, z[1:, :, None]).reshape(-1)
        sl = x[L.is_:]
        np.maximum(sv - hi[L.ish: L.isl], lo[L.isl: L.iss] - sv, out=sl)
        np.maximum(sl, 0.0, out=sl)
        return x.copy(), DAQP_EXITFLAGS.get(exitflag, "solved"), iters

    def _setup(self, f: FloatArray) -> int:
        m = self._daqp.Model()
        if self.settings:
            m.settings = dict(self.settings)
        flag, _ = m.setup(self._H, f, self._C, self._hi, self._lo, self._sense.copy())
        if flag < 0:
            return int(flag)
        nsoft = self._soft.size
        if nsoft:
            rho = np.zeros(self._m)
            w = np.zeros(self._m)
            rho[self._m - nsoft:] = 1.0 / self._w2
            w[self._m - nsoft:] = self._w1
            m.soft_weights(rho_l=rho, rho_u=rho, w_l=w, w_u=w)
        self._model = m
        return 0
