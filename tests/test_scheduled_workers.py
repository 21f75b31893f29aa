"""``schedule_margins`` in its forked workers (issue 26's timing item) gives what it gives in one process.

The envelope analysis of ``fwctl analyze --envelope`` runs in two sets of forked workers (the fixed design's
analyses, and the gain table's points when the table is not cached; then the scheduled design's analyses) with the
caller's own analysis meanwhile in the parent (:func:`fwctl.studies.schedule_margins.schedule_margins`). Here, on the
Aerosonde's design grid (4 points) and its 3 midpoints: the workers' points equal the in-process ones to the last bit,
the PID table designed in the workers is the table :func:`fwctl.design.schedule_pid.design_table` designs (every
constant and gain), written to the disk cache, and ``meanwhile`` gets the two designs once.
"""

from __future__ import annotations

import numpy as np
import pytest

from fwctl.design import schedule_pid
from fwctl.design.pid_design import pid_design_for
from fwctl.design.registry import DEFAULT_DT, grid_trim
from fwctl.design.schedule import schedule_grid
from fwctl.design.schedule_pid import ScheduledPIDController, TableDesign, design_table
from fwctl.model.dynamics import Model
from fwctl.studies.schedule_margins import schedule_margins


def _run(ac, model, controller, workers):
    seen = []
    sm = schedule_margins(ac, controller, model=model, workers=workers, compute_delay=True,
                          meanwhile=lambda fixed, sched: seen.append((fixed, sched)))  # fmt: skip
    return sm, seen


def _same_points(a, b):
    assert [(p.va, p.altitude, p.design_point, p.midpoint) for p in a.points] == [
        (p.va, p.altitude, p.design_point, p.midpoint) for p in b.points
    ]
    for p, q in zip(a.points, b.points, strict=True):
        assert p.to_json() == q.to_json()
        assert p.fixed.as_dict() == q.fixed.as_dict() and p.scheduled.as_dict() == q.scheduled.as_dict()


def test_pid_table_designed_in_the_workers_is_the_in_process_one(aerosonde, isolated_table_cache, monkeypatch):
    model = Model(aerosonde)
    grid = schedule_grid(aerosonde)
    forked, seen = _run(aerosonde, model, "pid", 2)
    assert len(seen) == 1 and isinstance(seen[0][1], ScheduledPIDController)
    assert len(list(isolated_table_cache.glob("pid_table_*.pkl"))) == 1  # designed in the workers, then cached
    job = TableDesign(aerosonde, model, grid, DEFAULT_DT["pid"], pid_design_for(aerosonde), grid_trim)
    from_workers = job.cached()
    monkeypatch.setattr(schedule_pid, "_TABLES", {})
    monkeypatch.setattr(schedule_pid, "_POINTS", {})
    here = design_table(aerosonde, model, grid, DEFAULT_DT["pid"], pid_design_for(aerosonde), grid_trim, cache=False)
    np.testing.assert_array_equal(from_workers.table(), here.table())
    for p, q in zip(from_workers.points, here.points, strict=True):
        assert p.gains == q.gains and p.constants == q.constants and p.changes == q.changes
    alone, seen1 = _run(aerosonde, model, "pid", 1)  # one process, the table read back
    assert len(seen1) == 1
    _same_points(forked, alone)
    assert forked.to_json() == alone.to_json() and len(forked.points) == 7


@pytest.mark.parametrize("controller", ["lqr", "mpc"])
def test_linear_designs_in_the_workers_equal_one_process(aerosonde, controller):
    model = Model(aerosonde)
    forked, seen = _run(aerosonde, model, controller, 2)
    alone, _ = _run(aerosonde, model, controller, 1)
    assert len(seen) == 1 and seen[0][1] is not None
    _same_points(forked, alone)
    assert forked.to_json() == alone.to_json()
