"""What the software-in-the-loop tests of the exported MPC and NMPC share (tests/test_export_mpc.py,
tests/test_export_nmpc.py): the C compiler, the exports built once per aircraft with their cost, the fault-injection
rebuild, the largest difference of two recordings and the replay of a controller's inputs through its twin."""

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


class Recorded:
    """A controller flown by the harness that records every call: ``resets`` (t0) and ``calls`` (t, y, ref, u).

    Only the :class:`~fwctl.design.protocol.Controller` protocol is forwarded (``dt``, ``name``, ``reset``, ``step``,
    ``stats``): no ``step_into``, so that every command goes through :meth:`step` and is recorded.
    """

    def __init__(self, ctrl) -> None:
        self.ctrl, self.dt, self.name = ctrl, ctrl.dt, getattr(ctrl, "name", type(ctrl).__name__)
        self.resets: list[float] = []
        self.calls: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []

    def reset(self, t0: float = 0.0) -> None:
        self.resets.append(float(t0))
        self.ctrl.reset(t0)

    def step(self, t, y, ref):
        u = np.array(self.ctrl.step(t, y, ref), dtype=float)
        self.calls.append((float(t), np.array(y, dtype=float), np.array(ref, dtype=float), u.copy()))
        return u

    def stats(self) -> dict:
        return self.ctrl.stats()


def replayed(rec: Recorded, twin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Feed ``twin`` the observations and references ``rec``'s controller got, in the same calls (resets included):
    the sample times [s], the recorded commands and the twin's, shape (n, NU) each. The twin's own commands are
    not fed back: the comparison measures the controllers, not the closed loop's amplification of their
    differences."""
    assert len(rec.resets) == 1, rec.resets  # one run
    twin.reset(rec.resets[0])
    t = np.array([c[0] for c in rec.calls])
    u_rec = np.array([c[3] for c in rec.calls])
    u_twin = np.array([np.array(twin.step(c[0], c[1], c[2]), dtype=float) for c in rec.calls])
    return t, u_rec, u_twin


def faulty_build(src, dest) -> None:
    """A copy of the built export ``src`` in ``dest`` rebuilt with the C fault injection: solves 60-99 of every 100
    count as failed (``-DFWCTL_QP_FAIL_PERIOD=100 -DFWCTL_QP_FAIL_FROM=60``)."""
    shutil.copytree(src, dest)
    for f in ("libfwctl_controller.so", "libfwctl_controller.a", "fwctl_controller.o"):
        (dest / f).unlink()
    subprocess.run(["make", "-s", "-C", str(dest), "CFLAGS=-O2 -DFWCTL_QP_FAIL_PERIOD=100 -DFWCTL_QP_FAIL_FROM=60"],
                   check=True)  # fmt: skip


def climb_from_trim(sc) -> tuple[np.ndarray, np.ndarray]:
    """The observation at ``sc``'s trim and a reference 10 m above it (``Obs``, ``Ref`` order)."""
    from fwctl.design.linear_common import trim_air_data

    x0 = np.asarray(sc.trim.x, dtype=float)
    air = trim_air_data(x0)
    y = np.concatenate([x0, [air["va"], air["alpha"], air["beta"], air["chi"]]])
    return y, np.array([sc.trim.altitude + 10.0, 0.0, sc.trim.Va, 0.0])


def c_program_steps(d, tmp_path, y, r, steps: int = 3) -> tuple[list[float], int | None, int | None]:
    """Link a few lines of C against the static library in ``d`` and run ``fwctl_init``, ``fwctl_reset(0)`` and
    ``steps`` calls of ``fwctl_step`` from (``y``, ``r``): the last command, and the allocations counted in
    ``fwctl_init`` and in reset + steps (GNU ld ``--wrap`` of malloc/calloc/realloc; both None off Linux)."""
    import platform

    wrap = platform.system() == "Linux"
    prog = tmp_path / "main.c"
    prog.write_text(f"""#include <stdio.h>
#include <stdlib.h>
#include "fwctl_controller.h"
static long n_alloc;
static int counting;
#if {int(wrap)}
void *__real_malloc(size_t n);
void *__real_calloc(size_t k, size_t n);
void *__real_realloc(void *p, size_t n);
void *__wrap_malloc(size_t n) {{ n_alloc += counting; return __real_malloc(n); }}
void *__wrap_calloc(size_t k, size_t n) {{ n_alloc += counting; return __real_calloc(k, n); }}
void *__wrap_realloc(void *p, size_t n) {{ n_alloc += counting; return __real_realloc(p, n); }}
#endif
int main(void) {{
    double y[FWCTL_NY] = {{{", ".join(f"{v:.17g}" for v in y)}}};
    double r[FWCTL_NR] = {{{", ".join(f"{v:.17g}" for v in r)}}};
    double u[FWCTL_NU];
    int i, k, rc = 0;
    long at_init;
    counting = 1;
    fwctl_init();
    at_init = n_alloc;
    n_alloc = 0;
    fwctl_reset(0.0);
    for (k = 0; k < {int(steps)}; ++k) rc |= fwctl_step(k * FWCTL_DT, y, r, u);
    counting = 0;
    for (i = 0; i < FWCTL_NU; ++i) printf("%.17g\\n", u[i]);
    printf("%ld %ld\\n", at_init, n_alloc);
    return rc;
}}
""")
    exe = tmp_path / "main"
    flags = ["-Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc"] if wrap else []
    subprocess.run([CC, "-std=c99", f"-I{d}", str(prog), str(d / "libfwctl_controller.a"), "-lm", *flags, "-o",
                    str(exe)], check=True)  # fmt: skip
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    u = [float(v) for v in out[:-2]]
    return (u, int(out[-2]), int(out[-1])) if wrap else (u, None, None)
