"""Campaign task functions for tests/test_campaign.py.

They live in an importable module (not in the test file) so that Dask worker processes, which unpickle tasks
by reference, can import them: the test puts this directory on the workers' PYTHONPATH.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from fwctl.studies.campaign_run import RunSpec


def expected_result(spec: RunSpec) -> dict[str, Any]:
    """The result every task below returns on success, computed from the spec alone."""
    gain = float(spec.params.get("gain", 1.0))
    return {
        "controllers": {
            "pid": {"err": gain * (spec.seed % 1000) / 1000.0, "diverged": False},
            "lqr": {"err": gain * (spec.seed % 777) / 777.0, "diverged": spec.seed % 5 == 0},
        }
    }


def _mark(spec: RunSpec, suffix: str) -> None:
    marker_dir = spec.params.get("marker_dir")
    if marker_dir:
        (Path(marker_dir) / f"{spec.run_id}.{os.getpid()}.{suffix}").touch()


def sleepy_task(spec: RunSpec) -> dict[str, Any]:
    """Touch a start marker (if ``marker_dir``), sleep ``sleep_s`` seconds, return :func:`expected_result`."""
    _mark(spec, "start")
    time.sleep(float(spec.params.get("sleep_s", 0.05)))
    return expected_result(spec)


def failing_task(spec: RunSpec) -> dict[str, Any]:
    """Raise ``ValueError`` for specs with ``params["fail"]``; otherwise behave like :func:`sleepy_task`."""
    if spec.params.get("fail"):
        raise ValueError(f"bad draw {spec.run_id}")
    return sleepy_task(spec)


def flaky_task(spec: RunSpec) -> dict[str, Any]:
    """Fail the first attempt of each run (tracked by a file in ``marker_dir``), succeed afterwards."""
    tried = Path(spec.params["marker_dir"]) / f"{spec.run_id}.tried"
    if not tried.exists():
        tried.touch()
        raise RuntimeError(f"transient failure of {spec.run_id}")
    return expected_result(spec)


def crashing_task(spec: RunSpec) -> dict[str, Any]:
    """Kill the whole worker process (as a segfault or the OOM killer would) for specs with ``params["crash"]``."""
    if spec.params.get("crash"):
        os._exit(13)
    return sleepy_task(spec)
