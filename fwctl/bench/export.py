"""``fwctl bench --sections export``: the step of each exported C controller, timed in C.

Each controller is exported (:func:`fwctl.export.export_controller`) and built, the observations and references
of a closed-loop run of the library itself (the standard climbing turn, 30 s; the same run as its Python twin's,
``tests/test_export*.py``) are written to a file, and a small C driver linked against the static library replays
them through ``fwctl_step`` from ``fwctl_reset``, so that it repeats that run step for step, timing every call with
``clock_gettime(CLOCK_MONOTONIC)`` (about 20 ns of the figure is the clock itself): median and p99 over the run,
best of three replays. The targets of issue 27: PID <= 0.5 us, LQR <= 1 us, MPC <= 60 us, NMPC <= 300 us (the whole
SQP-RTI sample: feedback and the next preparation, both inside ``fwctl_step``).

(A replay of the Python twin's observations would not do for the MPC: fed observations that its own commands do
not move, the controller's internal loop -- the servo prediction and the previous input -- amplifies round-off by
about 1.14 a sample on the Cessna's climbing turn, and the replay leaves the run it was recorded on.)
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.bench.registry import Section

__all__ = ["SECTION", "bench_export", "format_export"]

TARGET_US = {"pid": 0.5, "lqr": 1.0, "mpc": 60.0, "nmpc": 300.0}
#: DAQP's flags for the MPC's second build (``build = "native"``, not with ``--quick``): the export's default ones
#: (those of the daqp wheel) for this processor's instruction set. The default build is portable.
NATIVE_DAQP_CFLAGS = "-O3 -fassociative-math -fno-signed-zeros -fno-trapping-math -funroll-loops -march=native"
#: The second build's make variables per controller: the QP solver's sources for this processor (DAQP's for the MPC,
#: OSQP's for the NMPC).
NATIVE_BUILD = {"mpc": f"DAQP_CFLAGS={NATIVE_DAQP_CFLAGS}", "nmpc": "OSQP_CFLAGS=-O3 -march=native"}

_DRIVER = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fwctl_controller.h"
static int cmp(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y); }
int main(int argc, char **argv) {
    FILE *f = fopen(argv[1], "rb");
    long n = atol(argv[2]), k;
    double *yr = malloc(sizeof(double) * n * (FWCTL_NY + FWCTL_NR)), *dt = malloc(sizeof(double) * n);
    double u[FWCTL_NU], best_med = 1e30, best_p99 = 1e30;
    int rep;
    if (!f || fread(yr, sizeof(double), n * (FWCTL_NY + FWCTL_NR), f) != (size_t)(n * (FWCTL_NY + FWCTL_NR)))
        return 3;
    fwctl_init();
    for (rep = 0; rep < 3; ++rep) {
        fwctl_reset(0.0);
        for (k = 0; k < n; ++k) {
            struct timespec a, b;
            const double *y = yr + k * (FWCTL_NY + FWCTL_NR);
            clock_gettime(CLOCK_MONOTONIC, &a);
            if (fwctl_step(k * FWCTL_DT, y, y + FWCTL_NY, u) < 0) return 4;
            clock_gettime(CLOCK_MONOTONIC, &b);
            dt[k] = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
        }
        qsort(dt, n, sizeof(double), cmp);
        if (dt[n / 2] < best_med) best_med = dt[n / 2];
        if (dt[(long)(0.99 * (n - 1))] < best_p99) best_p99 = dt[(long)(0.99 * (n - 1))];
    }
    printf("%.6e %.6e %.3f\n", best_med, best_p99, u[0]);
    return 0;
}
"""


class _Recorder:
    """Wraps a controller, keeping the observations and references it is given."""

    def __init__(self, ctrl: Any) -> None:
        self.ctrl, self.dt, self.name, self.rows = ctrl, ctrl.dt, ctrl.name, []

    def reset(self, t0: float = 0.0) -> None:
        self.ctrl.reset(t0)

    def step(self, t: float, y: Any, ref: Any) -> Any:
        self.rows.append(np.concatenate([np.asarray(y, dtype=float), np.asarray(ref, dtype=float)]))
        return self.ctrl.step(t, y, ref)

    def stats(self) -> dict[str, Any]:
        return self.ctrl.stats()


def bench_export(quick: bool = False, controllers: tuple[str, ...] = ("pid", "lqr", "mpc", "nmpc")
                 ) -> list[dict[str, Any]]:  # fmt: skip
    """Per aircraft and controller: export + build time [s] and the C step's median and p99 [s]."""
    from fwctl.design.c_library import CLibraryController, build_library
    from fwctl.export import export_controller
    from fwctl.model.params import load_aircraft
    from fwctl.sim.harness import run
    from fwctl.sim.scenario import standard_scenario

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return []
    rows = []
    with tempfile.TemporaryDirectory(prefix="fwctl_bench_export_") as tmp:
        for aircraft in ("aerosonde", "cessna172"):
            ac = load_aircraft(aircraft)
            sc = standard_scenario("climbing-turn", ac, duration=10.0 if quick else 30.0)
            for name in controllers:
                d = Path(tmp) / f"{aircraft}_{name}"
                t0 = time.perf_counter()
                export_controller(aircraft, name, d)
                build_library(d)
                t_build = time.perf_counter() - t0
                rec = _Recorder(CLibraryController(d))
                run(sc, rec)
                data = d / "yr.bin"
                np.asarray(rec.rows, dtype="<f8").tofile(data)
                drv, src = d / "bench_driver", d / "bench_driver.c"
                src.write_text(_DRIVER)
                builds = [("default", t_build)]
                if name in NATIVE_BUILD and not quick:  # the QP solver built for this processor (make ..._CFLAGS=)
                    builds.append(("native", 0.0))
                for build, t_b in builds:
                    if build == "native":
                        t1 = time.perf_counter()
                        subprocess.run(["make", "-s", "-C", str(d), "clean"], check=True, capture_output=True)
                        subprocess.run(["make", "-s", "-j2", "-C", str(d), NATIVE_BUILD[name]],
                                       check=True, capture_output=True)  # fmt: skip
                        t_b = time.perf_counter() - t1
                    lib = str(d / "libfwctl_controller.a")
                    subprocess.run([cc, "-std=c99", "-O2", f"-I{d}", str(src), lib, "-lm", "-o", str(drv)], check=True)
                    out = subprocess.run([str(drv), str(data), str(len(rec.rows))], capture_output=True, text=True,
                                         check=True).stdout.split()  # fmt: skip
                    rows.append({"aircraft": aircraft, "controller": name, "build": build, "steps": len(rec.rows),
                                 "export_build_s": t_b, "step_median_s": float(out[0]), "step_p99_s": float(out[1]),
                                 "target_median_s": TARGET_US[name] * 1e-6})  # fmt: skip
    return rows


def format_export(rows: list[dict[str, Any]]) -> list[str]:
    """Lines of the section's table."""
    lines = ["exported C controllers (fwctl_step timed in C over a 30 s climbing turn; export + build; native: the QP "
             "solver (mpc DAQP, nmpc OSQP) built with -march=native, rebuild time):"]  # fmt: skip
    for r in rows:
        tag = r["controller"] + (" native" if r.get("build") == "native" else "")
        lines.append(f"  {r['aircraft']:10s} {tag:10s} median {r['step_median_s'] * 1e6:7.3f} us, p99 "
                     f"{r['step_p99_s'] * 1e6:7.3f} us (target {r['target_median_s'] * 1e6:g} us); export + build "
                     f"{r['export_build_s']:.1f} s")  # fmt: skip
    return lines


SECTION = Section("export", "the exported C controllers' fwctl_step timed in C (both aircraft), export + build time",
                  lambda o: bench_export(o.quick), format_export)  # fmt: skip
