"""The sections of ``fwctl bench``: each one a (run, format) pair, registered by name.

A section's module defines ``SECTION = Section(name, summary, run, format)``; :data:`SECTION_MODULES` lists the
modules in the order ``fwctl bench`` runs them, and :func:`get_section` imports one only when it is asked for
(a section's imports, cvxpy or Dask, cost seconds). :func:`run_bench` measures the requested sections with the
BLAS of this process limited to one thread (threadpoolctl: nothing is set in the environment, and Dask's worker
processes start with one BLAS thread of their own), and :func:`format_bench` renders the document it returns.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["SECTION_MODULES", "SECTIONS", "BenchOptions", "Section", "format_bench", "get_section", "run_bench"]

#: Section name -> module defining its ``SECTION``, in the order they run.
SECTION_MODULES: dict[str, str] = {
    "model": "fwctl.bench.model",
    "closed_loop": "fwctl.bench.closed_loop",
    "lqr": "fwctl.bench.lqr",
    "mpc": "fwctl.bench.mpc",
    "mpc_backends": "fwctl.bench.mpc_backends",
    "export": "fwctl.bench.export",
    "ekf": "fwctl.bench.ekf",
    "campaign": "fwctl.bench.campaign",
    "nmpc": "fwctl.bench.nmpc",
    "gym": "fwctl.bench.gym",
    "analysis": "fwctl.bench.analysis",
    "analysis_speed": "fwctl.bench.analysis_speed",
    "rederive": "fwctl.bench.rederive",
}
SECTIONS: tuple[str, ...] = tuple(SECTION_MODULES)


@dataclass(frozen=True, slots=True)
class BenchOptions:
    """What every section is run with.

    Attributes
    ----------
    quick : bool
        Fewer repetitions and shorter flights (a smoke run; figures are noisier).
    cpu_time : bool
        Time the NMPC's phases in process CPU time (``time.process_time``) instead of wall time: on a shared
        machine it leaves out the time the process waits for a core, which dominates the wall-clock p99.
    baseline_checkout : Path or None
        ``closed_loop``: a source checkout of fwctl (e.g. the commit of the shipped baseline) measured
        alternately with this code in the same sitting (:func:`fwctl.bench.closed_loop.compare_checkouts`).
    """

    quick: bool = False
    cpu_time: bool = False
    baseline_checkout: Path | None = None

    def __post_init__(self) -> None:
        if self.baseline_checkout is not None and not (Path(self.baseline_checkout) / "fwctl").is_dir():
            raise ValueError(f"baseline_checkout {self.baseline_checkout}: not a source checkout (no fwctl/ in it)")


@dataclass(frozen=True, slots=True)
class Section:
    """One benchmark section.

    Attributes
    ----------
    name : str
        Its name in ``--sections`` and its key in the JSON document.
    summary : str
        One line: what it measures.
    run : callable
        ``run(options) -> document`` (JSON-serializable).
    format : callable
        ``format(document) -> lines`` of the readable table.
    """

    name: str
    summary: str
    run: Callable[[BenchOptions], Any]
    format: Callable[[Any], list[str]]


def get_section(name: str) -> Section:
    """The registered section ``name`` (its module is imported on first use).

    Raises
    ------
    KeyError
        For a name that is not one of :data:`SECTIONS`.
    """
    if name not in SECTION_MODULES:
        raise KeyError(f"unknown bench section {name!r}; sections: {', '.join(SECTIONS)}")
    sec = importlib.import_module(SECTION_MODULES[name]).SECTION
    if not isinstance(sec, Section) or sec.name != name:
        raise TypeError(f"{SECTION_MODULES[name]}.SECTION is not the Section {name!r}")
    return sec


def run_bench(sections: Sequence[str] = SECTIONS, options: BenchOptions | None = None) -> dict[str, Any]:
    """Measure the requested sections, BLAS on one thread; returns the ``fwctl bench --json`` document.

    Parameters
    ----------
    sections : sequence of str
        Names of :data:`SECTIONS`; run in the registry's order.
    options : BenchOptions, optional
        Default ``BenchOptions()``.

    Returns
    -------
    dict
        ``{name: document}`` for each requested section.

    Raises
    ------
    KeyError
        For a name that is not a section (before anything runs).
    """
    from fwctl.studies.campaign_run import one_blas_thread

    opts = options if options is not None else BenchOptions()
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        raise KeyError(f"unknown bench sections {sorted(unknown)}; sections: {', '.join(SECTIONS)}")
    wanted = [get_section(n) for n in SECTIONS if n in set(sections)]
    with one_blas_thread():
        return {s.name: s.run(opts) for s in wanted}


def format_bench(doc: dict[str, Any]) -> str:
    """Readable tables of :func:`run_bench`'s document, one block per section present."""
    blocks = ["\n".join(get_section(name).format(d)) for name, d in doc.items() if name in SECTION_MODULES]
    return "\n\n".join(blocks)
