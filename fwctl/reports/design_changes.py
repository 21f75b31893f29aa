"""What the shipped designs moved: the textbook design beside the shipped one, per aircraft and controller, on the
linear analysis only (``fwctl analyze``; no flight).

* the *textbook* design: the PID's successive loop closure of the seeds (``[design.pid] method = "textbook"``, every
  other field at its :class:`~fwctl.design.pid_design.PIDDesign` default); the LQR's and MPC's Bryson-rule weights
  (:meth:`~fwctl.design.linear_settings.BrysonWeights.for_airspeed`, no ``[design.lqr]`` / ``[design.mpc]`` key);
  the LQR and MPC are still synthesised on the servos and the delay (their design model), only the weights differ;
* the *shipped* design: the aircraft file's ``[design.<controller>]`` (tuned by hand or by ``fwctl tune``).

Both are analysed as ``fwctl analyze --compute-delay`` does at the aircraft's cruise trim (servos on, one sample of
computation delay): :func:`design_change` returns the two analyses and the parameters that differ;
:func:`before_after_table` renders one as Markdown (the requirement table, then the closed-loop figures);
:func:`summary_table` gives one row per design; :func:`design_changes_section` is the section a report adds for a set
of aircraft and controllers (the summary, then each table).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from fwctl.design.analysis.report import Analysis, analyze
from fwctl.model.params import Aircraft

__all__ = ["CONTROLLERS", "DESIGN_CHANGES_HEADING", "DesignChange", "before_after_table", "design_change",
           "design_changes_section", "summary_table", "textbook_aircraft"]  # fmt: skip

#: The controllers whose design a section compares (the NMPC flies the MPC's weights).
CONTROLLERS: tuple[str, ...] = ("pid", "lqr", "mpc")
#: The section's default heading.
DESIGN_CHANGES_HEADING = "what the designs moved (textbook -> shipped)"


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


def _g(v: Any) -> str:
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return "inf" if math.isinf(v) and v > 0 else ("-inf" if math.isinf(v) else f"{v:.3g}")


def _mark(passed: bool | None) -> str:
    return "-" if passed is None else ("pass" if passed else "**fail**")


def before_after_table(change: DesignChange) -> list[str]:
    """Markdown lines of one design change: the settings that moved, every requirement of ``fwctl analyze`` before
    and after (one row per requirement of either design; ``-`` where a design has no such requirement, e.g. a pole
    inside one design's bandwidth only), and the closed-loop figures (stability, Ms, Mt, the simultaneous disk
    margin at the inputs, the bandwidth and each loop's crossover)."""
    b, a = change.before, change.after
    md = [f"#### {change.aircraft} {change.controller}: textbook -> shipped", ""]
    if change.parameters:
        unit = {k: f" {u}" if u and u != "-" else "" for k, _, _, u in change.parameters}
        moved = "; ".join(f"{k} {_g(t)} -> {_g(s)}{unit[k]}" for k, t, s, _ in change.parameters)
        md += [f"Settings that moved: {moved}.", ""]
    before = {r.name: r for r in b.requirements}
    after = {r.name: r for r in a.requirements}
    names = list(before) + [n for n in after if n not in before]
    md += ["| requirement | limit | unit | textbook | | shipped | |", "|---|---|---|---|---|---|---|"]
    for n in names:
        rb, ra = before.get(n), after.get(n)
        r = ra or rb
        md.append(f"| {n} | {_g(r.limit)} | {r.unit} | {_g(rb.value) if rb else '-'} | "
                  f"{_mark(rb.passed if rb else None)} | {_g(ra.value) if ra else '-'} | "
                  f"{_mark(ra.passed if ra else None)} |")  # fmt: skip
    nb, na = len(b.failed()), len(a.failed())
    md += ["", f"Requirements missed: textbook {nb} of {len(b.requirements)}, shipped {na} of {len(a.requirements)}.",
           "", "| closed loop | textbook | shipped |", "|---|---|---|",
           f"| stable | {'yes' if b.stable else 'no'} | {'yes' if a.stable else 'no'} |",
           f"| Ms / Mt | {_g(b.Ms)} / {_g(b.Mt)} | {_g(a.Ms)} / {_g(a.Mt)} |",
           f"| simultaneous disk margin [dB / deg] | +-{_g(b.simultaneous.gain_db)} / +-{_g(b.simultaneous.phase_deg)} "
           f"| +-{_g(a.simultaneous.gain_db)} / +-{_g(a.simultaneous.phase_deg)} |",
           f"| bandwidth [rad/s] | {_g(b.bandwidth_rad_s)} | {_g(a.bandwidth_rad_s)} |"]  # fmt: skip
    xb = {lr.break_point: lr.margins.crossover_rad_s for lr in b.loops}
    xa = {lr.break_point: lr.margins.crossover_rad_s for lr in a.loops}
    for bp in list(xb) + [p for p in xa if p not in xb]:
        md.append(f"| crossover at {bp} [rad/s] | {_g(xb.get(bp))} | {_g(xa.get(bp))} |")
    return md + [""]


def _worst_phase_margin(an: Analysis) -> tuple[float, str]:
    pm = [(abs(r.value), r.at or r.name.split(" ", 1)[-1]) for r in an.requirements if r.key == "phase_margin_deg"]
    return min(pm) if pm else (math.nan, "")


def summary_table(changes: Sequence[DesignChange]) -> list[str]:
    """Markdown lines: one row per design change, textbook -> shipped: requirements missed, the worst phase margin
    and where, Ms, the simultaneous disk margin at the inputs and the bandwidth."""
    md = ["| aircraft | controller | requirements missed | worst phase margin [deg] | Ms | simultaneous disk margin "
          "[dB] | bandwidth [rad/s] |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for ch in changes:
        b, a = ch.before, ch.after
        (pb, wb), (pa, wa) = _worst_phase_margin(b), _worst_phase_margin(a)
        pm_b = f"{_g(pb)} ({wb})" if b.stable else "unstable"
        md.append(f"| {ch.aircraft} | {ch.controller} | {len(b.failed())} -> {len(a.failed())} of "
                  f"{len(a.requirements)} | {pm_b} -> {_g(pa)} ({wa}) | {_g(b.Ms)} -> {_g(a.Ms)} | "
                  f"+-{_g(b.simultaneous.gain_db)} -> +-{_g(a.simultaneous.gain_db)} | "
                  f"{_g(b.bandwidth_rad_s)} -> {_g(a.bandwidth_rad_s)} |")  # fmt: skip
    return md


def design_changes_section(aircraft: Sequence[Aircraft], controllers: Sequence[str] = CONTROLLERS, *,
                           compute_delay: bool = True, heading: str = DESIGN_CHANGES_HEADING) -> list[str]:  # fmt: skip
    """Markdown lines of a report section: :func:`before_after_table` for every aircraft and controller (linear
    analyses only, about a second per design).

    Parameters
    ----------
    aircraft : sequence of Aircraft
        The aircraft.
    controllers : sequence of str
        Of :data:`CONTROLLERS`; others (the NMPC, a user's controller) are skipped with a note.
    compute_delay : bool
        As :func:`design_change`.
    heading : str
        The section's heading (a report names one per aircraft).
    """
    shown = [c for c in controllers if c in CONTROLLERS]
    skipped = [c for c in controllers if c not in CONTROLLERS]
    md = [f"### {heading}", "",
          "Each shipped design beside its textbook starting point (the PID's successive loop closure of the seeds; the "
          "LQR's and MPC's Bryson-rule weights, still designed on the servos and the delay), both analysed as `fwctl "
          f"analyze{' --compute-delay' if compute_delay else ''}` does at the cruise trim.", ""]  # fmt: skip
    if skipped:
        md += [f"Not compared (no textbook design of their own): {', '.join(skipped)}.", ""]
    changes = [design_change(ac, c, compute_delay=compute_delay) for ac in aircraft for c in shown]
    md += summary_table(changes) + [""]
    for ch in changes:
        md += before_after_table(ch)
    return md
