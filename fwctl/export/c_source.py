"""Pieces shared by the exports that write constant data as C99 source (:mod:`fwctl.export.mpc`,
:mod:`fwctl.export.nmpc`): numbers and arrays as initializers, and a generated function under its C name."""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["MAKEFILE_LIBRARIES", "c_array", "c_ints", "c_number", "renamed"]

#: The end of every export's Makefile: the static and the shared library of ``$(OBJ)``, and ``clean``.
MAKEFILE_LIBRARIES = """libfwctl_controller.a: $(OBJ)
\tar rcs $@ $(OBJ)

libfwctl_controller.so: $(OBJ)
\t$(CC) -shared -o $@ $(OBJ) -lm

clean:
\trm -f $(OBJ) libfwctl_controller.a libfwctl_controller.so

.PHONY: all clean
"""


def c_number(v: float) -> str:
    """A double as C99 source: 17 significant digits (exact round trip), ``0`` for zero, ``INFINITY`` for an infinite
    bound.

    Raises
    ------
    ValueError
        On a NaN (a design constant that is not a number).
    """
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    if math.isnan(v):
        raise ValueError("a NaN in the controller's constants")
    return "0" if v == 0.0 else f"{v:.17g}"


def c_array(values: Any, per_line: int = 6) -> str:
    """The entries of ``values`` (flattened, row-major) as a C initializer list (``0`` for an empty one)."""
    vals = [c_number(float(v)) for v in np.ravel(values)] or ["0"]
    return ",\n    ".join(", ".join(vals[i : i + per_line]) for i in range(0, len(vals), per_line))


def c_ints(values: Any, per_line: int = 16) -> str:
    """Integers as a C initializer list (``0`` for an empty one)."""
    vals = [str(int(v)) for v in np.ravel(values)] or ["0"]
    return ",\n    ".join(", ".join(vals[i : i + per_line]) for i in range(0, len(vals), per_line))


def renamed(fn: ca.Function, name: str) -> ca.Function:
    """``fn`` as a function named ``name`` (its C symbol): the same expression (SX), or a call of ``fn`` (MX)."""
    args = fn.sx_in() if fn.is_a("SXFunction") else fn.mx_in()
    return ca.Function(name, args, fn.call(args), fn.name_in(), fn.name_out())
