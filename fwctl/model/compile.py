"""Compile CasADi functions to C shared libraries, cached on disk by content hash.

CasADi's SX virtual machine costs about 2.7 ns per instruction here; the fused EKF steps have 10-20 k
instructions, so compiled C (about 10x faster) is what brings a filter step near 10 us. Compiling takes a
few seconds, so the shared libraries are cached in a directory keyed by the SHA-256 of the function's
serialization, the CasADi version and the compiler flags: a second process (a test session, a Dask
worker) loads them in milliseconds. The cache directory is ``$FWCTL_CACHE_DIR`` or
``~/.cache/fwctl/casadi``; libraries are written to a temporary name and renamed atomically, so
concurrent processes are safe.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

__all__ = ["CompileError", "cache_dir", "compile_functions", "compiled_or_interpreted", "compiler"]

_FLAGS = ("-O1", "-shared", "-fPIC")


class CompileError(RuntimeError):
    """No C compiler, or the compiler failed on CasADi's generated code."""


def compiler() -> str | None:
    """Path of the C compiler used (``$CC``, ``gcc``, ``cc`` or ``clang``), or ``None`` if there is none."""
    for name in (os.environ.get("CC", ""), "gcc", "cc", "clang"):
        if name and (path := shutil.which(name)):
            return path
    return None


def cache_dir() -> Path:
    """Directory of the compiled libraries (created on demand)."""
    env = os.environ.get("FWCTL_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "fwctl" / "casadi"


def _key(f: ca.Function) -> str:
    h = hashlib.sha256()
    h.update(ca.__version__.encode())
    h.update(" ".join(_FLAGS).encode())
    h.update(f.serialize().encode())
    return h.hexdigest()[:20]


def compile_functions(functions: list[ca.Function], what: str = "CasADi functions") -> list[ca.Function]:
    """Compiled (``casadi.external``) equivalents of ``functions``, same names and signatures.

    Missing libraries are compiled in parallel subprocesses; when any is, one line on stderr says what is
    compiled (``what`` and the function names), that it happens once, and where it is cached.

    Raises
    ------
    CompileError
        If no compiler is found or compilation fails (with the compiler's message).
    """
    cc = compiler()
    if cc is None:
        raise CompileError(f"no C compiler found ($CC, gcc, cc, clang) to compile {what}")
    root = cache_dir()
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CompileError(f"cannot create the compile cache {root}: {exc}") from None
    targets = [root / f"{f.name()}_{_key(f)}.so" for f in functions]
    jobs: list[tuple[subprocess.Popen[bytes], Path, Path, tempfile.TemporaryDirectory[str]]] = []
    for f, so in zip(functions, targets, strict=True):
        if so.exists():
            continue
        tmp = tempfile.TemporaryDirectory(prefix="fwctl_cc_")
        src = Path(tmp.name) / f"{f.name()}.c"
        cg = ca.CodeGenerator(src.name, {"with_header": False})
        cg.add(f)
        cg.generate(tmp.name + os.sep)
        part = root / f".{so.name}.{os.getpid()}.part"
        proc = subprocess.Popen([cc, *_FLAGS, str(src), "-o", str(part)], stderr=subprocess.PIPE)
        jobs.append((proc, part, so, tmp))
    if jobs:
        todo = ", ".join(so.name.rsplit("_", 1)[0] for _, _, so, _ in jobs)
        print(f"fwctl: compiling {what} ({todo}) to C once (seconds to a minute); cached in {root}",
              file=sys.stderr, flush=True)  # fmt: skip
    errors = []
    for proc, part, so, tmp in jobs:
        _, err = proc.communicate()
        if proc.returncode == 0:
            os.replace(part, so)
        else:
            errors.append(f"{so.name}: {err.decode(errors='replace')[-2000:]}")
            part.unlink(missing_ok=True)
        tmp.cleanup()
    if errors:
        raise CompileError(f"compiling {what} failed:\n" + "\n".join(errors))
    return [ca.external(f.name(), str(so)) for f, so in zip(functions, targets, strict=True)]


def compiled_or_interpreted(functions: list[ca.Function], what: str = "CasADi functions") -> list[ca.Function]:
    """:func:`compile_functions`, or ``functions`` themselves (CasADi's virtual machine, the same results, slower)
    when there is no C compiler or compilation fails."""
    try:
        return compile_functions(functions, what)
    except CompileError:
        return list(functions)
