"""One analysis of one design at one trim: margins per loop, simultaneous disk margin, Ms / Mt, labelled
poles, gain tables, and the requirements checked pass / fail.

Requirements (:data:`REQUIREMENTS`): the classical 6 dB gain margin and 45 deg phase margin at every actuator
input, loop at a time with the others closed (MIL-F-9490D, 3.1.3.6), a sensitivity peak at the plant input
``Ms <= 2`` (6 dB), and a stable closed loop. They are fixed: a design that misses one is reported as failing
it. The cascade points (the PID's ``phi_c`` and ``theta_c``, the LQR course loop's ``phi_c``) are analysed and
reported but carry no requirement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from fwctl.design.analysis.blocks import mpc_affine_law
from fwctl.design.analysis.gains import GainTable, gain_tables
from fwctl.design.analysis.loops import ACTUATORS, LoopModel, loop_model
from fwctl.design.analysis.margins import (
    ClassicalMargins,
    DiskMargin,
    classical_margins,
    disk_margin,
    freqresp,
    frequency_grid,
    sensitivity_peaks,
    simultaneous_disk_margin,
)
from fwctl.design.analysis.poles import Pole, labelled_poles
from fwctl.design.lqr import LQRController
from fwctl.design.mpc import MPCController
from fwctl.design.pid import PIDController

__all__ = ["REQUIREMENTS", "LoopResult", "Requirement", "Analysis", "analyze"]

#: (name pattern, limit, sense): gain margin [dB] (in magnitude), phase margin [deg], Ms [-].
REQUIREMENTS: dict[str, tuple[float, str]] = {"gain_margin_db": (6.0, ">="), "phase_margin_deg": (45.0, ">="),
                                              "Ms": (2.0, "<="), "closed_loop_max_real": (0.0, "<")}  # fmt: skip


def _num(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


@dataclass(frozen=True)
class LoopResult:
    """Margins of the loop broken at one point (the other loops closed).

    Attributes
    ----------
    break_point : str
        Signal the loop is broken at.
    margins : ClassicalMargins
        Gain, phase, delay margins and crossovers.
    disk : DiskMargin
        Balanced disk margin of this loop (``control.disk_margins``).
    Ms, Mt : float
        Peaks of ``|1 / (1 + L)|`` and ``|L / (1 + L)|`` [-].
    L : control.StateSpace
        Loop transfer (negative-feedback convention).
    response : ndarray, shape (nw,)
        ``L`` on the analysis frequency grid.
    """

    break_point: str
    margins: ClassicalMargins
    disk: DiskMargin
    Ms: float
    Mt: float
    L: control.StateSpace = field(repr=False)
    response: NDArray[np.complex128] = field(repr=False)

    def as_dict(self) -> dict[str, Any]:
        """The ``loops`` entry of ``fwctl analyze --json``."""
        m = self.margins
        return {"break_point": self.break_point, "gain_margin_db": _num(m.gain_margin_db),
                "phase_margin_deg": _num(m.phase_margin_deg), "delay_margin_s": _num(m.delay_margin_s),
                "crossover_rad_s": _num(m.crossover_rad_s),
                "disk_margin": {k: _num(v) for k, v in self.disk.as_dict().items()},
                "phase_crossover_rad_s": _num(m.phase_crossover_rad_s), "Ms": self.Ms, "Mt": self.Mt}  # fmt: skip


@dataclass(frozen=True)
class Requirement:
    """One requirement checked.

    Attributes
    ----------
    name : str
        E.g. ``gain_margin_db delta_e``.
    value : float
        The design's value (``inf`` when the margin is unbounded).
    limit : float
        The requirement's bound.
    passed : bool
        Whether it holds. Margins count in magnitude and only for a stable closed loop: a lower gain margin of
        -8 dB meets 6 dB, and a phase margin of -55 deg (the gain crossover 55 deg past -1 on the lead side, which a
        stable loop shows when the loop opened there is unstable) meets 45 deg: the phase may change by 55 deg
        either way before the loop goes unstable.
    """

    name: str
    value: float
    limit: float
    passed: bool

    def as_dict(self) -> dict[str, Any]:
        """``{"name", "value", "limit", "pass"}``."""
        return {"name": self.name, "value": _num(self.value), "limit": self.limit, "pass": self.passed}


def _requirement(name: str, key: str, value: float, stable: bool = True) -> Requirement:
    limit, sense = REQUIREMENTS[key]
    if sense == ">=":  # margins: in magnitude (distance to -1 either way), and only for a stable closed loop
        ok = stable and abs(value) >= limit
    elif sense == "<=":
        ok = value <= limit
    else:
        ok = value < limit
    return Requirement(name, float(value), limit, bool(ok))


@dataclass(frozen=True)
class Analysis:
    """Linear analysis of one design at one trim.

    Attributes
    ----------
    aircraft, controller : str
        Names.
    condition : dict
        Trim condition ``{"Va" [m/s], "gamma" [rad], "radius" [m] or None, "altitude" [m]}``.
    dt : float
        Sample period [s] of the loop.
    loops : tuple of LoopResult
        One per break point.
    simultaneous : DiskMargin
        Balanced disk margin for simultaneous variations at all actuator inputs.
    Ms, Mt : float
        Peaks of the maximum singular values of the input sensitivity and complementary sensitivity.
    poles : tuple of Pole
        Closed-loop poles (continuous-time equivalents) with mode labels.
    requirements : tuple of Requirement
        Checked requirements.
    gains : tuple of GainTable
        Labelled gains.
    omega : ndarray, shape (nw,)
        Frequency grid [rad/s].
    sigma_S, sigma_T : ndarray, shape (nw, 4)
        Singular values of S and T at the actuator inputs.
    model : LoopModel
        The linear loop (to break it elsewhere or simulate it).
    stable : bool
        Nominal closed-loop stability.
    compute_delay : bool
        Whether the loop has one controller sample of computation delay at the actuator inputs.
    """

    aircraft: str
    controller: str
    condition: dict[str, Any]
    dt: float
    loops: tuple[LoopResult, ...]
    simultaneous: DiskMargin
    Ms: float
    Mt: float
    poles: tuple[Pole, ...]
    requirements: tuple[Requirement, ...]
    gains: tuple[GainTable, ...]
    omega: NDArray[np.float64] = field(repr=False)
    sigma_S: NDArray[np.float64] = field(repr=False)
    sigma_T: NDArray[np.float64] = field(repr=False)
    model: LoopModel = field(repr=False)
    stable: bool = True
    compute_delay: bool = False

    def loop(self, break_point: str) -> LoopResult:
        """The result at one break point."""
        for lr in self.loops:
            if lr.break_point == break_point:
                return lr
        raise KeyError(f"no loop broken at {break_point!r}; analysed: {[lr.break_point for lr in self.loops]}")

    def failed(self) -> list[Requirement]:
        """The requirements the design misses."""
        return [r for r in self.requirements if not r.passed]

    def as_dict(self) -> dict[str, Any]:
        """The ``fwctl analyze --json`` document."""
        return {"aircraft": self.aircraft, "controller": self.controller, "condition": self.condition,
                "dt": self.dt, "loops": [lr.as_dict() for lr in self.loops],
                "simultaneous_disk_margin": {k: _num(v) for k, v in self.simultaneous.as_dict().items()},
                "Ms": self.Ms, "Mt": self.Mt, "stable": self.stable, "compute_delay": self.compute_delay,
                "closed_loop_poles": [p.as_dict() for p in self.poles],
                "requirements": [r.as_dict() for r in self.requirements],
                "gains": [g.as_dict() for g in self.gains]}  # fmt: skip


def _condition(tp: Any) -> dict[str, Any]:
    return {"Va": float(tp.Va), "gamma": float(tp.gamma), "radius": None if math.isinf(tp.R) else float(tp.R),
            "altitude": float(tp.altitude)}  # fmt: skip


def analyze(ac: Any, lin: Any, ctrl: Any, *, loops: tuple[str, ...] | None = None, n_freq: int = 400,
            labels: bool = True, name: str | None = None, compute_delay: bool = False) -> Analysis:
    """Margins, sensitivities, poles and gains of a design flying the aircraft linearized as ``lin``.

    Parameters
    ----------
    ac : Aircraft
        The aircraft (geometry for the mode labels, its name, actuator dynamics if its actuators have states).
    lin : LinearModel
        Linearization of the aircraft flown; for robustness, a perturbed aircraft's (the design stays nominal).
    ctrl : PIDController, LQRController, MPCController or LinearizableController
        The design (a user's controller with a ``linear_blocks(x_op)`` method: see
        :class:`~fwctl.design.protocol.LinearizableController`).
    loops : tuple of str, optional
        Break points (default: the actuator inputs, then the cascade commands: PID ``phi_c`` and ``theta_c``,
        LQR ``phi_c``).
    n_freq : int
        Frequencies of the grid (log-spaced from 1e-3 rad/s to the Nyquist frequency).
    labels : bool
        Compute the labelled poles and gain tables (off for fast robustness sweeps).
    name : str, optional
        Controller name in the result (default: the loop model's).
    compute_delay : bool
        Analyse the loop with one controller sample of computation delay at every actuator input (as the
        harness flies with ``compute_delay``, the comparison report's default).

    Returns
    -------
    Analysis
    """
    law = mpc_affine_law(ctrl.mpc) if isinstance(ctrl, MPCController) else None
    lm = loop_model(ctrl, lin, compute_delay=compute_delay, ac=ac)
    w = frequency_grid(lm.dt, n=n_freq)
    cl = lm.closed()
    stable = bool(np.max(np.abs(np.linalg.eigvals(cl.A))) < 1.0)
    results = []
    for bp, L in lm.loops_at_a_time(loops or lm.loops).items():
        Lw = freqresp(L, w)
        Ms, Mt, _, _ = sensitivity_peaks(Lw)
        results.append(LoopResult(bp, classical_margins(L, w, closed_loop_stable=stable),
                                  disk_margin(L, w, Lw[:, 0, 0]), Ms, Mt, L, Lw[:, 0, 0]))  # fmt: skip
    Lmimo = freqresp(lm.loop_transfer(list(lm.actuators)), w)
    Ms, Mt, sS, sT = sensitivity_peaks(Lmimo)
    sim = simultaneous_disk_margin(Lmimo)
    poles: list[Pole] = []
    tables: list[GainTable] = []
    if labels:
        from fwctl.model.modes import modes

        try:
            classical = modes(ac, lin)
        except ValueError:  # an unusual eigenstructure: label by dominant component only
            classical = None
        poles = labelled_poles(cl, lm.blocks, ac, lin, classical)
        builtin = isinstance(ctrl, PIDController | LQRController | MPCController)
        tables = gain_tables(ctrl, law, () if builtin else lm.blocks)
    ev = np.linalg.eigvals(cl.A)
    max_real = float(np.max(np.log(np.maximum(np.abs(ev), 1e-300)))) / lm.dt
    reqs = []
    for lr in results:
        if lr.break_point in ACTUATORS:
            reqs.append(_requirement(f"gain_margin_db {lr.break_point}", "gain_margin_db", lr.margins.gain_margin_db,
                                     stable))  # fmt: skip
            reqs.append(_requirement(f"phase_margin_deg {lr.break_point}", "phase_margin_deg",
                                     lr.margins.phase_margin_deg, stable))  # fmt: skip
    reqs.append(_requirement("Ms", "Ms", Ms))
    reqs.append(_requirement("closed_loop_max_real", "closed_loop_max_real", max_real))
    return Analysis(aircraft=ac.name, controller=name or lm.controller, condition=_condition(lin.trim), dt=lm.dt,
                    loops=tuple(results), simultaneous=sim, Ms=Ms, Mt=Mt, poles=tuple(poles),
                    requirements=tuple(reqs), gains=tuple(tables), omega=w, sigma_S=sS, sigma_T=sT, model=lm,
                    stable=stable, compute_delay=compute_delay)  # fmt: skip
