"""A controller exported as C (``fwctl export``) flown as a :class:`~fwctl.design.protocol.Controller` (ctypes).

``--controller c:DIR`` (``simulate``, ``compare``, ``montecarlo``) names the folder an export wrote: its
``export.json`` gives the sample time and the aircraft, its shared library ``libfwctl_controller.so`` the step
(built with the folder's Makefile, or the C compiler directly, when it is not there yet). The library keeps its
state in static memory, so each :class:`CLibraryController` loads its own copy of the shared library (a private
temporary file): two controllers of one export in one process do not share their state.

The C API (:data:`API`) is the C form of the Controller protocol: ``fwctl_init()``, ``fwctl_reset(t0)`` and
``fwctl_step(t, y, r, u)``, returning 0 on a normal step, > 0 when a fallback was used (the MPC's: 1 the shifted
last plan, 2 the unconstrained first move; counted in ``stats()["fallbacks"]``) and -1 on a non-finite input (the
Python controllers raise ``ValueError`` there; so does this one).
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fwctl.model.state import NOBS, NU

__all__ = ["API", "EXPORT_FORMAT", "LIBRARY", "CLibraryController", "build_library", "c_library_factory",
           "is_c_library_spec"]  # fmt: skip

FloatArray = NDArray[np.float64]
#: Version of the export folder's layout (``export.json`` ``format``).
EXPORT_FORMAT = 1
#: The shared library an export builds.
LIBRARY = "libfwctl_controller.so"
#: The C API of an exported controller.
API: dict[str, str] = {
    "init": "void fwctl_init(void)",
    "reset": "void fwctl_reset(double t0)",
    "step": "int fwctl_step(double t, const double *y, const double *r, double *u)",
}
_PREFIX = "c:"
_JOBS = 2  # parallel compiler jobs of the build (the MPC export compiles DAQP's eleven sources)


def is_c_library_spec(name: str) -> bool:
    """Whether a controller name is ``c:DIR`` (an exported C library)."""
    return name.startswith(_PREFIX)


def build_library(directory: Path, cc: str | None = None) -> Path:
    """Build ``directory``'s library: ``make`` with its Makefile, or the C compiler directly when there is no ``make``.

    Raises
    ------
    RuntimeError
        No C compiler, or the build failed (the compiler's message).
    """
    directory = Path(directory)
    env = dict(os.environ)
    compiler = cc or env.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if compiler is None:
        raise RuntimeError("no C compiler found ($CC, cc, gcc, clang) to build the exported controller")
    env["CC"] = compiler
    make = shutil.which("make")
    if make is not None and (directory / "Makefile").is_file():
        cmd = [make, "-s", f"-j{_JOBS}", "-C", str(directory)]
    else:  # the sources and include folders export.json lists (the PID / LQR exports: the two files)
        lib = _library_files(directory)
        sources = lib.get("sources", ["fwctl_controller.c", "fwctl_law.c"])
        cmd = [compiler, "-std=c99", "-O2", "-fPIC", "-shared", "-o", str(directory / LIBRARY),
               *(f"-I{directory / d}" for d in lib.get("include_dirs", [])),
               *(str(directory / f) for f in sources), "-lm"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"building {directory} failed:\n{(proc.stderr or proc.stdout)[-2000:]}")
    return directory / LIBRARY


def _library_files(directory: Path) -> dict[str, Any]:
    """The ``library`` table of ``export.json`` (``{}`` without one)."""
    path = Path(directory) / "export.json"
    if not path.is_file():
        return {}
    lib = json.loads(path.read_text()).get("library", {})
    return lib if isinstance(lib, dict) else {}


def read_manifest(directory: Path) -> dict[str, Any]:
    """``export.json`` of an export folder.

    Raises
    ------
    ValueError
        If the folder has no ``export.json`` or it is not an fwctl export of a known format.
    """
    path = Path(directory) / "export.json"
    if not path.is_file():
        raise ValueError(f"{directory} is not an fwctl export (no export.json): write one with fwctl export")
    doc = json.loads(path.read_text())
    if doc.get("format") != EXPORT_FORMAT or "sample_time_s" not in doc:
        raise ValueError(f"{path}: not an fwctl export of format {EXPORT_FORMAT}")
    return doc


class CLibraryController:
    """An exported C controller, loaded with ctypes (Controller protocol, ``name = "c:<controller>"``).

    Parameters
    ----------
    directory : path-like
        The export folder (``fwctl export --out DIR``); the library is built if it is missing.

    Raises
    ------
    ValueError
        Not an export folder.
    RuntimeError
        The library could not be built or loaded.
    """

    def __init__(self, directory: Path | str) -> None:
        self.directory = Path(directory).resolve()
        self.manifest = read_manifest(self.directory)
        self.dt = float(self.manifest["sample_time_s"])
        self.aircraft = str(self.manifest["aircraft"])
        self.name = f"c:{self.manifest['controller']}"
        lib = self.directory / LIBRARY
        if not lib.is_file():
            build_library(self.directory)
        self._tmp = tempfile.TemporaryDirectory(prefix="fwctl_sil_")
        private = Path(self._tmp.name) / LIBRARY
        shutil.copyfile(lib, private)  # a private copy: its own static state
        try:
            self._lib = ctypes.CDLL(str(private))
        except OSError as exc:
            raise RuntimeError(f"cannot load {lib}: {exc}") from None
        self._lib.fwctl_init.argtypes, self._lib.fwctl_init.restype = [], None
        self._lib.fwctl_reset.argtypes, self._lib.fwctl_reset.restype = [ctypes.c_double], None
        step = self._lib.fwctl_step
        step.argtypes = [ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        step.restype = ctypes.c_int
        self._step = step
        self._u = np.zeros(NU)
        self._u_ptr = self._u.ctypes.data
        self._lib.fwctl_init()
        self.steps = 0
        self.fallbacks = 0

    def __getstate__(self) -> dict[str, Any]:
        """The folder only: a copy (another process, a deepcopy) loads its own library, freshly initialized."""
        return {"directory": str(self.directory)}

    def __setstate__(self, d: dict[str, Any]) -> None:
        """Load the library again (the copy starts from ``fwctl_init``)."""
        self.__init__(d["directory"])  # type: ignore[misc]

    def reset(self, t0: float = 0.0) -> None:
        """``fwctl_reset(t0)``."""
        self._lib.fwctl_reset(float(t0))
        self.steps = 0
        self.fallbacks = 0

    def step(self, t: float, y: FloatArray, ref: FloatArray) -> FloatArray:
        """``fwctl_step``: inputs (NU,) for observation ``y`` (NOBS,) and reference ``ref`` (4,)."""
        y = np.ascontiguousarray(y, dtype=np.float64)
        ref = np.ascontiguousarray(ref, dtype=np.float64)
        if y.shape != (NOBS,) or ref.shape != (4,):
            raise ValueError(f"y needs the Obs layout ({NOBS},) and ref the Ref layout (4,); got {y.shape}, "
                             f"{ref.shape}")  # fmt: skip
        rc = self._step(float(t), y.ctypes.data, ref.ctypes.data, self._u_ptr)
        if rc < 0:
            if rc == -1:
                raise ValueError("non-finite observation or reference")
            raise RuntimeError(f"{self.directory}: fwctl_step returned {rc} (internal error of the generated law)")
        self.steps += 1
        self.fallbacks += int(rc > 0)
        return self._u.copy()

    def stats(self) -> dict[str, Any]:
        """``{"steps", "fallbacks"}`` since the last reset (the return codes of ``fwctl_step``)."""
        return {"steps": self.steps, "fallbacks": self.fallbacks}


def c_library_factory(spec: str) -> Any:
    """The factory ``(aircraft, trim, lin) -> CLibraryController`` of a ``c:DIR`` controller name.

    Raises
    ------
    ValueError
        If ``DIR`` is not an export folder; the factory raises it when the export is of another aircraft.
    """
    directory = Path(spec[len(_PREFIX) :] if is_c_library_spec(spec) else spec)
    manifest = read_manifest(directory)

    def factory(aircraft: Any, trim: Any = None, lin: Any = None) -> CLibraryController:
        if getattr(aircraft, "name", manifest["aircraft"]) != manifest["aircraft"]:
            raise ValueError(f"{directory} exports a controller for {manifest['aircraft']}, not {aircraft.name}")
        return CLibraryController(directory)

    return factory
