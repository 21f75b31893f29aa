"""The textbook -> shipped design table of the reports (computed by fwctl.studies.design_changes, rendered by
fwctl.reports.design_changes): linear analyses only.

Reference values: the issue's own measurements of the textbook Aerosonde PID (phase margin 17 deg at delta_e and
8 deg at theta_c without servos; with the servos and the delay they are lower still, 11.6 and 5.8 deg) and the
shipped designs passing every requirement (tests/test_shipped_designs.py, tests/test_pid_closed_loop.py).
"""

from __future__ import annotations

import pytest
from conftest import shipped_aircraft

from fwctl.design.linear_settings import BrysonWeights
from fwctl.design.pid_design import pid_design_for
from fwctl.design.registry import linear_weights
from fwctl.reports.design_changes import before_after_table, design_changes_section, summary_table
from fwctl.studies.design_changes import design_change, textbook_aircraft


@pytest.fixture(scope="module")
def aerosonde():
    return shipped_aircraft("aerosonde")


@pytest.fixture(scope="module")
def pid_change(aerosonde):
    return design_change(aerosonde, "pid")


def test_the_textbook_designs_are_the_seeds_and_the_bryson_defaults(aerosonde):
    assert pid_design_for(textbook_aircraft(aerosonde, "pid")).method == "textbook"
    assert pid_design_for(aerosonde).method == "closed-loop"
    tb = textbook_aircraft(aerosonde, "lqr")
    assert linear_weights(tb, "lqr", 25.0) == BrysonWeights.for_airspeed(25.0)
    assert linear_weights(aerosonde, "lqr", 25.0) != BrysonWeights.for_airspeed(25.0)  # the file sets delta_r
    assert tb.design.mpc == aerosonde.design.mpc  # only the one controller's table is replaced
    with pytest.raises(ValueError, match="no textbook design for controller 'nmpc'"):
        textbook_aircraft(aerosonde, "nmpc")


def test_the_aerosonde_pid_moved_from_failing_to_passing(pid_change):
    before = {r.name: r for r in pid_change.before.requirements}
    assert not before["phase_margin_deg delta_e"].passed and abs(before["phase_margin_deg delta_e"].value) < 17.0
    assert not before["phase_margin_deg theta_c"].passed and abs(before["phase_margin_deg theta_c"].value) < 8.3
    assert pid_change.before.Ms > 2.0
    assert pid_change.after.failed() == [] and pid_change.after.Ms <= 2.0
    assert pid_change.parameters[0] == ("method", "textbook", "closed-loop", "")
    assert ("wn_V", 0.5, 1.0, "rad/s") in pid_change.parameters  # the file's choice beside PIDDesign's default


def test_the_table_has_every_requirement_of_either_design(pid_change):
    md = before_after_table(pid_change)
    text = "\n".join(md)
    rows = [ln for ln in md if ln.startswith("| ") and " | " in ln and ln.count("|") == 8]
    names = {r.name for r in pid_change.before.requirements} | {r.name for r in pid_change.after.requirements}
    assert {ln.split(" | ")[0][2:] for ln in rows} - {"requirement"} == names
    n_before = len(pid_change.before.failed())
    assert f"Requirements missed: textbook {n_before} of {len(pid_change.before.requirements)}, shipped 0 of" in text
    assert "| phase_margin_deg delta_e | 45 | deg |" in text and "**fail**" in text
    assert "| crossover at theta_c [rad/s] |" in text and "| Ms / Mt |" in text


def test_the_section_names_what_it_skips(aerosonde):
    md = design_changes_section([aerosonde], ("lqr", "nmpc"))
    text = "\n".join(md)
    assert "#### aerosonde lqr: textbook -> shipped" in text and "#### aerosonde nmpc" not in text
    assert "Not compared (no textbook design of their own): nmpc." in text
    assert "Settings that moved: delta_r 0.2 -> 0.121 rad; sideslip 0.05 -> 0.1 rad." in text  # fwctl tune --rederive
    assert "| aerosonde | lqr | 0 -> 0 of 20 | " in text  # the summary row, before the table


def test_the_summary_row_says_what_moved(pid_change):
    (row,) = summary_table([pid_change])[2:]
    cells = [c.strip() for c in row.strip("|").split("|")]
    n = len(pid_change.after.requirements)
    assert cells[:3] == ["aerosonde", "pid", f"{len(pid_change.before.failed())} -> 0 of {n}"]
    assert cells[3].startswith("5.82 (theta_c) -> ")  # the textbook's worst loop, the theta_c
    assert cells[4] == f"{pid_change.before.Ms:.3g} -> {pid_change.after.Ms:.3g}"
