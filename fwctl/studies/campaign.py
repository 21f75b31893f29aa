"""Resumable Monte-Carlo campaign runner on Dask distributed.

A campaign is a list of :class:`RunSpec` (one per Monte-Carlo draw) and a *task*, a picklable callable
``task(spec) -> dict`` that flies every controller on that draw. :func:`run_campaign` executes the task for
each spec on a Dask cluster (a local process cluster by default, or an existing scheduler), appending each
run's record to ``out_dir/results.jsonl`` the moment it reaches the client. The file is the campaign's only
state: calling :func:`run_campaign` again with the same ``out_dir`` runs only what is missing.

Guarantees
----------
- **Durable**: each record is written, flushed and fsynced before the next one is handled; a crash loses at
  most the runs in flight (they are re-run on resume) and can leave at most one torn last line, which readers
  skip and the next writer truncates.
- **Exactly once**: the client writes a run_id only if the file has no record for it yet, so a task that Dask
  re-executes (after a worker dies) or a duplicate delivery still yields one line per run.
- **Isolated failures**: an exception raised by the task is caught on the worker and recorded as an
  ``"error"`` record (exception type, message, traceback); the campaign goes on. A run that keeps killing
  workers is recorded with ``error_type`` ``"KilledWorker"``.

The record layout is described in :mod:`fwctl.studies.campaign_store`, whose
:func:`~fwctl.studies.campaign_store.summarize` describes the layout of the task result it aggregates. One
run's specification and record (:class:`~fwctl.studies.campaign_run.RunSpec`,
:func:`~fwctl.studies.campaign_run.draw_specs`, :func:`~fwctl.studies.campaign_run.execute_run`) live in
:mod:`fwctl.studies.campaign_run`.

Notes
-----
Task functions must be importable (or picklable by value, e.g. closures) on the workers. With a local cluster
the workers are spawned processes, so a script that calls :func:`run_campaign` at import time needs an
``if __name__ == "__main__":`` guard.

The task is serialised with every run, so keep it small: a module-level function, or a
``functools.partial`` of one with names and paths as arguments, not large arrays. Expensive set-up that does
not depend on the draw (loading an aircraft, building CasADi functions, trimming) belongs in a cached
helper (``functools.lru_cache``) so each worker process pays it once, not once per run.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import signal
import socket
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import CancelledError
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.studies.campaign_run import (
    MAX_ERROR_CHARS,
    RunSpec,
    client_side_error,
    exc_type_name,
    execute_run,
    utcnow,
)
from fwctl.studies.campaign_store import (
    META_NAME,
    RESULTS_NAME,
    ResultWriter,
    best_records,
    directory_lock,
    rewrite_results,
    scan_results,
    write_json_atomic,
)

__all__ = [
    "CampaignAbortedError",
    "CampaignSummary",
    "measure_throughput",
    "open_client",
    "run_campaign",
    "synthetic_task",
]

META_FORMAT = "fwctl-campaign/1"


class CampaignAbortedError(RuntimeError):
    """The cluster cancelled the campaign's work (e.g. the scheduler was lost); results so far are kept."""


def _task_name(task: Callable[..., Any]) -> str:
    func = task.func if isinstance(task, partial) else task
    module = getattr(func, "__module__", None) or "?"
    name = getattr(func, "__qualname__", None) or type(func).__qualname__
    return f"{module}:{name}"


@dataclass(frozen=True, slots=True)
class CampaignSummary:
    """Outcome of one :func:`run_campaign` call.

    Attributes
    ----------
    out_dir : Path
        Campaign directory.
    n_specs : int
        Number of specs given.
    n_skipped : int
        Specs already recorded before this call (not run again).
    n_run : int
        Records written by this call.
    n_ok, n_error : int
        Final status counts over the given specs (whole file, not only this call).
    n_retried : int
        Resubmissions after a failed attempt (``retries``).
    n_duplicates : int
        Results received for a run already recorded and therefore discarded.
    duration_s : float
        Wall-clock duration of the call [s].
    scheduler : str
        ``"local"`` or the scheduler address given.
    """

    out_dir: Path
    n_specs: int
    n_skipped: int
    n_run: int
    n_ok: int
    n_error: int
    n_retried: int
    n_duplicates: int
    duration_s: float
    scheduler: str


@contextmanager
def _interrupts_ignored() -> Iterator[None]:
    """SIGINT ignored in the block (in the main thread): worker processes started in it, and the compilers they
    run, inherit the disposition, so that a Ctrl-C reaches only this process, which then shuts them down
    (instead of every worker printing its own traceback)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _quiet_dask_logs() -> None:
    """Dask's loggers of this process to CRITICAL: the warnings of a shutdown asked for (cancelled tasks, workers
    killed after their grace period) are not news to the user who pressed Ctrl-C."""
    for name in ("distributed", "distributed.nanny", "distributed.worker", "distributed.scheduler",
                 "distributed.worker.state_machine"):  # fmt: skip
        logging.getLogger(name).setLevel(logging.CRITICAL)


@contextmanager
def open_client(scheduler: str | None, n_workers: int, threads_per_worker: int = 1) -> Iterator[Any]:
    """A Dask client: on a fresh ``LocalCluster`` of ``n_workers`` processes (loopback, no dashboard) when
    ``scheduler`` is None, else connected to that address (``tcp://host:port``) or scheduler file (``*.json``).

    The local cluster is closed when the context exits. Used by :func:`run_campaign` and the comparison
    report (:mod:`fwctl.studies.compare`).
    """
    from distributed import Client, LocalCluster

    if scheduler is None:
        with _interrupts_ignored():  # the cluster starts its worker processes in its constructor
            cluster = LocalCluster(
                n_workers=n_workers,
                threads_per_worker=threads_per_worker,
                processes=True,
                host="127.0.0.1",
                # The scheduler always serves HTTP (health, metrics); keep it on loopback, random port, no UI.
                dashboard_address="127.0.0.1:0",
                scheduler_kwargs={"dashboard": False},
            )
        with cluster, Client(cluster, set_as_default=False) as client:
            try:
                yield client
            except KeyboardInterrupt:  # the workers are stopped on purpose: no shutdown warnings, one line
                _quiet_dask_logs()
                with contextlib.suppress(Exception):
                    client.run(_quiet_dask_logs, wait=True)  # the workers' own (their cancelled tasks)
                raise
    elif scheduler.endswith(".json") and Path(scheduler).is_file():
        with Client(scheduler_file=scheduler, set_as_default=False) as client:
            yield client
    else:
        with Client(scheduler, set_as_default=False) as client:
            yield client


def _validate_specs(specs: Sequence[RunSpec]) -> list[RunSpec]:
    out = list(specs)
    seen: set[str] = set()
    for s in out:
        if not isinstance(s, RunSpec):
            raise ValueError(f"specs must be RunSpec instances, got {type(s).__name__}")
        if s.run_id in seen:
            raise ValueError(f"duplicate run_id {s.run_id!r} in specs")
        seen.add(s.run_id)
    return out


def _read_meta(path: Path) -> dict[str, Any]:
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def run_campaign(
    specs: Sequence[RunSpec],
    task: Callable[[RunSpec], Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    *,
    scheduler: str | None = None,
    n_workers: int = 2,
    threads_per_worker: int = 1,
    progress: bool = True,
    retries: int = 1,
    retry_failed: bool = False,
    on_result: Callable[[dict[str, Any]], None] | None = None,
    timeout: float | None = None,
) -> CampaignSummary:
    """Run (or resume) a campaign on Dask distributed, recording every run in ``out_dir``.

    Parameters
    ----------
    specs : sequence of RunSpec
        The runs, with unique ``run_id``.
    task : callable
        ``task(spec) -> dict``, picklable and importable on the workers (see module notes).
    out_dir : path-like
        Campaign directory (created if missing). Runs already recorded there with status ``"ok"`` are skipped,
        as are recorded errors unless ``retry_failed``.
    scheduler : str, optional
        Address of an existing scheduler (``"tcp://host:port"``) or path of a scheduler file (``*.json``).
        ``None`` starts a ``LocalCluster(processes=True)`` on 127.0.0.1 for the duration of the call.
    n_workers : int
        Worker processes of the local cluster (ignored with ``scheduler``).
    threads_per_worker : int
        Threads per local worker (ignored with ``scheduler``).
    progress : bool
        Show a tqdm progress bar on stderr.
    retries : int
        Extra attempts for a run whose attempt failed (task exception or ``KilledWorker``) before its error is
        recorded. Deterministic failures repeat, so use 0 when the task is deterministic.
    retry_failed : bool
        Re-run specs recorded as ``"error"``; their error lines are removed (atomic rewrite) so the file keeps
        one record per run.
    on_result : callable, optional
        Called on the client with each record right after it is durably written. An exception it raises
        (e.g. ``KeyboardInterrupt``) stops the campaign; everything recorded so far is kept.
    timeout : float, optional
        Give up waiting after this many seconds [s] and raise ``TimeoutError`` (results so far are kept).

    Returns
    -------
    CampaignSummary

    Raises
    ------
    ValueError
        Bad arguments, duplicate run_ids, or specs whose seed/params differ from those already recorded
        under the same run_id in ``out_dir`` (a different campaign).
    fwctl.studies.campaign_store.CampaignLockedError
        If another process is running a campaign in ``out_dir``.
    CampaignAbortedError
        If the cluster cancels the work (e.g. the scheduler is lost).

    Notes
    -----
    ``out_dir/campaign.json`` records the task name, spec count, scheduler (``"local"`` or the address), the
    current session's ``started``/``finished`` times and status, and a ``sessions`` history.
    """
    specs = _validate_specs(specs)
    if not callable(task):
        raise ValueError("task must be callable")
    for name, value, low in (
        ("n_workers", n_workers, 1),
        ("threads_per_worker", threads_per_worker, 1),
        ("retries", retries, 0),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an int >= {low}, got {value!r}")
    if timeout is not None and not (timeout > 0):
        raise ValueError(f"timeout must be positive, got {timeout!r}")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler):
        raise ValueError(f"scheduler must be an address string or None, got {scheduler!r}")

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    label = "local" if scheduler is None else scheduler
    with directory_lock(out):
        results_path = out / RESULTS_NAME
        scan = scan_results(results_path)
        best = best_records(scan.entries)
        _check_consistent(specs, best, results_path)
        spec_ids = {s.run_id for s in specs}
        retry_ids = {rid for rid, r in best.items() if retry_failed and r["status"] == "error" and rid in spec_ids}
        todo = [s for s in specs if s.run_id not in best or s.run_id in retry_ids]
        if retry_ids:
            keep = [raw for raw, r in scan.entries if not (r["status"] == "error" and r["run_id"] in retry_ids)]
            rewrite_results(results_path, keep)
        status = {rid: r["status"] for rid, r in best.items() if rid not in retry_ids}
        n_skipped = sum(1 for s in specs if s.run_id in status)

        meta_path = out / META_NAME
        meta = _read_meta(meta_path)
        session: dict[str, Any] = {
            "started": utcnow(),
            "finished": None,
            "status": "running",
            "scheduler": label,
            "n_specs": len(specs),
            "n_skipped": n_skipped,
            "n_to_run": len(todo),
            "retries": retries,
            "retry_failed": retry_failed,
            "task": _task_name(task),
            "host": socket.gethostname(),
            "pid": os.getpid(),
        }
        meta.update(
            format=META_FORMAT,
            task=_task_name(task),
            n_specs=len(specs),
            scheduler=label,
            created=meta.get("created", session["started"]),
            started=session["started"],
            finished=None,
            status="running",
        )
        meta["sessions"] = [*meta.get("sessions", []), session]
        write_json_atomic(meta_path, meta)

        counters = {"n_run": 0, "n_retried": 0, "n_duplicates": 0}
        outcome = "failed"
        try:
            if todo:
                _execute(
                    specs=specs,
                    todo=todo,
                    task=task,
                    results_path=results_path,
                    scheduler=scheduler,
                    n_workers=n_workers,
                    threads_per_worker=threads_per_worker,
                    progress=progress,
                    retries=retries,
                    on_result=on_result,
                    timeout=timeout,
                    status=status,
                    n_skipped=n_skipped,
                    counters=counters,
                )
            outcome = "finished"
        except BaseException as exc:
            outcome = _outcome_of(exc)
            session["error"] = f"{exc_type_name(exc)}: {exc}"[:MAX_ERROR_CHARS]
            raise
        finally:
            session.update(finished=utcnow(), status=outcome, **counters)
            meta.update(status=outcome, finished=session["finished"] if outcome == "finished" else None)
            write_json_atomic(meta_path, meta)

    return CampaignSummary(
        out_dir=out,
        n_specs=len(specs),
        n_skipped=n_skipped,
        n_run=counters["n_run"],
        n_ok=sum(1 for s in specs if status.get(s.run_id) == "ok"),
        n_error=sum(1 for s in specs if status.get(s.run_id) == "error"),
        n_retried=counters["n_retried"],
        n_duplicates=counters["n_duplicates"],
        duration_s=time.perf_counter() - t_start,
        scheduler=label,
    )


def _check_consistent(specs: Sequence[RunSpec], best: Mapping[str, dict[str, Any]], path: Path) -> None:
    bad = [
        s.run_id
        for s in specs
        if (r := best.get(s.run_id)) is not None and (r["seed"] != s.seed or r.get("params") != s.params)
    ]
    if bad:
        raise ValueError(
            f"{len(bad)} run(s) in {path} were recorded with a different seed or params than the given specs "
            f"(first: {bad[:5]}); use a new out_dir or the original specs"
        )


def _outcome_of(exc: BaseException) -> str:
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted"
    if isinstance(exc, TimeoutError):
        return "timeout"
    if isinstance(exc, CampaignAbortedError):
        return "aborted"
    return "failed"


def _execute(
    *,
    specs: Sequence[RunSpec],
    todo: Sequence[RunSpec],
    task: Callable[[RunSpec], Mapping[str, Any]],
    results_path: Path,
    scheduler: str | None,
    n_workers: int,
    threads_per_worker: int,
    progress: bool,
    retries: int,
    on_result: Callable[[dict[str, Any]], None] | None,
    timeout: float | None,
    status: dict[str, str],
    n_skipped: int,
    counters: dict[str, int],
) -> None:
    from distributed import as_completed
    from tqdm import tqdm

    token = uuid.uuid4().hex[:8]  # keys unique per call, so campaigns sharing a scheduler never collide
    pending: dict[str, tuple[RunSpec, int]] = {}
    with (
        open_client(scheduler, n_workers, threads_per_worker) as client,
        ResultWriter(results_path) as writer,
        tqdm(
            total=len(specs),
            initial=n_skipped,
            unit="run",
            desc="campaign",
            file=sys.stderr,
            disable=not progress,
            dynamic_ncols=True,
        ) as bar,
    ):

        def submit(batch: Sequence[RunSpec], attempt: int) -> list[Any]:
            keys = [f"fwctl_run-{s.run_id}-{token}-a{attempt}" for s in batch]
            futs = client.map(execute_run, batch, key=keys, pure=False, task=task, attempt=attempt)
            for s, f in zip(batch, futs, strict=True):
                pending[f.key] = (s, attempt)
            return futs

        ac = as_completed(submit(todo, 1), loop=client.loop, with_results=False, timeout=timeout)
        n_err = sum(1 for v in status.values() if v == "error")
        for fut in ac:
            spec, attempt = pending.pop(fut.key)
            try:
                rec = fut.result()
            except CancelledError as exc:
                raise CampaignAbortedError(
                    f"run {spec.run_id} was cancelled by the cluster; resume with the same out_dir"
                ) from exc
            except Exception as exc:  # KilledWorker, result deserialization, ...
                rec = client_side_error(spec, attempt, exc)
            finally:
                fut.release()
            if rec["status"] == "error" and attempt <= retries:
                counters["n_retried"] += 1
                ac.update(submit([spec], attempt + 1))
                continue
            if spec.run_id in status:
                counters["n_duplicates"] += 1
                continue
            writer.append(rec)
            status[spec.run_id] = rec["status"]
            counters["n_run"] += 1
            bar.update(1)
            if rec["status"] == "error":
                n_err += 1
                bar.set_postfix(errors=n_err, refresh=False)
            if on_result is not None:
                on_result(rec)


def measure_throughput(
    task: Callable[[RunSpec], Mapping[str, Any]],
    specs: Sequence[RunSpec],
    n_workers: int,
    *,
    threads_per_worker: int = 1,
) -> float:
    """Measure campaign throughput on a fresh local cluster.

    Cluster start-up and one warm-up run per worker (imports, task deserialisation) are excluded; the clock
    covers submitting all specs until the last record is back on the client. Nothing is written to disk.

    Parameters
    ----------
    task : callable
        ``task(spec) -> dict``.
    specs : sequence of RunSpec
        Runs to time (at least one).
    n_workers : int
        Local worker processes (>= 1).
    threads_per_worker : int
        Threads per worker.

    Returns
    -------
    float
        Throughput [runs/s].

    Raises
    ------
    ValueError
        On empty specs or a bad worker count.
    RuntimeError
        If any run fails (the throughput of failures is meaningless).
    """
    specs = _validate_specs(specs)
    if not specs:
        raise ValueError("specs must not be empty")
    for name, value in (("n_workers", n_workers), ("threads_per_worker", threads_per_worker)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    token = uuid.uuid4().hex[:8]
    with open_client(None, n_workers, threads_per_worker) as client:
        client.wait_for_workers(n_workers, timeout=120)
        warm = [
            client.submit(execute_run, specs[0], task, key=f"warmup-{token}-{i}", workers=[addr], pure=False)
            for i, addr in enumerate(client.nthreads())
        ]
        client.gather(warm)
        t0 = time.perf_counter()
        futs = client.map(execute_run, specs, key=[f"bench-{s.run_id}-{token}" for s in specs], pure=False, task=task)
        records = client.gather(futs)
        elapsed = time.perf_counter() - t0
    failed = [r for r in records if r["status"] != "ok"]
    if failed:
        msg = f"{len(failed)} run(s) failed during the throughput measurement: {failed[0]['error']}"
        raise RuntimeError(msg)
    return len(specs) / elapsed


def synthetic_task(spec: RunSpec) -> dict[str, Any]:
    """Synthetic campaign task for benchmarks and smoke tests: burns CPU, returns seeded fake metrics.

    Parameters
    ----------
    spec : RunSpec
        ``spec.params["cpu_s"]`` is the CPU time to burn [s] (default 0.05).

    Returns
    -------
    dict
        ``{"controllers": {"a": {"score": x, "diverged": False}, "b": {...}}}`` with ``x`` drawn from
        ``np.random.default_rng(spec.seed)``.
    """
    cpu_s = float(spec.params.get("cpu_s", 0.05))
    if not (cpu_s >= 0.0 and math.isfinite(cpu_s)):
        raise ValueError(f"cpu_s must be a finite non-negative time [s], got {cpu_s}")
    t_end = time.process_time() + cpu_s
    acc = 0.0
    while time.process_time() < t_end:
        for k in range(2000):
            acc += math.sin(k)
    rng = np.random.default_rng(spec.seed)
    return {
        "controllers": {name: {"score": float(rng.normal()), "diverged": False} for name in ("a", "b")},
        "cpu_s": cpu_s,
        "checksum": acc,
    }
