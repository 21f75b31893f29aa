"""What the software-in-the-loop tests of the exported MPC and NMPC share (tests/test_export_mpc.py,
tests/test_export_nmpc.py): the C compiler, the exports built once per aircraft with their cost, the fault-injection
rebuild and the largest difference of two recordings."""

from __future__ import annotations

import resource
import shutil
import subprocess
import time

import numpy as np
import pytest

from fwctl.export import build, export_controller

#: The system C compiler the tests build programs with (None: none here).
CC = shutil.which("cc") or shutil.which("gcc")
#: Skip a module where no export can be built.
NEEDS_CC = pytest.mark.skipif(CC is None or shutil.which("make") is None,
                              reason="no C compiler or make: the export cannot be built here")  # fmt: skip


def cpu_seconds() -> float:
    """CPU time of this process and its finished children (the compiler) [s]."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def built_exports(tmp_path_factory, controller: str, aircraft: tuple[str, ...]) -> dict:
    """aircraft -> (folder, (wall, CPU) seconds for export + build) of ``controller``'s export."""
    out = {}
    for ac in aircraft:
        d = tmp_path_factory.mktemp(f"{ac}_{controller}")
        t0, c0 = time.perf_counter(), cpu_seconds()
        export_controller(ac, controller, d)
        build(d)
        out[ac] = (d, (time.perf_counter() - t0, cpu_seconds() - c0))
    return out


def max_diff(a, b) -> float:
    """The largest absolute difference of two recordings of the same shape (0 for empty ones)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b), initial=0.0))


def faulty_build(src, dest) -> None:
    """A copy of the built export ``src`` in ``dest`` rebuilt with the C fault injection: solves 60-99 of every 100
    count as failed (``-DFWCTL_QP_FAIL_PERIOD=100 -DFWCTL_QP_FAIL_FROM=60``)."""
    shutil.copytree(src, dest)
    for f in ("libfwctl_controller.so", "libfwctl_controller.a", "fwctl_controller.o"):
        (dest / f).unlink()
    subprocess.run(["make", "-s", "-C", str(dest), "CFLAGS=-O2 -DFWCTL_QP_FAIL_PERIOD=100 -DFWCTL_QP_FAIL_FROM=60"],
                   check=True)  # fmt: skip
