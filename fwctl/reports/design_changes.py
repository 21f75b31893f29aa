"""What the shipped designs moved, rendered: :func:`before_after_table` renders one
:class:`~fwctl.studies.design_changes.DesignChange` as Markdown (the requirement table, then the closed-loop figures);
:func:`summary_table` gives one row per design; :func:`design_changes_section` is the section a report adds for a set
of aircraft and controllers (the summary, then each table).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from fwctl.design.analysis.report import Analysis
from fwctl.model.params import Aircraft
from fwctl.studies.design_changes import CONTROLLERS, DesignChange, design_change

__all__ = ["DESIGN_CHANGES_HEADING", "before_after_table", "design_changes_section", "summary_table"]

#: The section's default heading.
DESIGN_CHANGES_HEADING = "what the designs moved (textbook -> shipped)"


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
