"""Performance gate of the NMPC: SQP-RTI against the converged IPOPT NMPC, as a ratio measured in the same run.

Both controllers fly the same closed-loop transient one after the other (Aerosonde course step, 2.5 s,
N = 10 to keep IPOPT affordable), through the ``fwctl bench --sections nmpc`` code, every phase timed in process
CPU time (what other processes on a shared machine disturb least). It costs ~15 s (IPOPT's solves), so it is
marked ``perf`` and ``slow`` and left out of the default suite (``addopts`` deselects ``perf and slow``); run it
with ``python -m pytest -m perf``.
"""

from __future__ import annotations

import pytest

from fwctl.bench.nmpc import cpu_clock, nmpc_rows

pytestmark = [pytest.mark.perf, pytest.mark.slow]

FIELDS = {"aircraft", "N", "rti_prep_median_s", "rti_feedback_median_s", "rti_total_median_s", "rti_total_p99_s",
          "ipopt_median_s", "ratio", "qp_iters_median", "fallbacks"}


def test_rti_is_much_faster_than_converged_ipopt():
    with cpu_clock():
        (row,) = nmpc_rows(("aerosonde",), N=10, scenarios=("course-step",), duration=2.5, t_ipopt=2.5)
    assert set(row) == FIELDS  # the bench section's JSON contract
    assert row["fallbacks"] == 0
    assert row["rti_total_median_s"] > 0 and row["rti_total_p99_s"] >= row["rti_total_median_s"]
    # measured 139x at N = 10 in wall time at a load average of ~5 (RTI 0.42 ms, IPOPT 58 ms: exact Hessian
    # on CasADi's SX virtual machine, tol 1e-8); in CPU time the N = 20 ratio was 58-60x. The target
    # is 20x at N = 20; the gate asks for 10x, a margin no load on a shared machine moves a CPU-time ratio by
    assert row["ratio"] >= 10.0, row
    assert row["qp_iters_median"] <= 25
