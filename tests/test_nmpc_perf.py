"""Performance gate of the NMPC: SQP-RTI against the converged IPOPT NMPC, as a ratio measured in the same run.

Both controllers fly the same closed-loop transient one after the other (Aerosonde course step, 2.5 s,
N = 10 to keep IPOPT affordable in the test suite), through the ``fwctl bench --sections nmpc`` code.
"""

from __future__ import annotations

import pytest

from fwctl.bench.nmpc import nmpc_rows

pytestmark = pytest.mark.perf

FIELDS = {"aircraft", "N", "rti_prep_median_s", "rti_feedback_median_s", "rti_total_median_s", "rti_total_p99_s",
          "ipopt_median_s", "ratio", "qp_iters_median", "fallbacks"}


def test_rti_is_much_faster_than_converged_ipopt():
    (row,) = nmpc_rows(("aerosonde",), N=10, scenarios=("course-step",), duration=2.5, t_ipopt=2.5)
    assert set(row) == FIELDS  # the bench section's JSON contract
    assert row["fallbacks"] == 0
    assert row["rti_prep_median_s"] + row["rti_feedback_median_s"] <= 1.5 * row["rti_total_median_s"]
    # measured 139x at N = 10 in wall time at a load average of ~5 (RTI 0.42 ms, IPOPT 58 ms: exact Hessian
    # on CasADi's SX virtual machine, tol 1e-8); in CPU time the N = 20 ratio was 58-60x. The target
    # is 20x at N = 20; the gate asks for 10x to stay robust on a loaded machine
    assert row["ratio"] >= 10.0, row
    assert row["qp_iters_median"] <= 25
