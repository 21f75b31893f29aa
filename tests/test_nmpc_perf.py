"""Performance gate of the NMPC: SQP-RTI against the converged IPOPT NMPC, as a ratio measured in the same run.

Both controllers fly the same closed-loop transient one after the other (Aerosonde course step, 2.5 s,
N = 10 to keep IPOPT affordable in the test suite).
"""

from __future__ import annotations

import numpy as np
import pytest

from fwctl.bench.nmpc import transient_timings

pytestmark = pytest.mark.perf


def test_rti_is_much_faster_than_converged_ipopt():
    t = transient_timings("aerosonde", ("course-step",), duration=2.5, t_ipopt=2.5, N=10)
    assert not t["diverged"] and t["fallbacks"] == 0
    rti, ipopt = float(np.median(t["total"])), float(np.median(t["ipopt"]))
    # measured ~60-120x at N = 10 (IPOPT on CasADi's SX virtual machine, exact Hessian, tol 1e-8); the
    # issue's target is 20x at N = 20, the gate asks for 10x to stay robust on a loaded machine
    assert ipopt / rti >= 10.0, f"RTI {rti * 1e3:.3f} ms vs IPOPT {ipopt * 1e3:.1f} ms"
    assert float(np.median(t["iters"])) <= 25
