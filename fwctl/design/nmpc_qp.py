"""The real-time iteration's QP structure: index layout, CSC assembly with value maps, dual-shift indices.

The QP of :class:`fwctl.design.nmpc.RTISolver` keeps one sparsity pattern for the whole flight; only values
change. :func:`assemble_csc` builds that pattern once and returns, for every structural entry, its position in
the CSC ``data`` array, so that each sample's values are scattered with one indexed assignment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["QPLayout", "assemble_csc", "shift_index"]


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
