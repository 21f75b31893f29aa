"""One Monte-Carlo run of a campaign: its specification and its record.

A :class:`RunSpec` names one draw (``run_id``, ``seed`` and JSON-serializable ``params``); :func:`draw_specs`
draws a campaign's specs deterministically from one seed. :func:`execute_run` is what runs on a Dask worker:
it calls the task on a spec and turns the outcome (result or exception) into the campaign record whose layout
is described in :mod:`fwctl.studies.campaign_store`. The runner that schedules, retries and records the runs is
:mod:`fwctl.studies.campaign`.
"""

from __future__ import annotations

import json
import os
import socket
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

__all__ = ["MAX_ERROR_CHARS", "RunSpec", "client_side_error", "draw_specs", "exc_type_name", "execute_run",
           "one_blas_thread", "utcnow"]

#: Longest ``error`` message kept in a record [characters].
MAX_ERROR_CHARS = 2000
_MAX_TRACEBACK_CHARS = 8000


def _json_default(obj: object) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON-serializable")


def _to_json(obj: Any, *, allow_nan: bool) -> Any:
    """Round-trip through JSON: plain Python types out (numpy scalars and arrays converted)."""
    return json.loads(json.dumps(obj, default=_json_default, allow_nan=allow_nan))


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One Monte-Carlo draw.

    Parameters
    ----------
    run_id : str
        Unique, stable name of the run within its campaign (the resume key).
    seed : int
        Non-negative seed for the run's own randomness (e.g. the gust realisation).
    params : dict
        JSON-serializable draw, e.g. perturbation factors of the aircraft parameters (dimensionless). It is
        normalised on construction to plain JSON types (numpy scalars and arrays converted); NaN and infinity
        are rejected.
    """

    run_id: str
    seed: int
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.run_id, str) or not self.run_id.strip():
            raise ValueError(f"run_id must be a non-empty string, got {self.run_id!r}")
        if any(c in self.run_id for c in "\r\n"):
            raise ValueError(f"run_id must not contain line breaks, got {self.run_id!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ValueError(f"seed must be an int, got {type(self.seed).__name__}")
        if self.seed < 0:
            raise ValueError(f"seed must be non-negative, got {self.seed}")
        if not isinstance(self.params, Mapping):
            raise ValueError(f"params must be a dict, got {type(self.params).__name__}")
        try:
            params = _to_json(dict(self.params), allow_nan=False)
        except (TypeError, ValueError) as exc:
            msg = f"params of run {self.run_id!r} must be JSON-serializable and finite: {exc}"
            raise ValueError(msg) from exc
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "params", params)


def draw_specs(
    n_runs: int,
    base_seed: int,
    perturb: Callable[[np.random.Generator], Mapping[str, Any]] | None = None,
) -> list[RunSpec]:
    """Draw the run specifications of a campaign, deterministically from one seed.

    Run ``i`` gets the generator
    ``np.random.default_rng(np.random.SeedSequence(base_seed).spawn(n_runs)[i])``; its first draw is the
    run's ``seed`` (an integer in [0, 2**63)), then ``perturb(rng)`` draws ``params``.

    Parameters
    ----------
    n_runs : int
        Number of runs (>= 0).
    base_seed : int
        Non-negative campaign seed.
    perturb : callable, optional
        ``perturb(rng) -> dict`` of JSON-serializable parameters (e.g. multiplicative perturbation factors).
        ``None`` gives empty params.

    Returns
    -------
    list of RunSpec
        ``run_id`` is ``f"run{i:06d}"``. Because ``SeedSequence.spawn`` is prefix-stable, the first ``k``
        specs of a larger campaign equal those of a ``k``-run campaign, so a campaign can be extended by
        resuming it with more runs.

    Raises
    ------
    ValueError
        If ``n_runs`` or ``base_seed`` is not a non-negative int, or ``perturb`` returns a non-dict or
        non-serializable value.
    """
    for name, value in (("n_runs", n_runs), ("base_seed", base_seed)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise ValueError(f"{name} must be a non-negative int, got {value!r}")
    if perturb is not None and not callable(perturb):
        raise ValueError("perturb must be callable or None")
    specs = []
    for i, child in enumerate(np.random.SeedSequence(int(base_seed)).spawn(int(n_runs))):
        rng = np.random.default_rng(child)
        seed = int(rng.integers(0, 2**63, dtype=np.int64))
        params = {} if perturb is None else perturb(rng)
        if not isinstance(params, Mapping):
            raise ValueError(f"perturb must return a dict, got {type(params).__name__}")
        specs.append(RunSpec(run_id=f"run{i:06d}", seed=seed, params=dict(params)))
    return specs


def utcnow() -> str:
    """The current UTC time as ISO 8601 with milliseconds (the records' ``finished_at``)."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def exc_type_name(exc: BaseException) -> str:
    """The exception's class name, qualified by its module unless it is a builtin (a record's ``error_type``)."""
    cls = type(exc)
    return cls.__qualname__ if cls.__module__ == "builtins" else f"{cls.__module__}.{cls.__qualname__}"


def _current_worker() -> str | None:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return None


def _error_fields(exc: BaseException, *, with_traceback: bool) -> dict[str, Any]:
    kind = exc_type_name(exc)
    tb = "".join(traceback.format_exception(exc))[-_MAX_TRACEBACK_CHARS:] if with_traceback else None
    return {
        "status": "error",
        "result": None,
        "error": f"{kind}: {exc}"[:MAX_ERROR_CHARS],
        "error_type": kind,
        "traceback": tb,
    }


def one_blas_thread() -> Any:
    """A context limiting the BLAS of this process to one thread (threadpoolctl; no environment variable is set):
    around every campaign task, every command of the CLI and ``fwctl bench``.

    fwctl's matrices are small (12-state models, a 101 x 101 Gram matrix in the verdict's mode fit): a second
    BLAS thread never pays, and on a busy 2-core machine its spin-waiting made one ``eigh`` of the verdict 30x
    slower (a 60 s Cessna run judged in 2.5 s instead of 0.05 s). Dask's nanny already starts its workers with
    one BLAS thread; a task on any other worker is limited here.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def execute_run(spec: RunSpec, task: Callable[[RunSpec], Mapping[str, Any]], attempt: int = 1) -> dict[str, Any]:
    """Run ``task(spec)`` and return its campaign record; never raises for an ordinary exception.

    This is what runs on the Dask workers. The task's result must be a mapping that is JSON-serializable
    after numpy scalars and arrays are converted to Python types; otherwise the run is an error.

    Parameters
    ----------
    spec : RunSpec
        The draw.
    task : callable
        ``task(spec) -> dict``.
    attempt : int
        1 for the first execution, 2 for the first retry, ...

    Returns
    -------
    dict
        Record with the layout of :mod:`fwctl.studies.campaign_store` (``status`` ``"ok"`` or ``"error"``).
    """
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"run_id": spec.run_id, "seed": spec.seed, "params": spec.params}
    try:
        with one_blas_thread():
            out = task(spec)
        if not isinstance(out, Mapping):
            raise TypeError(f"task must return a dict, got {type(out).__name__}")
        rec.update(status="ok", result=_to_json(dict(out), allow_nan=True), error=None, error_type=None)
        rec["traceback"] = None
    except Exception as exc:  # any task failure becomes an error record
        rec.update(_error_fields(exc, with_traceback=True))
    rec.update(
        worker=_current_worker(),
        pid=os.getpid(),
        host=socket.gethostname(),
        duration_s=time.perf_counter() - t0,
        attempt=int(attempt),
        finished_at=utcnow(),
    )
    return rec


def client_side_error(spec: RunSpec, attempt: int, exc: BaseException) -> dict[str, Any]:
    """The error record of a run that failed outside the task, seen by the client (e.g. a killed worker): no
    traceback, no worker fields."""
    rec: dict[str, Any] = {"run_id": spec.run_id, "seed": spec.seed, "params": spec.params}
    rec.update(_error_fields(exc, with_traceback=False))
    rec.update(worker=None, pid=None, host=None, duration_s=None, attempt=attempt, finished_at=utcnow())
    return rec
