"""Which design parameter to move: finite-difference sensitivities of the failing requirements.

For each failing requirement of an :class:`~fwctl.design.analysis.report.Analysis`, the design is re-made with one
design parameter raised by a small relative step, re-analysed on the same frequency grid (only what the failing
requirements need: the loops they break, the input sensitivity, the closed-loop poles), and the forward
difference of each requirement's value is its derivative. The parameters:

* PID: the numeric fields of :class:`~fwctl.design.pid_design.PIDDesign` that the small-signal law depends on
  (bandwidth separations, damping ratios, error-to-saturation angles, washout time constant, the throttle
  loop's natural frequency); ``phi_rate_max`` (a slew limit) and ``h_hold`` (the hold zone's width) act only on
  large signals and are left out.
* LQR and MPC: the finite :class:`~fwctl.design.linear_settings.BrysonWeights` (maximum acceptable deviations,
  weight ``1 / max^2``; the LQR has no rate weights). The LQR is re-made as
  :func:`fwctl.design.registry.make_controller` makes it (``BrysonWeights.for_airspeed`` at the trim airspeed),
  with the aircraft file's ``[design.lqr]`` choices, and checked to reproduce the analysed gains first.

The parameters are ranked by the change of the requirement's value for a 10 % rise (``0.1 p dv/dp``, comparable
across units) and the top ones reported with the direction that improves the requirement.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import control
import numpy as np

from fwctl.design.analysis.loops import close_all_but, loop_model
from fwctl.design.analysis.margins import classical_margins, freqresp, sensitivity_peaks
from fwctl.design.analysis.report import Analysis, Requirement, Sensitivity
from fwctl.design.linear_settings import BrysonWeights
from fwctl.design.lqr import LQRController
from fwctl.design.mpc import MPCController
from fwctl.design.pid import PIDController

__all__ = ["PID_PARAMETERS", "BRYSON_UNITS", "design_parameters", "redesign", "requirement_values", "sensitivities"]

#: PIDDesign fields the small-signal law depends on, with their units.
PID_PARAMETERS: dict[str, str] = {
    "e_phi_max": "rad", "zeta_phi": "-", "W_i_phi": "-", "W_chi": "-", "zeta_chi": "-", "e_beta_max": "rad",
    "zeta_beta": "-", "zeta_dutch_roll": "-", "tau_washout": "s", "e_theta_max": "rad", "zeta_theta": "-",
    "W_h": "-", "zeta_h": "-", "W_V2": "-", "zeta_V2": "-", "wn_V": "rad/s", "zeta_V": "-",
}  # fmt: skip
#: Units of the BrysonWeights fields (maximum deviations).
BRYSON_UNITS: dict[str, str] = {
    "pd": "m", "u": "m/s", "v": "m/s", "w": "m/s", "phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s",
    "q": "rad/s", "r": "rad/s", "altitude": "m", "course": "rad", "airspeed": "m/s", "sideslip": "rad", "bank": "rad",
    "altitude_int": "m s", "course_int": "rad s", "airspeed_int": "m", "sideslip_int": "rad s", "bank_int": "rad s",
    "delta_e": "rad", "delta_a": "rad", "delta_r": "rad", "delta_t": "-", "rate_e": "rad/s", "rate_a": "rad/s",
    "rate_r": "rad/s", "rate_t": "1/s",
}  # fmt: skip
_RATES = ("rate_e", "rate_a", "rate_r", "rate_t")
_MARGINS = ("gain_margin_upper_db", "gain_margin_lower_db", "phase_margin_deg")


def _per(num: str, den: str) -> str:
    """``num/den`` with a compound denominator in parentheses (``deg/(rad/s)``)."""
    return f"{num}/({den})" if ("/" in den or " " in den) else f"{num}/{den}"


def design_parameters(ctrl: Any, tp: Any, ac: Any = None) -> dict[str, tuple[float, str]]:
    """The design parameters of a controller: name -> (value, unit).

    Parameters
    ----------
    ctrl : PIDController, LQRController or MPCController
        The analysed design.
    tp : TrimPoint
        Its design trim (the LQR's weights scale with its airspeed).
    ac : Aircraft, optional
        The aircraft whose file's ``[design.lqr]`` choices the LQR's weights carry (default: none).

    Raises
    ------
    TypeError
        For another controller (a user's controller has no design parameters fwctl knows).
    """
    if isinstance(ctrl, PIDController):
        d = ctrl.gains.design
        return {k: (float(getattr(d, k)), u) for k, u in PID_PARAMETERS.items()}
    if isinstance(ctrl, LQRController | MPCController):
        w = ctrl.settings.weights if isinstance(ctrl, MPCController) else _lqr_weights(ctrl, tp)
        skip = _RATES if isinstance(ctrl, LQRController) else ()
        return {k: (float(getattr(w, k)), u) for k, u in BRYSON_UNITS.items()
                if k not in skip and math.isfinite(getattr(w, k))}  # fmt: skip
    raise TypeError(f"no design parameters known for a {type(ctrl).__name__}; sensitivities need fwctl's PID, "
                    "LQR or MPC")  # fmt: skip


def _lqr_weights(ctrl: LQRController, tp: Any) -> BrysonWeights:
    """The weights the LQR was designed with (``BrysonWeights.for_airspeed`` at the trim if it does not say)."""
    w = ctrl.gains.weights
    return w if w is not None else BrysonWeights.for_airspeed(float(tp.Va))


def redesign(ctrl: Any, ac: Any, tp: Any, design_lin: Any, changes: dict[str, float]) -> Any:
    """The controller re-made with some design parameters changed (the others as analysed).

    Parameters
    ----------
    ctrl : PIDController, LQRController or MPCController
        The analysed design.
    ac : Aircraft
        Aircraft.
    tp : TrimPoint
        Design trim.
    design_lin : LinearModel
        The linearization the LQR / MPC was designed on.
    changes : dict of str to float
        Parameter -> new value [its unit] (:func:`design_parameters`).
    """
    from fwctl.design.envelope import envelope

    if isinstance(ctrl, PIDController):
        from fwctl.design.pid_design import design_pid

        design = dataclasses.replace(ctrl.gains.design, **changes)
        return PIDController(ac, tp, design_pid(ac, tp, design, dt=ctrl.dt), dt=ctrl.dt,
                             airspeed_filter=ctrl.airspeed_filter.settings, compiled=False,
                             scheduled=getattr(ctrl, "scheduled", False),
                             scaled_surfaces=getattr(ctrl, "scaled_surfaces", ()))  # fmt: skip
    if hasattr(ctrl, "redesigned"):  # a scheduled LQR: re-made at every point of its grid
        return ctrl.redesigned(changes)
    if isinstance(ctrl, LQRController):
        from fwctl.design.lqr import design_lqr

        g = ctrl.gains
        w = dataclasses.replace(_lqr_weights(ctrl, tp), **changes)
        gains = design_lqr(design_lin, dt=ctrl.dt, weights=w, envelope=envelope(ac), servo=g.servo, delay=g.delay,
                           course_separation=g.course_separation)  # fmt: skip
        return LQRController(gains, airspeed_filter=ctrl.airspeed_filter.settings)
    if isinstance(ctrl, MPCController):
        st = dataclasses.replace(ctrl.settings, weights=dataclasses.replace(ctrl.settings.weights, **changes))
        return MPCController(design_lin, st, airspeed_filter=ctrl.airspeed_filter.settings)
    raise TypeError(f"cannot re-design a {type(ctrl).__name__}")


def requirement_values(an: Analysis, ac: Any, lin: Any, ctrl: Any, reqs: list[Requirement]) -> list[float]:
    """The values of the requirements ``reqs`` of ``an`` for another design ``ctrl``, computed as ``analyze``
    computes them but only for what they need (same grid, same computation delay).

    A damping requirement follows its pole: the closed-loop pole of ``ctrl`` nearest (in the s-plane) to the
    analysed one.
    """
    lm = loop_model(ctrl, lin, compute_delay=an.compute_delay, ac=ac)
    w = an.omega
    needed = [p for p in dict.fromkeys(r.at for r in reqs if r.key in _MARGINS)]
    pts = list(lm.actuators) + [p for p in needed if p not in lm.actuators]
    H = lm.opened(pts)  # w = H v, broken at every point needed: one interconnection
    n = len(pts)
    A = np.asarray(H.A) + np.asarray(H.B) @ np.linalg.solve(np.eye(n) - np.asarray(H.D), np.asarray(H.C))
    ev = np.linalg.eigvals(A)
    stable = bool(np.max(np.abs(ev)) < 1.0)

    def broken_at(keep: list[int]) -> control.StateSpace:
        return close_all_but(H, keep)  # the other points closed again

    margins = {bp: classical_margins(broken_at([pts.index(bp)]), w, closed_loop_stable=stable) for bp in needed}
    Ms = math.nan
    if any(r.key == "Ms" for r in reqs):
        Lsys = broken_at(list(range(len(lm.actuators))))
        Ms = sensitivity_peaks(freqresp(Lsys, w), Lsys, w)[0]
    s = np.log(ev[np.abs(ev) > 1e-12].astype(complex)) / lm.dt
    out = []
    for r in reqs:
        if r.key in _MARGINS:
            out.append(getattr(margins[r.at], r.key))
        elif r.key == "Ms":
            out.append(Ms)
        elif r.key == "closed_loop_max_real":
            out.append(float(np.max(s.real)))
        elif r.key == "closed_loop_damping":
            p = s[int(np.argmin(np.abs(s - r.pole)))]
            out.append(float(-p.real / abs(p)))
        else:
            raise ValueError(f"no sensitivity for requirement key {r.key!r}")
    return out


def sensitivities(an: Analysis, ac: Any, lin: Any, ctrl: Any, *, design_lin: Any = None, top: int = 3,
                  rel_step: float = 0.01) -> Analysis:
    """The analysis with ``sensitive_to`` filled in for each failing requirement.

    Parameters
    ----------
    an : Analysis
        :func:`~fwctl.design.analysis.report.analyze` of ``ctrl`` flying ``lin``.
    ac : Aircraft
        Aircraft.
    lin : LinearModel
        The linearization analysed (its trim is the design trim).
    ctrl : PIDController, LQRController or MPCController
        The analysed design.
    design_lin : LinearModel, optional
        The linearization the LQR / MPC was designed on (default ``lin``).
    top : int
        Number of parameters reported per requirement.
    rel_step : float
        Forward-difference step, relative to each parameter's value [-].

    Returns
    -------
    Analysis
        ``an`` with its failing requirements' ``sensitive_to`` set (unchanged when none fails or the
        controller has no known design parameters). Requirements with an infinite value (no crossover) are
        skipped.

    Raises
    ------
    RuntimeError
        If the LQR re-made with the analysed weights does not reproduce the analysed gains (a controller not built
        with ``make_controller``'s weights).
    """
    failing = [r for r in an.requirements if not r.passed and math.isfinite(r.value)]
    if not failing or not isinstance(ctrl, PIDController | LQRController | MPCController):
        return an
    tp = lin.trim
    design_lin = lin if design_lin is None else design_lin
    params = design_parameters(ctrl, tp, ac)
    if isinstance(ctrl, LQRController):
        again = redesign(ctrl, ac, tp, design_lin, {})
        if not all(np.allclose(a.K, b.K, rtol=1e-9, atol=1e-12) for a, b in zip(again.gains.blocks,
                                                                                 ctrl.gains.blocks, strict=True)):
            raise RuntimeError("the LQR re-made with the aircraft's BrysonWeights differs from the analysed one: "
                               "its sensitivities need the weights it was designed with")  # fmt: skip
    base = [r.value for r in failing]
    table: list[list[Sensitivity]] = [[] for _ in failing]
    for name, (value, unit) in params.items():
        h = rel_step * value
        try:
            other = redesign(ctrl, ac, tp, design_lin, {name: value + h})
            vals = requirement_values(an, ac, lin, other, failing)
        except ValueError:  # a step the design rejects (e.g. a gain of the wrong sign): no derivative
            continue
        for k, (r, v0, v1) in enumerate(zip(failing, base, vals, strict=True)):
            if not math.isfinite(v1):
                continue
            der = (v1 - v0) / h
            table[k].append(Sensitivity(parameter=name, value=value, derivative=der, unit=_per(r.unit, unit),
                                        direction="raise" if r.improvement(der) > 0 else "lower",
                                        per_10_percent=0.1 * value * der))  # fmt: skip
    best = {r.name: tuple(sorted(t, key=lambda x: -abs(x.per_10_percent))[:top]) for r, t in zip(failing, table,
                                                                                               strict=True)}
    reqs = tuple(dataclasses.replace(r, sensitive_to=best.get(r.name, ())) if r.name in best else r
                 for r in an.requirements)  # fmt: skip
    return dataclasses.replace(an, requirements=reqs)
