"""Compile CasADi functions to C shared libraries, cached on disk: see :mod:`fwctl.model.compile`.

The helper lives with the model (the bottom layer) so that every package that compiles CasADi functions
(the EKF here, the plant, the nonlinear MPC in :mod:`fwctl.design`) shares one cache; this module re-exports
it under its former name.
"""

from __future__ import annotations

from fwctl.model.compile import CompileError, cache_dir, compile_functions, compiler

__all__ = ["CompileError", "cache_dir", "compile_functions", "compiler"]
