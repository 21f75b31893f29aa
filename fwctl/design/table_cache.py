"""A disk cache of the scheduled PID's gain table, keyed by the hash of everything the table depends on.

Designing the gain table (:func:`fwctl.design.schedule_pid.design_table`: a PID design and an ``fwctl analyze`` at
every grid point, re-designed with :data:`~fwctl.design.schedule_pid.BACKOFF` where one misses a requirement) takes
tens of seconds (the Cessna 172's twelve points: 27 s wall at a load of 5), and every process that flies, analyses or
compares the scheduled PID needs it. :func:`table_key` hashes what it depends on -- the aircraft (every parameter
and design table of its file), the model options, the grid, the sample period, the design choices, the airspeed
filter, the re-design ladder, the grid's trim function, the source of the ``fwctl.model`` and ``fwctl.design``
packages (the dynamics, trim, linearization, design, law and analysis code: a change to any of them is a new key)
and the versions of Python, NumPy, SciPy, CasADi and python-control -- and :func:`load` / :func:`store` keep one
file per key in ``pid_tables/`` of the compile cache's directory (:func:`fwctl.model.compile.cache_dir`:
``$FWCTL_CACHE_DIR`` or ``~/.cache/fwctl/casadi``).

The files are pickles of :class:`~fwctl.design.schedule_pid.ScheduledPIDGains`: the directory is the one the compiled
C libraries of the same cache are loaded (and executed) from, so it is trusted as much as they are. They are written
to a temporary name and renamed atomically (concurrent processes are safe); a file that does not load, or is not a
table of the requested grid, is a miss (designed again and overwritten).
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys
import tempfile
from pathlib import Path
from typing import Any

from fwctl.model.compile import cache_dir

__all__ = ["code_version", "load", "store", "table_dir", "table_key"]


def table_dir() -> Path:
    """Directory of the cached gain tables (not created here)."""
    return cache_dir() / "pid_tables"


@functools.cache
def code_version() -> str:
    """SHA-256 of the source of the ``fwctl.model`` and ``fwctl.design`` packages (every ``.py`` file, by relative
    path) and of the versions of Python and of the numerical libraries the design runs on (read once per process)."""
    import casadi
    import control
    import numpy
    import scipy

    h = hashlib.sha256()
    for lib in (sys.version, numpy.__version__, scipy.__version__, casadi.__version__, control.__version__):
        h.update(lib.encode() + b"\0")
    root = Path(__file__).resolve().parents[1]  # the fwctl package
    for pkg in ("model", "design"):
        for path in sorted((root / pkg).rglob("*.py")):
            h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def table_key(*parts: Any) -> str:
    """The cache key of a table: SHA-256 of :func:`code_version` and the ``repr`` of each of ``parts`` (frozen
    dataclasses, tuples and numbers: their ``repr`` states every field, floats to the last bit)."""
    h = hashlib.sha256(code_version().encode())
    for p in parts:
        h.update(b"\0" + repr(p).encode())
    return h.hexdigest()[:32]


def _path(key: str) -> Path:
    return table_dir() / f"pid_table_{key}.pkl"


def load(key: str, kind: type, grid: Any) -> Any | None:
    """The cached table of ``key``, or ``None`` (no file, a file that does not load, or not a ``kind``, the table's
    class, whose ``grid`` is ``grid``)."""
    try:
        with open(_path(key), "rb") as fh:
            table = pickle.load(fh)
    except FileNotFoundError:
        return None
    except Exception:  # noqa: BLE001 -- a truncated or stale file is a miss: designed again, overwritten
        return None
    if not isinstance(table, kind) or getattr(table, "grid", None) != grid:
        return None
    return table


def store(key: str, table: Any) -> Path | None:
    """Write ``table`` under ``key`` (atomically); the path, or ``None`` when the directory is not writable (the
    table is then simply not cached)."""
    root = table_dir()
    tmp = None
    try:
        root.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".pid_table_", suffix=".part", dir=root)
        with os.fdopen(fd, "wb") as fh:
            pickle.dump(table, fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, _path(key))
    except OSError:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        return None
    return _path(key)
