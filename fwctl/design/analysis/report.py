"""One analysis of one design at one trim: margins per loop, simultaneous disk margin, Ms / Mt, labelled
poles, gain tables, and the requirements checked pass / fail.

Requirements (:data:`REQUIREMENTS`), fixed: a design that misses one is reported as failing it.

* At every actuator input *and every cascade break point* (the PID's ``phi_c`` and ``theta_c``, the LQR's and
  MPC's course loop ``phi_c``), loop at a time with the others closed: the classical 6 dB gain margin on both
  sides, ``gain_margin_upper_db >= 6`` (the gain may rise by 6 dB) and ``gain_margin_lower_db <= -6`` (it may
  fall by 6 dB; met when the loop has no such crossover, the margin then being infinite), and the 45 deg phase
  margin (MIL-F-9490D, 3.1.3.6).
* A sensitivity peak at the plant input ``Ms <= 2`` (6 dB) and a stable closed loop.
* ``closed_loop_damping <pole>``: every oscillatory closed-loop pole inside the bandwidth (natural frequency up to
  the highest gain crossover of the loops above) damped by at least
  :data:`~fwctl.design.analysis.poles.DAMPING_MIN` = 0.35.

For each failing requirement :func:`fwctl.design.analysis.sensitivity.sensitivities` (run by ``fwctl analyze``)
names the design parameters its value is most sensitive to.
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
from fwctl.design.analysis.poles import DAMPING_MIN, Pole, labelled_poles
from fwctl.design.lqr import LQRController
from fwctl.design.mpc import MPCController
from fwctl.design.pid import PIDController

__all__ = ["DETAILS", "REQUIREMENTS", "LoopResult", "Requirement", "Sensitivity", "Analysis", "analyze", "bandwidth",
           "actuator_model", "requirements_of", "loop_result"]  # fmt: skip

#: The levels of :func:`analyze`'s ``detail``: everything refined, what the envelope's margins read, what the
#: requirements read.
DETAILS = ("full", "margins", "requirements")

#: key -> (limit, sense, unit). Senses: ``">=|x|"`` in magnitude (a phase margin of -55 deg meets 45 deg), ``">="``,
#: ``"<="``, ``"<"``; the margins count only for a stable closed loop.
REQUIREMENTS: dict[str, tuple[float, str, str]] = {
    "gain_margin_upper_db": (6.0, ">=", "dB"), "gain_margin_lower_db": (-6.0, "<=", "dB"),
    "phase_margin_deg": (45.0, ">=|x|", "deg"), "Ms": (2.0, "<=", "-"), "closed_loop_max_real": (0.0, "<", "1/s"),
    "closed_loop_damping": (DAMPING_MIN, ">=", "-"),
}  # fmt: skip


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
                "gain_margin_upper_db": _num(m.gain_margin_upper_db),
                "gain_margin_lower_db": _num(m.gain_margin_lower_db),
                "phase_margin_deg": _num(m.phase_margin_deg), "delay_margin_s": _num(m.delay_margin_s),
                "crossover_rad_s": _num(m.crossover_rad_s),
                "disk_margin": {k: _num(v) for k, v in self.disk.as_dict().items()},
                "phase_crossover_rad_s": _num(m.phase_crossover_rad_s), "Ms": self.Ms, "Mt": self.Mt}  # fmt: skip


@dataclass(frozen=True)
class Sensitivity:
    """Finite-difference sensitivity of a requirement's value to one design parameter.

    Attributes
    ----------
    parameter : str
        Design parameter (a ``PIDDesign`` field, or a ``BrysonWeights`` field of the LQR / MPC).
    value : float
        Its value in the analysed design [its unit].
    derivative : float
        d(requirement value) / d(parameter) [requirement unit / parameter unit].
    unit : str
        Unit of ``derivative``, e.g. ``deg/-``.
    direction : str
        ``"raise"`` or ``"lower"``: the way to move the parameter to improve the requirement.
    per_10_percent : float
        Change of the requirement's value for a 10 % rise of the parameter (``0.1 value derivative``), by which the
        parameters are ranked.
    """

    parameter: str
    value: float
    derivative: float
    unit: str
    direction: str
    per_10_percent: float

    def as_dict(self) -> dict[str, Any]:
        """``{"parameter", "value", "derivative", "unit", "direction", "per_10_percent"}``."""
        return {"parameter": self.parameter, "value": self.value, "derivative": self.derivative, "unit": self.unit,
                "direction": self.direction, "per_10_percent": self.per_10_percent}  # fmt: skip


@dataclass(frozen=True)
class Requirement:
    """One requirement checked.

    Attributes
    ----------
    name : str
        E.g. ``gain_margin_upper_db delta_e``, ``phase_margin_deg theta_c``, ``closed_loop_damping bank``.
    value : float
        The design's value (``inf`` / ``-inf`` when the margin is unbounded).
    limit : float
        The requirement's bound.
    passed : bool
        Whether it holds. Margins count only for a stable closed loop; the phase margin counts in magnitude: a
        phase margin of -55 deg (the gain crossover 55 deg past -1 on the lead side, which a stable loop shows
        when the loop opened there is unstable) meets 45 deg: the phase may change by 55 deg either way before
        the loop goes unstable.
    key : str
        The :data:`REQUIREMENTS` key.
    at : str
        Break point (margins) or pole label (damping); empty for Ms and stability.
    unit : str
        Unit of value and limit.
    frequency_rad_s : float
        Natural frequency of the pole (damping requirements) [rad/s]; NaN otherwise.
    pole : complex
        The continuous-time pole (damping requirements) [1/s]; NaN otherwise.
    sensitive_to : tuple of Sensitivity
        For a failing requirement whose sensitivities were computed: the most influential design parameters.
    """

    name: str
    value: float
    limit: float
    passed: bool
    key: str = ""
    at: str = ""
    unit: str = ""
    frequency_rad_s: float = math.nan
    pole: complex = complex(math.nan, math.nan)
    sensitive_to: tuple[Sensitivity, ...] = ()

    def improvement(self, derivative: float) -> float:
        """The derivative of the requirement's value turned into its rate of improvement (> 0: better)."""
        sense = REQUIREMENTS[self.key][1] if self.key else ">="
        if sense == ">=|x|":
            return math.copysign(1.0, self.value) * derivative
        return derivative if sense == ">=" else -derivative

    def as_dict(self) -> dict[str, Any]:
        """``{"name", "value", "limit", "unit", "pass"}``, with ``"frequency_rad_s"`` for a pole and
        ``"sensitive_to"`` (a list of :meth:`Sensitivity.as_dict`) when computed."""
        d: dict[str, Any] = {"name": self.name, "value": _num(self.value), "limit": self.limit, "unit": self.unit,
                             "pass": self.passed}  # fmt: skip
        if math.isfinite(self.frequency_rad_s):
            d["frequency_rad_s"] = self.frequency_rad_s
        if self.sensitive_to:
            d["sensitive_to"] = [x.as_dict() for x in self.sensitive_to]
        return d


def _requirement(name: str, key: str, value: float, stable: bool = True, **kw: Any) -> Requirement:
    limit, sense, unit = REQUIREMENTS[key]
    if sense == ">=|x|":  # phase margin: in magnitude (distance to -1 either way), and only for a stable closed loop
        ok = stable and abs(value) >= limit
    elif sense == ">=":
        ok = stable and value >= limit
    elif sense == "<=":
        ok = stable and value <= limit
    else:
        ok = value < limit
    return Requirement(name, float(value), limit, bool(ok), key=key, unit=unit, **kw)


def bandwidth(loops: tuple[LoopResult, ...] | list[LoopResult], dt: float) -> float:
    """The bandwidth of the damping requirement: the highest gain crossover of the loops [rad/s] (the Nyquist
    frequency ``pi / dt`` when no loop crosses over)."""
    wc = [x for lr in loops for x in lr.margins.gain_crossovers]
    return max(wc) if wc else math.pi / dt


def requirements_of(loops: tuple[LoopResult, ...] | list[LoopResult], points: tuple[str, ...], Ms: float,
                    max_real: float, poles: tuple[Pole, ...] | list[Pole], stable: bool, dt: float
                    ) -> tuple[Requirement, ...]:  # fmt: skip
    """The requirements of :data:`REQUIREMENTS` checked on one analysis.

    Parameters
    ----------
    loops : sequence of LoopResult
        Loops analysed; those broken at ``points`` carry the margin requirements.
    points : tuple of str
        The actuator inputs and cascade break points of the design.
    Ms : float
        Input sensitivity peak [-].
    max_real : float
        Largest real part of the closed-loop poles' continuous equivalents [1/s].
    poles : sequence of Pole
        Closed-loop poles (labelled).
    stable : bool
        Nominal closed-loop stability.
    dt : float
        Sample period [s].
    """
    reqs = []
    judged = [lr for lr in loops if lr.break_point in points]
    for lr in judged:
        bp, m = lr.break_point, lr.margins
        reqs.append(_requirement(f"gain_margin_upper_db {bp}", "gain_margin_upper_db", m.gain_margin_upper_db, stable,
                                 at=bp))  # fmt: skip
        reqs.append(_requirement(f"gain_margin_lower_db {bp}", "gain_margin_lower_db", m.gain_margin_lower_db, stable,
                                 at=bp))  # fmt: skip
        reqs.append(_requirement(f"phase_margin_deg {bp}", "phase_margin_deg", m.phase_margin_deg, stable, at=bp))
    reqs.append(_requirement("Ms", "Ms", Ms))
    reqs.append(_requirement("closed_loop_max_real", "closed_loop_max_real", max_real))
    wb = bandwidth(judged, dt)
    for p in poles:
        if p.imag > 1e-9 and p.wn <= wb * (1.0 + 1e-9):
            reqs.append(_requirement(f"closed_loop_damping {p.mode}", "closed_loop_damping", p.zeta, stable, at=p.mode,
                                     frequency_rad_s=p.wn, pole=complex(p.real, p.imag)))  # fmt: skip
    return tuple(reqs)


def actuator_model(ac: Any) -> str:
    """The actuator dynamics the analysis includes, in words (``"none"``: commands act on the surfaces directly)."""
    from fwctl.model.actuators import actuator_spec, has_actuator_states

    if ac is None or not has_actuator_states(ac):
        return "none"
    a = actuator_spec(ac)
    lag = f", first-order throttle lag {a.throttle_tau:g} s" if a.throttle_tau > 0 else ""
    return (f"second-order surface servos (omega0 {a.omega0:g} rad/s, zeta {a.zeta:g}, {a.mixing} mixing"
            f"{', no rudder' if not a.rudder else ''}){lag}")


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
    actuator_model : str
        The actuator dynamics in the loop (:func:`actuator_model`).
    bandwidth_rad_s : float
        Bandwidth of the damping requirement [rad/s] (:func:`bandwidth`).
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
    actuator_model: str = "none"
    bandwidth_rad_s: float = math.nan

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
                "actuator_model": self.actuator_model, "bandwidth_rad_s": _num(self.bandwidth_rad_s),
                "closed_loop_poles": [p.as_dict() for p in self.poles],
                "requirements": [r.as_dict() for r in self.requirements],
                "gains": [g.as_dict() for g in self.gains]}  # fmt: skip


def _condition(tp: Any) -> dict[str, Any]:
    return {"Va": float(tp.Va), "gamma": float(tp.gamma), "radius": None if math.isinf(tp.R) else float(tp.R),
            "altitude": float(tp.altitude)}  # fmt: skip


def analyze(ac: Any, lin: Any, ctrl: Any, *, loops: tuple[str, ...] | None = None, n_freq: int = 400,
            labels: bool = True, name: str | None = None, compute_delay: bool = False, detail: str = "full"
            ) -> Analysis:  # fmt: skip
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
        Match the poles with the open-loop modes and compute the gain tables (off for fast robustness sweeps; the
        poles are then labelled by participation only).
    name : str, optional
        Controller name in the result (default: the loop model's).
    compute_delay : bool
        Analyse the loop with one controller sample of computation delay at every actuator input (as the
        harness flies with ``compute_delay``, the comparison report's default).
    detail : {"full", "margins", "requirements"}
        What is refined between the grid's frequencies (:data:`DETAILS`): ``"full"`` everything (default);
        ``"margins"`` what the margins across the envelope read (:func:`fwctl.studies.envelope_margins.margin_point`:
        the requirements, the disk margins, the simultaneous one): each loop's Ms and Mt and the Mt of the actuator
        loops are their grid maxima; ``"requirements"`` only what :meth:`Analysis.failed` reads (the gain-table
        design's check): the loops' disk margins on the grid, no simultaneous disk margin (NaN). Every value a level
        keeps is the full analysis's, exactly.

    Returns
    -------
    Analysis

    Raises
    ------
    ValueError
        An unknown ``detail``.
    """
    if detail not in DETAILS:
        raise ValueError(f"unknown analysis detail {detail!r}; valid: {', '.join(DETAILS)}")
    law = mpc_affine_law(ctrl.mpc) if isinstance(ctrl, MPCController) else None
    lm = loop_model(ctrl, lin, compute_delay=compute_delay, ac=ac)
    w = frequency_grid(lm.dt, n=n_freq)
    cl = lm.closed()
    stable = bool(np.max(np.abs(np.linalg.eigvals(cl.A))) < 1.0)
    results = [loop_result(bp, L, w, stable, detail) for bp, L in lm.loops_at_a_time(loops or lm.loops).items()]
    Lsys = lm.loop_transfer(list(lm.actuators))
    Lmimo = freqresp(Lsys, w)
    Ms, Mt, sS, sT = sensitivity_peaks(Lmimo, Lsys, w, refine_Mt=detail == "full")
    if detail == "requirements":
        sim = DiskMargin(math.nan, math.nan, math.nan)
    else:
        sim = simultaneous_disk_margin(Lmimo, Lsys, w)
    classical = None
    tables: list[GainTable] = []
    if labels:
        from fwctl.model.modes import modes

        try:
            classical = modes(ac, lin)
        except ValueError:  # an unusual eigenstructure: label by participation only
            classical = None
        builtin = isinstance(ctrl, PIDController | LQRController | MPCController)
        tables = gain_tables(ctrl, law, () if builtin else lm.blocks)
    poles = labelled_poles(cl, lm.blocks, ac, lin, classical)
    ev = np.linalg.eigvals(cl.A)
    max_real = float(np.max(np.log(np.maximum(np.abs(ev), 1e-300)))) / lm.dt
    points = lm.actuators + tuple(p for p in lm.loops if p not in ACTUATORS)
    reqs = requirements_of(results, points, Ms, max_real, poles, stable, lm.dt)
    wb = bandwidth([lr for lr in results if lr.break_point in points], lm.dt)
    return Analysis(aircraft=ac.name, controller=name or lm.controller, condition=_condition(lin.trim), dt=lm.dt,
                    loops=tuple(results), simultaneous=sim, Ms=Ms, Mt=Mt, poles=tuple(poles),
                    requirements=reqs, gains=tuple(tables), omega=w, sigma_S=sS, sigma_T=sT, model=lm,
                    stable=stable, compute_delay=compute_delay, actuator_model=actuator_model(ac),
                    bandwidth_rad_s=wb)  # fmt: skip


def loop_result(bp: str, L: control.StateSpace, w: NDArray[np.float64], stable: bool, detail: str = "full"
                ) -> LoopResult:  # fmt: skip
    """Margins, disk margin and refined Ms / Mt of the SISO loop ``L`` broken at ``bp`` on the grid ``w`` [rad/s]
    (with ``detail`` as :func:`analyze`'s: Ms / Mt on the grid unless ``"full"``, the disk margin on the grid for
    ``"requirements"``)."""
    Lw = freqresp(L, w)
    full = detail == "full"
    Ms, Mt, _, _ = sensitivity_peaks(Lw, L if full else None, w if full else None)
    return LoopResult(bp, classical_margins(L, w, closed_loop_stable=stable, response=Lw[:, 0, 0]),
                      disk_margin(L, w, Lw[:, 0, 0], refine=detail != "requirements"), Ms, Mt, L,
                      Lw[:, 0, 0])  # fmt: skip
