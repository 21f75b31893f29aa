"""``fwctl bench``: every performance figure of the toolkit, measured in one run with BLAS on one thread.

The sections are registered in :mod:`fwctl.bench.registry`, one module each: ``model``
(:mod:`fwctl.bench.model`: dynamics, RK4, 60 s of flight, trim, linearization), ``closed_loop``
(:mod:`fwctl.bench.closed_loop`: 60 s at 100 Hz with the PID: plant, controller and total per step, real-time
factor, against the shipped baseline and optionally another checkout), ``mpc`` (:mod:`fwctl.bench.mpc`: OSQP MPC
against its cvxpy twin, lon / lat / full at N = 10, 30, 50), ``ekf`` (:mod:`fwctl.bench.ekf`: predict + update per
IMU step), ``campaign`` (:mod:`fwctl.bench.campaign`: Monte-Carlo and comparison throughput on 1 and 2 local
workers), ``nmpc`` (:mod:`fwctl.bench.nmpc`: SQP-RTI preparation / feedback against the converged IPOPT NMPC on
closed-loop transients, both aircraft, wall or CPU time), ``gym`` (:mod:`fwctl.bench.gym`: the 100
fixed-wing-gym scenarios with the benchmark PID) and ``analysis`` (:mod:`fwctl.bench.analysis`: the linear
analysis of the three designs at one trim). Baselines measured on earlier code are data files in
``fwctl/bench/baselines/`` (:func:`fwctl.bench.closed_loop.load_baseline`).
"""

from fwctl.bench.registry import SECTIONS, BenchOptions, Section, format_bench, get_section, run_bench

__all__ = ["SECTIONS", "BenchOptions", "Section", "format_bench", "get_section", "run_bench"]
