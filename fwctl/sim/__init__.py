"""Simulation: integration, scenarios, closed-loop harness, metrics and saved runs (campaigns: :mod:`fwctl.studies`).

``fwctl.sim.load_run(path)`` reads a saved run (``fwctl simulate --save``, ``compare``, ``montecarlo``)
back into a :class:`~fwctl.sim.harness.Trajectory`; ``fwctl.sim.save_run`` writes one.
"""

from __future__ import annotations

from typing import Any

__all__ = ["load_run", "save_run"]


def __getattr__(name: str) -> Any:
    # Lazy: importing fwctl.sim (e.g. for fwctl.sim.scenario) must not import the harness.
    if name in __all__:
        from fwctl.sim import runs

        return getattr(runs, name)
    raise AttributeError(f"module 'fwctl.sim' has no attribute {name!r}")
