"""The real-time iteration's QP structure: index layout, the sparsity pattern with value maps, dual shifts.

The QP of :class:`fwctl.design.nmpc.RTISolver` keeps one sparsity pattern for the whole flight; only values
change. :func:`rti_pattern` builds that pattern once (:func:`assemble_csc` returns, for every structural entry,
its position in the CSC ``data`` array), so that each sample's values are scattered with one indexed
assignment; :func:`shift_index` maps the duals of one sample's QP onto the next one's stages.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["QPLayout", "QPPattern", "assemble_csc", "rti_pattern", "shift_index"]


def assemble_csc(rows: list[NDArray], cols: list[NDArray], shape: tuple[int, int]) -> tuple[sp.csc_matrix, NDArray]:
    """CSC pattern of the given (row, col) entries and, per entry, its position in ``data``."""
    r = np.concatenate(rows).astype(np.int64)
    c = np.concatenate(cols).astype(np.int64)
    tags = np.arange(1, r.size + 1, dtype=float)
    M = sp.coo_matrix((tags, (r, c)), shape=shape).tocsc()
    M.sort_indices()
    if M.nnz != r.size:
        raise RuntimeError("internal error: duplicate QP entries")
    pos = np.empty(r.size, dtype=np.int64)
    pos[M.data.astype(np.int64) - 1] = np.arange(M.nnz)
    return M, pos


@dataclass
class QPLayout:
    """Index ranges of the QP's variables ``(z_0..z_N, u_0..u_N-1, s_0..s_N-1)`` and constraint rows.

    Attributes
    ----------
    N, nz, nu, ns : int
        Horizon, shooting states, inputs, soft constraints per stage.
    iu, is_, n : int
        First input and first slack variable, number of variables.
    ieq, iin, irate, ish, isl, iss, m : int
        First row of the dynamics (initial value first), input-bound, input-rate, soft upper, soft lower and
        slack-sign rows; number of rows.
    """

    N: int
    nz: int
    nu: int
    ns: int

    def __post_init__(self) -> None:
        N, nz, nu, ns = self.N, self.nz, self.nu, self.ns
        self.iu = (N + 1) * nz
        self.is_ = self.iu + N * nu
        self.n = self.is_ + N * ns
        self.ieq, self.iin = 0, (N + 1) * nz
        self.irate = self.iin + N * nu
        self.ish = self.irate + N * nu
        self.isl = self.ish + N * ns
        self.iss = self.isl + N * ns
        self.m = self.iss + N * ns


def shift_index(start: int, nstage: int, width: int) -> NDArray[np.intp]:
    """Indices that shift ``nstage`` blocks of ``width`` entries from ``start`` one block (last repeated)."""
    src = np.minimum(np.arange(nstage) + 1, nstage - 1)
    return (start + src[:, None] * width + np.arange(width)[None, :]).ravel()


@dataclass
class QPPattern:
    """The RTI's QP matrices with their constant values set, and where the per-sample values go.

    Attributes
    ----------
    P, A : scipy.sparse.csc_matrix
        Upper triangle of the cost Hessian and the constraint matrix (constant entries set, dynamic ones 0).
    P_dyn : ndarray
        Positions in ``P.data`` of the Gauss-Newton blocks' nonzeros, node by node, terminal node last (the
        order of the preparation's ``H``, ``HN`` outputs).
    P_diag, P_diag_node : ndarray
        Positions in ``P.data`` of those blocks' diagonal entries, and the node (0..N) of each.
    A_dyn : dict of str to ndarray
        Positions in ``A.data`` of the dynamics Jacobians ``"A"`` (dF/dz) and ``"B"`` (dF/du) of every stage and
        of the soft rows' Jacobians (upper ``"Gh"``, lower ``"Gl"``) on nodes 1..N.
    Mu : ndarray, shape (N nu, N nu)
        The (constant) input block of the cost Hessian, full.
    """

    P: sp.csc_matrix
    A: sp.csc_matrix
    P_dyn: NDArray[np.int64]
    P_diag: NDArray[np.int64]
    P_diag_node: NDArray[np.int64]
    A_dyn: dict[str, NDArray[np.int64]]
    Mu: NDArray[np.float64]


def rti_pattern(prob: Any, L: QPLayout, slack_weight_l2: float) -> QPPattern:
    """Build the QP's sparsity pattern once for a :class:`~fwctl.design.nmpc_problem.NMPCProblem`.

    Variables ``(z_0..z_N, u_0..u_N-1, s_0..s_N-1)`` as deviations from the shifted trajectory; rows: the
    initial value and the dynamics ``A_k dz_k + B_k du_k - dz_k+1``, the input bounds, the input rates, the soft
    upper and lower rows ``G dz -+ s`` on nodes 1..N (a bound a node does not have is infinite, the row kept: one
    layout) and the slacks' signs (see :class:`QPLayout`).

    Parameters
    ----------
    prob : NMPCProblem
        Sparsity of the stage linearization (``sp_H``, ``sp_HN``, ``sp_A``, ``sp_B``, ``sp_S``) and the input
        weights ``R``, ``Rd``.
    L : QPLayout
        Index layout.
    slack_weight_l2 : float
        Quadratic slack penalty (the constant slack diagonal of P).
    """
    N, nz, nu, ns = L.N, L.nz, L.nu, L.ns
    k_ = np.arange(N)
    # P: Gauss-Newton blocks (dynamic), input block and slack diagonal (constant)
    hr, hc = (np.array(v) for v in prob.sp_H.get_triplet())
    tr, tc = (np.array(v) for v in prob.sp_HN.get_triplet())
    Pr = [np.concatenate([((k_ * nz)[:, None] + hr[None, :]).ravel(), N * nz + tr]),
          np.concatenate([((k_ * nz)[:, None] + hc[None, :]).ravel(), N * nz + tc])]
    D = sp.eye(N) - sp.eye(N, k=-1)
    Mu = sp.kron(sp.eye(N), sp.diags(prob.R)) + sp.kron(D.T @ D, sp.diags(prob.Rd))
    Pu = sp.triu(Mu).tocoo()
    P, pos = assemble_csc([Pr[0], L.iu + Pu.row, L.is_ + np.arange(N * ns)],
                          [Pr[1], L.iu + Pu.col, L.is_ + np.arange(N * ns)], (L.n, L.n))
    nH = Pr[0].size
    diag = Pr[0] == Pr[1]
    P.data[pos[nH: nH + Pu.nnz]] = Pu.data
    P.data[pos[nH + Pu.nnz:]] = slack_weight_l2
    # A: dynamics (A_k, B_k dynamic; -I constant), input bounds, rates, soft rows, slack rows
    ar, ac = (np.array(v) for v in prob.sp_A.get_triplet())
    br, bc = (np.array(v) for v in prob.sp_B.get_triplet())
    gr, gc = (np.array(v) for v in prob.sp_S.get_triplet())
    eye_z = np.arange((N + 1) * nz)
    rows: list[NDArray] = [
        (L.ieq + ((k_ + 1) * nz)[:, None] + ar[None, :]).ravel(),
        (L.ieq + ((k_ + 1) * nz)[:, None] + br[None, :]).ravel(),
        L.ieq + eye_z,
        L.iin + np.arange(N * nu),
        L.irate + np.arange(N * nu),
        L.irate + np.arange(nu, N * nu),
    ]
    cols: list[NDArray] = [
        ((k_ * nz)[:, None] + ac[None, :]).ravel(),
        (L.iu + (k_ * nu)[:, None] + bc[None, :]).ravel(),
        eye_z,
        L.iu + np.arange(N * nu),
        L.iu + np.arange(N * nu),
        L.iu + np.arange(N * nu - nu),
    ]
    vals: list[Any] = [None, None, -1.0, 1.0, 1.0, -1.0]
    for base, sgn in ((L.ish, -1.0), (L.isl, 1.0)):  # soft rows on z_1 .. z_N: G z -+ s
        rows.append((base + (k_ * ns)[:, None] + gr[None, :]).ravel())
        cols.append((((k_ + 1) * nz)[:, None] + gc[None, :]).ravel())
        vals.append(None)
        rows.append(base + np.arange(N * ns))
        cols.append(L.is_ + np.arange(N * ns))
        vals.append(sgn)
    rows.append(L.iss + np.arange(N * ns))
    cols.append(L.is_ + np.arange(N * ns))
    vals.append(1.0)
    A, apos = assemble_csc(rows, cols, (L.m, L.n))
    off = np.cumsum([0] + [r.size for r in rows])
    for i, v in enumerate(vals):
        if v is not None:
            A.data[apos[off[i]: off[i + 1]]] = v
    A_dyn = {name: apos[off[i]: off[i + 1]] for i, name in ((0, "A"), (1, "B"), (6, "Gh"), (8, "Gl"))}
    return QPPattern(P=P, A=A, P_dyn=pos[:nH], P_diag=pos[:nH][diag], P_diag_node=Pr[0][diag] // nz, A_dyn=A_dyn,
                     Mu=Mu.toarray())
