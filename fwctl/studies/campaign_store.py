"""Durable storage of Monte-Carlo campaign results (an append-only JSON-lines file), loading and summaries.

The campaign directory holds

- ``results.jsonl``: one JSON object per finished run, appended (write, flush, fsync) the moment the run's
  result reaches the client. A crash can leave at most one torn (incomplete) last line; readers skip it and
  :class:`ResultWriter` truncates it before appending, so a resumed campaign never glues a new record onto a
  fragment.
- ``campaign.json``: campaign metadata, replaced atomically (write to a temporary file, fsync, rename).
- ``.campaign.lock``: an advisory lock (``fcntl.flock``) held while a campaign writes, so two campaigns cannot
  interleave in one directory. The operating system releases it when the process dies.

Record layout (every line of ``results.jsonl``)::

    {"run_id": str, "seed": int, "params": {...}, "status": "ok" | "error",
     "result": {...} | null, "error": "ExcType: message" | null, "error_type": str | null,
     "traceback": str | null, "worker": str | null, "pid": int | null, "host": str | null,
     "duration_s": float | null, "attempt": int, "finished_at": ISO-8601 UTC str}

Non-finite floats inside ``result`` are written with Python's ``NaN`` / ``Infinity`` tokens (read back by
:func:`json.loads`; strict JSON parsers may reject them).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

try:  # POSIX only; on other platforms the directory lock is skipped.
    import fcntl
except ImportError:  # pragma: no cover - exercised only on Windows
    fcntl = None  # type: ignore[assignment]

RESULTS_NAME = "results.jsonl"
META_NAME = "campaign.json"
LOCK_NAME = ".campaign.lock"

#: Keys every stored record carries.
RECORD_KEYS: tuple[str, ...] = (
    "run_id",
    "seed",
    "params",
    "status",
    "result",
    "error",
    "error_type",
    "traceback",
    "worker",
    "pid",
    "host",
    "duration_s",
    "attempt",
    "finished_at",
)
STATUSES: tuple[str, ...] = ("ok", "error")


class CampaignLockedError(RuntimeError):
    """Another process is writing to the same campaign directory."""


@dataclass
class ScanResult:
    """Content of a results file as read from disk.

    Attributes
    ----------
    entries : list of (bytes, dict)
        Each valid line (raw bytes including the trailing newline) with its decoded record, in file order.
    torn_tail : bool
        True if the file ended with an incomplete line (a crash mid-write); it is not in ``entries``.
    n_corrupt : int
        Number of complete lines that could not be decoded as a record (skipped).
    """

    entries: list[tuple[bytes, dict[str, Any]]] = field(default_factory=list)
    torn_tail: bool = False
    n_corrupt: int = 0


def _valid_record(obj: object) -> bool:
    return (
        isinstance(obj, dict)
        and isinstance(obj.get("run_id"), str)
        and obj.get("status") in STATUSES
        and isinstance(obj.get("seed"), int)
    )


def scan_results(path: Path) -> ScanResult:
    """Read a results file, tolerating a torn last line.

    Parameters
    ----------
    path : Path
        The ``results.jsonl`` file. A missing file reads as empty.

    Returns
    -------
    ScanResult
        Valid lines with their records, and what was skipped.
    """
    scan = ScanResult()
    if not path.exists():
        return scan
    data = path.read_bytes()
    lines = data.split(b"\n")
    last = lines.pop()  # empty if the file ends with a newline, else the torn fragment
    if last.strip():
        scan.torn_tail = True
    for raw in lines:
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw)
        except ValueError:
            scan.n_corrupt += 1
            continue
        if not _valid_record(obj):
            scan.n_corrupt += 1
            continue
        scan.entries.append((raw + b"\n", obj))
    return scan


def best_records(entries: list[tuple[bytes, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Reduce records to one per run_id.

    The first ``"ok"`` record of a run wins; a run with no ``"ok"`` record keeps its last ``"error"`` record.

    Parameters
    ----------
    entries : list of (bytes, dict)
        As in :attr:`ScanResult.entries`.

    Returns
    -------
    dict
        run_id -> record, in order of first appearance of each run_id.
    """
    best: dict[str, dict[str, Any]] = {}
    for _, rec in entries:
        old = best.get(rec["run_id"])
        if old is None or old["status"] != "ok":
            best[rec["run_id"]] = rec  # dict keeps the position of the first appearance
    return best


def load_results(out_dir: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Load a campaign's results, one record per run.

    Parameters
    ----------
    out_dir : path-like
        Campaign directory containing ``results.jsonl``.

    Returns
    -------
    list of dict
        One record per run_id (layout in the module docstring), in order of first appearance. If a run has
        several lines (an error later retried), its first ``"ok"`` record is returned, else its last error.

    Raises
    ------
    FileNotFoundError
        If ``out_dir`` has no ``results.jsonl``.

    Warns
    -----
    RuntimeWarning
        If complete lines could not be decoded (they are skipped). A torn last line, the normal trace of an
        interrupted write, is skipped silently.
    """
    path = Path(out_dir) / RESULTS_NAME
    if not path.exists():
        raise FileNotFoundError(f"no campaign results at {path}")
    scan = scan_results(path)
    if scan.n_corrupt:
        warnings.warn(f"{path}: skipped {scan.n_corrupt} undecodable line(s)", RuntimeWarning, stacklevel=2)
    return list(best_records(scan.entries).values())


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Replace ``path`` with ``data`` atomically (temporary file, fsync, rename, fsync of the directory)."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def write_json_atomic(path: Path, obj: Mapping[str, Any]) -> None:
    """Write a JSON document atomically (see :func:`atomic_write_bytes`)."""
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def rewrite_results(path: Path, lines: list[bytes]) -> None:
    """Atomically replace the results file with the given raw lines (each ending in a newline)."""
    atomic_write_bytes(path, b"".join(lines))


class ResultWriter:
    """Append records durably to ``results.jsonl``.

    Opening repairs a torn last line (truncating the fragment) so new records start on a fresh line.
    Each :meth:`append` writes one line, then flushes and fsyncs before returning.

    Parameters
    ----------
    path : Path
        The results file (created if missing).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        created = not path.exists()
        self._fh: BinaryIO = open(path, "ab")
        if not created:
            self._repair_tail()
        else:
            _fsync_dir(path.parent)

    def _repair_tail(self) -> None:
        size = os.path.getsize(self.path)
        if size == 0:
            return
        with open(self.path, "rb") as fh:
            # Read backwards in blocks to find the last newline.
            end = size
            block = 65536
            cut = 0
            while end > 0:
                start = max(0, end - block)
                fh.seek(start)
                chunk = fh.read(end - start)
                if end == size and chunk.endswith(b"\n"):
                    return  # clean tail
                idx = chunk.rfind(b"\n")
                if idx >= 0:
                    cut = start + idx + 1
                    break
                end = start
        os.truncate(self.path, cut)
        os.fsync(self._fh.fileno())

    def append(self, record: Mapping[str, Any]) -> bytes:
        """Append one record as a JSON line and make it durable.

        Parameters
        ----------
        record : mapping
            JSON-serializable record.

        Returns
        -------
        bytes
            The exact line written (with its newline).
        """
        line = (json.dumps(record, separators=(",", ":")) + "\n").encode()
        self._fh.write(line)
        self._fh.flush()
        os.fsync(self._fh.fileno())
        return line

    def close(self) -> None:
        """Close the file."""
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextmanager
def directory_lock(out_dir: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on a campaign directory.

    Raises
    ------
    CampaignLockedError
        If another process holds the lock.
    """
    if fcntl is None:  # pragma: no cover
        yield
        return
    fh = open(out_dir / LOCK_NAME, "a+b")
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise CampaignLockedError(f"campaign directory {out_dir} is in use by another process") from exc
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
    finally:
        fh.close()


def _is_number(v: object) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool | np.bool_)


def _stats(values: list[float]) -> dict[str, float]:
    if not values:
        return {k: math.nan for k in ("mean", "std", "p95", "min", "max")}
    a = np.asarray(values, dtype=float)
    return {
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if a.size > 1 else math.nan,
        "p95": float(np.percentile(a, 95.0)),
        "min": float(a.min()),
        "max": float(a.max()),
    }


def summarize(
    results: Sequence[Mapping[str, Any]],
    metrics: list[str] | None = None,
    *,
    group_key: str | None = "controllers",
    include_diverged: bool = False,
) -> dict[str, Any]:
    """Aggregate campaign records per group (e.g. per controller).

    Expected task-result layout (``record["result"]`` of every ``"ok"`` record)::

        {group_key: {group_name: {metric_name: number | None, ..., "diverged": bool}, ...}, ...}

    for example ``{"controllers": {"pid": {"rms_alt": 1.2, "diverged": False}, "lqr": {...}}}``. With
    ``group_key=None`` the whole result is one group named ``"all"``. ``"diverged"`` is reserved: a bool
    flag, not a metric. Error records are only counted.

    Parameters
    ----------
    results : sequence of dict
        Records as returned by :func:`load_results`.
    metrics : list of str, optional
        Metrics to summarise. ``None``: every key with a numeric value (bool excluded) in any group.
    group_key : str or None
        Key of the per-group mapping in each result.
    include_diverged : bool
        Include the metric values of diverged runs in the statistics (default: exclude them, they are counted
        in ``n_excluded_diverged``).

    Returns
    -------
    dict
        ``{"n_records", "n_ok", "n_error", "groups": {name: group}}`` where each group is
        ``{"n_runs", "n_diverged", "n_diverged_unknown", "divergence_rate", "metrics": {metric: stats}}``
        and ``stats`` is ``{"n", "n_missing", "n_excluded_diverged", "mean", "std", "p95", "min", "max"}``.
        ``divergence_rate = n_diverged / (n_runs - n_diverged_unknown)`` (runs without a ``diverged`` flag
        are unknown). Missing values (absent, ``None``, NaN or infinite) are counted in ``n_missing`` and
        ignored. ``std`` is the sample standard deviation (ddof=1); ``p95`` is numpy's linearly interpolated
        95th percentile. Undefined statistics (no values; std of one value) are NaN. Groups are in order of
        first appearance; automatically found metrics are sorted by name.

    Raises
    ------
    ValueError
        If an ``"ok"`` record does not follow the layout, or a requested metric has a non-numeric value.
    """
    n_ok = n_error = 0
    per_group: dict[str, list[tuple[str, Mapping[str, Any]]]] = {}
    for rec in results:
        if rec.get("status") != "ok":
            n_error += 1
            continue
        n_ok += 1
        rid = rec.get("run_id", "?")
        res = rec.get("result")
        if not isinstance(res, Mapping):
            raise ValueError(f"run {rid}: result is not a dict")
        groups = {"all": res} if group_key is None else res.get(group_key)
        if not isinstance(groups, Mapping):
            raise ValueError(f"run {rid}: result has no {group_key!r} mapping (expected layout in summarize)")
        for name, g in groups.items():
            if not isinstance(g, Mapping):
                raise ValueError(f"run {rid}: group {name!r} is not a dict of metrics")
            per_group.setdefault(str(name), []).append((rid, g))

    out_groups: dict[str, Any] = {}
    for name, rows in per_group.items():
        names = metrics
        if names is None:
            names = sorted({k for _, g in rows for k, v in g.items() if k != "diverged" and _is_number(v)})
        flags = [g.get("diverged") for _, g in rows]
        for (rid, _), f in zip(rows, flags, strict=True):
            if f is not None and not isinstance(f, bool | np.bool_):
                raise ValueError(f"run {rid}: group {name!r} has non-bool 'diverged' {f!r}")
        n_div = sum(1 for f in flags if f)
        n_unknown = sum(1 for f in flags if f is None)
        n_known = len(rows) - n_unknown
        metric_stats: dict[str, Any] = {}
        for m in names:
            vals: list[float] = []
            n_missing = n_excl = 0
            for (rid, g), f in zip(rows, flags, strict=True):
                v = g.get(m)
                if v is not None and not _is_number(v):
                    raise ValueError(f"run {rid}: metric {m!r} of group {name!r} is not numeric: {v!r}")
                if v is None or not math.isfinite(float(v)):
                    n_missing += 1
                elif f and not include_diverged:
                    n_excl += 1
                else:
                    vals.append(float(v))
            metric_stats[m] = {
                "n": len(vals),
                "n_missing": n_missing,
                "n_excluded_diverged": n_excl,
                **_stats(vals),
            }
        out_groups[name] = {
            "n_runs": len(rows),
            "n_diverged": n_div,
            "n_diverged_unknown": n_unknown,
            "divergence_rate": n_div / n_known if n_known else math.nan,
            "metrics": metric_stats,
        }
    return {"n_records": n_ok + n_error, "n_ok": n_ok, "n_error": n_error, "groups": out_groups}
