"""What the shipped designs moved, computed: the textbook design beside the shipped one, per aircraft and controller,
on the linear analysis only (``fwctl analyze``; no flight). :mod:`fwctl.reports.design_changes` renders it.

* the *textbook* design: the PID's successive loop closure of the seeds (``[design.pid] method = "textbook"``, every
  other field at its :class:`~fwctl.design.pid_design.PIDDesign` default); the LQR's and MPC's Bryson-rule weights
  (:meth:`~fwctl.design.linear_settings.BrysonWeights.for_airspeed`, no ``[design.lqr]`` / ``[design.mpc]`` key);
  the LQR and MPC are still synthesised on the servos and the delay (their design model), only the weights differ;
* the *shipped* design: the aircraft file's ``[design.<controller>]`` (tuned by hand or by ``fwctl tune``).

Both are analysed as ``fwctl analyze --compute-delay`` does at the aircraft's cruise trim (servos on, one sample of
computation delay): :func:`design_change` returns the two analyses and the parameters that differ.
"""


from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass
from typing import Any

from fwctl.design.analysis.report import Analysis, analyze
from fwctl.model.params import Aircraft

__all__ = ["CONTROLLERS", "DesignChange", "design_change", "textbook_aircraft"]

#: The controllers whose design a section compares (the NMPC flies the MPC's weights).
CONTROLLERS: tuple[str, ...] = ("pid", "lqr", "mpc")


@dataclass(frozen=True)
class DesignChange:
    """The textbook and the shipped design of one aircraft and controller, analysed alike.

    Attributes
    ----------
    aircraft, controller : str
        Names.
    before, after : Analysis
        The textbook design's and the shipped design's analyses.
    parameters : tuple of (str, float or str, float or str, str)
        ``(name, textbook value, shipped value, unit)`` of every design setting the shipped design sets (SI units,
        radians; the PID's ``method`` is a word).
    """

    aircraft: str
    controller: str
    before: Analysis
    after: Analysis
    parameters: tuple[tuple[str, Any, Any, str], ...]


def _check(controller: str) -> None:
    if controller not in CONTROLLERS:
        raise ValueError(f"no textbook design for controller {controller!r}; valid: {', '.join(CONTROLLERS)}")


def textbook_aircraft(ac: Aircraft, controller: str) -> Aircraft:
    """``ac`` with the textbook design of ``controller`` in place of its file's ``[design.<controller>]``."""
    _check(controller)
    table: tuple[tuple[str, Any], ...] = (("method", "textbook"),) if controller == "pid" else ()
    return dataclasses.replace(ac, design=dataclasses.replace(ac.design, **{controller: table}))


def _defaults(ac: Aircraft, controller: str, va: float) -> dict[str, Any]:
    """Each design field's textbook value [SI units, rad] and its unit."""
    if controller == "pid":
        from fwctl.design.pid_design import PIDDesign

        return {f.name: getattr(PIDDesign(method="textbook"), f.name) for f in dataclasses.fields(PIDDesign)}
    from fwctl.design.linear_settings import BrysonWeights
    from fwctl.design.lqr import design_lqr

    w = BrysonWeights.for_airspeed(va)
    out = {f.name: getattr(w, f.name) for f in dataclasses.fields(BrysonWeights)}
    if controller == "lqr":
        out["course_separation"] = inspect.signature(design_lqr).parameters["course_separation"].default
    return out


def _units(controller: str) -> dict[str, str]:
    from fwctl.design.tuning.parameters import docstring_units

    if controller == "pid":
        from fwctl.design.pid_design import PIDDesign

        return docstring_units(PIDDesign)
    from fwctl.design.linear_settings import BrysonWeights

    return {**_BRYSON_UNITS, **docstring_units(BrysonWeights), "course_separation": "-"}


#: Units of the BrysonWeights fields whose docstring entry lists fewer units than names (states, inputs, rates).
_BRYSON_UNITS = {"pd": "m", "u": "m/s", "v": "m/s", "w": "m/s", "phi": "rad", "theta": "rad", "psi": "rad",
                 "p": "rad/s", "q": "rad/s", "r": "rad/s", "delta_e": "rad", "delta_a": "rad", "delta_r": "rad",
                 "delta_t": "-", "rate_e": "rad/s", "rate_a": "rad/s", "rate_r": "rad/s", "rate_t": "1/s"}  # fmt: skip


def _analysis(ac: Aircraft, controller: str, compute_delay: bool) -> Analysis:
    from fwctl.design.registry import make_controller
    from fwctl.model.dynamics import Model
    from fwctl.model.linearize import linearize
    from fwctl.model.trim import trim

    model = Model(ac)
    tp = trim(model, ac.cruise.Va, altitude=ac.cruise.altitude)
    lin = linearize(model, tp)
    ctrl = make_controller(controller, ac, tp, model=model, lin=lin, delay_compensation=compute_delay)
    return analyze(ac, lin, ctrl, name=controller, compute_delay=compute_delay, labels=False)


def design_change(ac: Aircraft, controller: str, *, compute_delay: bool = True) -> DesignChange:
    """Analyse the textbook and the shipped design of ``controller`` on ``ac`` at its cruise trim.

    Parameters
    ----------
    ac : Aircraft
        The aircraft (its file's ``[design.<controller>]`` is the shipped design).
    controller : {"pid", "lqr", "mpc"}
        The design.
    compute_delay : bool
        One controller sample of computation delay in the loop and, for the MPC, its compensation (as the
        comparison flies; default on).

    Returns
    -------
    DesignChange
    """
    _check(controller)
    before = _analysis(textbook_aircraft(ac, controller), controller, compute_delay)
    after = _analysis(ac, controller, compute_delay)
    defaults, units = _defaults(ac, controller, ac.cruise.Va), _units(controller)
    shipped = ac.design.for_controller(controller)
    params = tuple((k, defaults.get(k, math.nan), v, units.get(k, "")) for k, v in shipped.items())
    if controller == "pid" and "method" not in shipped:
        from fwctl.design.pid_design import PIDDesign

        params = (("method", "textbook", PIDDesign().method, ""), *params)
    return DesignChange(ac.name, controller, before, after, params)


