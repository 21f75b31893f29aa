"""Exact linearization about a trim by automatic differentiation of the one model.

:func:`linearize` returns the full 12-state model with the seed 001 outputs (docs/conventions.md section 2.5), the
decoupled longitudinal (u, w, q, theta, h; delta_e, delta_t) and lateral (v, p, r, phi, psi; delta_a,
delta_r) models of seed 002, and their alpha / beta forms, as python-control ``StateSpace`` objects with
named signals.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import control
import numpy as np
from numpy.typing import NDArray

from fwctl.model.dynamics import Model
from fwctl.model.params import Aircraft
from fwctl.model.state import INPUT_NAMES, OUTPUT_NAMES, STATE_NAMES, X
from fwctl.model.trim import TrimPoint

__all__ = ["LinearModel", "linearize", "LON_STATES", "LAT_STATES", "LON_INPUTS", "LAT_INPUTS"]

LON_STATES = ("u", "w", "q", "theta", "h")
LON_INPUTS = ("delta_e", "delta_t")
LAT_STATES = ("v", "p", "r", "phi", "psi")
LAT_INPUTS = ("delta_a", "delta_r")
_LON_IDX = (X.U, X.W, X.Q, X.THETA, X.PD)
_LAT_IDX = (X.V, X.P, X.R, X.PHI, X.PSI)


@dataclass(frozen=True, repr=False)
class LinearModel:
    """Linear model about a trim: d(dx)/dt = A dx + B du, dy = C dx + D du (deviations from trim).

    Attributes
    ----------
    A : ndarray, shape (12, 12)
    B : ndarray, shape (12, 4)
    C : ndarray, shape (18, 12)
        Outputs :data:`~fwctl.model.state.OUTPUT_NAMES`: the states, alpha, beta, gamma, chi, Va, rho.
    D : ndarray, shape (18, 4)
        Zero without alpha-dot terms (the outputs depend on the state only).
    x0 : ndarray, shape (12,)
        Trim state.
    u0 : ndarray, shape (4,)
        Trim inputs.
    y0 : ndarray, shape (18,)
        Trim outputs.
    trim : TrimPoint
        The trim it was computed at.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    x0: NDArray[np.float64]
    u0: NDArray[np.float64]
    y0: NDArray[np.float64]
    trim: TrimPoint
    state_names: tuple[str, ...] = STATE_NAMES
    input_names: tuple[str, ...] = INPUT_NAMES
    output_names: tuple[str, ...] = OUTPUT_NAMES
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @cached_property
    def full(self) -> control.StateSpace:
        """The 12-state model with the 18 seed outputs."""
        return control.ss(
            self.A, self.B, self.C, self.D,
            states=list(self.state_names), inputs=list(self.input_names), outputs=list(self.output_names),
            name="full",
        )  # fmt: skip

    def _subsystem(self, idx: tuple[int, ...], uidx: tuple[int, ...]) -> tuple[NDArray, NDArray]:
        # h = -pd: flip the sign of the pd row and column so the state is altitude.
        T = np.eye(len(idx))
        for k, i in enumerate(idx):
            if i == X.PD:
                T[k, k] = -1.0
        A = T @ self.A[np.ix_(idx, idx)] @ T
        B = T @ self.B[np.ix_(idx, uidx)]
        return A, B

    @cached_property
    def lon_matrices(self) -> tuple[NDArray, NDArray]:
        """(A_lon (5x5), B_lon (5x2)) in the (u, w, q, theta, h) and (delta_e, delta_t) layout."""
        return self._subsystem(_LON_IDX, (0, 3))

    @cached_property
    def lat_matrices(self) -> tuple[NDArray, NDArray]:
        """(A_lat (5x5), B_lat (5x2)) in the (v, p, r, phi, psi) and (delta_a, delta_r) layout."""
        return self._subsystem(_LAT_IDX, (1, 2))

    @cached_property
    def lon(self) -> control.StateSpace:
        """Decoupled longitudinal model, states (u, w, q, theta, h), inputs (delta_e, delta_t)."""
        A, B = self.lon_matrices
        return control.ss(A, B, np.eye(5), np.zeros((5, 2)), states=list(LON_STATES), inputs=list(LON_INPUTS),
                          outputs=list(LON_STATES), name="lon")  # fmt: skip

    @cached_property
    def lat(self) -> control.StateSpace:
        """Decoupled lateral model, states (v, p, r, phi, psi), inputs (delta_a, delta_r)."""
        A, B = self.lat_matrices
        return control.ss(A, B, np.eye(5), np.zeros((5, 2)), states=list(LAT_STATES), inputs=list(LAT_INPUTS),
                          outputs=list(LAT_STATES), name="lat")  # fmt: skip

    @cached_property
    def lon_alpha(self) -> control.StateSpace:
        """Longitudinal model in (u, alpha, q, theta, h): seed 002's alternative form (docs/seed-notes.md section 4.11).

        alpha-bar = w-bar / (Va* cos alpha*), the similarity transform the seed uses.
        """
        A, B = self.lon_matrices
        T = np.diag([1.0, 1.0 / (self.trim.Va * np.cos(self.trim.alpha)), 1.0, 1.0, 1.0])
        Ti = np.linalg.inv(T)
        names = ["u", "alpha", "q", "theta", "h"]
        return control.ss(T @ A @ Ti, T @ B, np.eye(5), np.zeros((5, 2)), states=names, inputs=list(LON_INPUTS),
                          outputs=names, name="lon_alpha")  # fmt: skip

    @cached_property
    def lat_beta(self) -> control.StateSpace:
        """Lateral model in (beta, p, r, phi, psi): beta-bar = v-bar / (Va* cos beta*), docs/seed-notes.md 4.11."""
        A, B = self.lat_matrices
        T = np.diag([1.0 / (self.trim.Va * np.cos(self.trim.beta)), 1.0, 1.0, 1.0, 1.0])
        Ti = np.linalg.inv(T)
        names = ["beta", "p", "r", "phi", "psi"]
        return control.ss(T @ A @ Ti, T @ B, np.eye(5), np.zeros((5, 2)), states=names, inputs=list(LAT_INPUTS),
                          outputs=names, name="lat_beta")  # fmt: skip

    def __repr__(self) -> str:
        tp = self.trim
        R = "inf" if np.isinf(tp.R) else f"{tp.R:g}"
        return (
            f"LinearModel({tp.aircraft} about Va={tp.Va:g} m/s, gamma={np.degrees(tp.gamma):g} deg, R={R} m, "
            f"h={tp.altitude:g} m: A {self.A.shape[0]}x{self.A.shape[1]}, B {self.B.shape[0]}x{self.B.shape[1]}, "
            f"C {self.C.shape[0]}x{self.C.shape[1]}; states ({', '.join(self.state_names)}); "
            f"inputs ({', '.join(self.input_names)}); outputs ({', '.join(self.output_names)}); "
            f".full, .lon, .lat are python-control StateSpace models)"
        )

    def output_row(self, name: str) -> NDArray[np.float64]:
        """Row of C for output ``name`` (one of :data:`OUTPUT_NAMES`), shape (12,)."""
        return self.C[self.output_names.index(name)]


def linearize(ac: Aircraft | Model, tp: TrimPoint) -> LinearModel:
    """Jacobians A = df/dx, B = df/du and C = dh/dx at a trim, by CasADi automatic differentiation.

    Parameters
    ----------
    ac : Aircraft or Model
        The aircraft (default model options) or a model (e.g. with alpha-dot terms).
    tp : TrimPoint
        Any trim: wings level, climbing or turning; a trim in a steady wind is linearized in that wind.

    Returns
    -------
    LinearModel
    """
    model = ac if isinstance(ac, Model) else Model(ac)
    w = tp.wind6  # the trim's steady wind (zero for a still-air trim)
    _, A, B = model.jac(tp.x, tp.u, w)
    y0, C = model.h_jac(tp.x, w)
    C = np.asarray(C)
    return LinearModel(
        A=np.asarray(A), B=np.asarray(B), C=C, D=np.zeros((C.shape[0], 4)),
        x0=tp.x.copy(), u0=tp.u.copy(), y0=np.asarray(y0).ravel(), trim=tp,
    )  # fmt: skip
