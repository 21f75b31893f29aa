"""The controller comparison: every controller through every scenario, on true state and on EKF estimates, with
and without turbulence (:class:`CompareConfig`, :func:`run_comparison`), flown as independent tasks on Dask, on
the engine of the Monte-Carlo campaigns. The report is :mod:`fwctl.reports.compare`'s.

Every run of the matrix (aircraft x scenario x estimator x turbulence x controller) is one task,
:func:`fly_case`, a pure function of its case and seed; every figure (one per aircraft, scenario, estimator and
turbulence, the controllers on the same axes) is one more task that takes the runs' results where they are
and returns the PNG, which the client writes (so a remote cluster needs no shared file system).
:func:`fly_comparison` submits them to a ``LocalCluster`` of ``n_workers`` processes (the default) or to an
existing scheduler (``scheduler="tcp://host:port"``), with the campaign's progress bar, and returns the records
in the order of the cases, so the report is the same whatever order the runs finished in. ``n_workers=0``
flies everything in this process, one run after another (the serial reference: the records are bit-identical,
apart from the timing fields ``wall_time_s`` and ``compute_time_*``).

The aircraft, the scenarios and the EKF's compiled functions are cached per process (``functools.lru_cache``
here and in :func:`fwctl.estimation.ekf_model.fused_steps`), so a worker builds or loads each aircraft's filter
once, not once per run. Before the first EKF run of an aircraft, one task per aircraft
(:func:`warm_estimator`) builds that filter (or loads it from the disk cache): two workers never compile the
same filter at the same time, and the truth runs go on meanwhile.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import sys
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fwctl.model.params import Aircraft, load_aircraft
from fwctl.sim.harness import Trajectory
from fwctl.sim.runner import fly_scenario, start_condition
from fwctl.sim.runs import slug
from fwctl.sim.scenario import DEFAULT_SEED, SCENARIOS, Scenario, StartOverride, load_scenario, standard_scenario
from fwctl.studies.robustness import RobustnessStudy, robustness_study
from fwctl.studies.seeds import seeds_of

__all__ = [
    "Case",
    "CompareConfig",
    "Comparison",
    "Settings",
    "case_seeds",
    "cases",
    "scenario_label",
    "scenario_turbulence",
    "fly_case",
    "fly_comparison",
    "plot_group",
    "record_and_file",
    "render_group",
    "robustness_studies",
    "run_comparison",
    "warm_estimator",
    "TIMING_FIELDS",
]

#: One run of the matrix: (aircraft, scenario, estimator, turbulence, controller).
Case = tuple[str, str, str, str, str]

#: Record and metric fields that are wall-clock measurements (they differ between any two runs).
TIMING_FIELDS = (
    "wall_time_s",
    "compute_time_median_s",
    "compute_time_p99_s",
    "estimator_compute_time_median_s",
    "estimator_compute_time_p99_s",
)


@dataclass(frozen=True)
class Settings:
    """What every run of a comparison shares.

    Attributes
    ----------
    seed : int
        Seed of the turbulence and the sensors.
    va, altitude, gamma : float or None
        Start airspeed [m/s], altitude [m] and flight-path angle [rad]; None: the scenario's, then the aircraft's.
    duration : float, optional
        Flight time [s]; default each scenario's.
    save_runs : bool
        Save every run's time series under ``out_dir/runs`` (written by the client).
    compute_delay : bool
        One controller sample of computation delay in every run (:func:`fwctl.sim.harness.run`); the MPC and
        NMPC are told (``delay_compensation`` of :func:`fwctl.design.registry.make_controller`) and predict
        from the state one sample ahead.
    scheduled : bool
        Fly the scheduled designs (``scheduled`` of :func:`fwctl.design.registry.make_controller`).
    """

    seed: int = DEFAULT_SEED
    va: float | None = None
    altitude: float | None = None
    gamma: float | None = None
    duration: float | None = None
    save_runs: bool = True
    compute_delay: bool = False
    scheduled: bool = False


@functools.lru_cache(maxsize=8)
def _aircraft(name: str) -> Aircraft:
    return load_aircraft(name)


@functools.lru_cache(maxsize=128)
def _scenario(aircraft: str, scenario: str, wind: str, s: Settings) -> Scenario:
    return load_scenario(scenario, _aircraft(aircraft), wind=wind, seed=s.seed, duration=s.duration,
                         start=StartOverride(s.va, s.altitude, s.gamma))  # fmt: skip


def fly_case(case: Case, settings: Settings) -> tuple[dict[str, Any], Trajectory | None, str | None]:
    """Fly one run of the comparison.

    Parameters
    ----------
    case : Case
        (aircraft name or path, scenario name or file, estimator, turbulence level, controller).
    settings : Settings
        Seed, start condition and duration of every run.

    Returns
    -------
    (dict, Trajectory or None, str or None)
        The run's record (names, ``start``, ``diverged``, ``reason``, ``verdict``, ``verdict_detail``,
        ``metrics``, ``wall_time_s`` [s];
        ``error`` if the run raised, e.g. a controller design failure, which is recorded, not raised), its
        trajectory (None after an error) and the scenario's source file.
    """
    ac_name, sc_name, est, wind, ctrl = case
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"aircraft": ac_name, "scenario": sc_name, "controller": ctrl, "estimator": est,
                           "wind": wind, "seed": settings.seed}  # fmt: skip
    traj = source = None
    try:
        sc = _scenario(ac_name, sc_name, wind, settings)
        rec["start"] = start_condition(sc)
        # the predictive controllers learn of the delay from the comparison's configuration
        res = fly_scenario(
            sc, ctrl, est, compute_delay=settings.compute_delay, delay_compensation=settings.compute_delay,
            **({"scheduled": True} if settings.scheduled else {}),
        )
    except Exception as exc:  # noqa: BLE001 - recorded, the comparison goes on
        rec.update(
            error=f"{type(exc).__name__}: {exc}",
            diverged=True,
            reason="error",
            metrics={},
            verdict="error",
            verdict_detail=f"{type(exc).__name__}: {exc}",
        )
    else:
        s = res.summary()
        rec.update(
            diverged=s["diverged"],
            reason=s["reason"],
            verdict=s["verdict"],
            verdict_detail=s["verdict_detail"],
            metrics=s["metrics"],
            compute_delay=s["compute_delay"],
        )
        traj, source = res.trajectory, res.scenario.source
    rec["wall_time_s"] = time.perf_counter() - t0
    return rec, traj, source


def _run_file(rec: dict[str, Any]) -> str:
    """Where a run is saved, relative to the report folder (a turbulent run's name ends in its seed)."""
    seed = "" if rec["wind"] == "none" else f"_seed{rec['seed']}"
    return (
        f"runs/{slug(rec['aircraft'])}_{slug(rec['scenario'])}_{slug(rec['controller'])}_{rec['estimator']}_"
        f"{rec['wind']}{seed}.npz"
    )


#: The sample stride of a saved turbulent run (:func:`fwctl.sim.runs.save_run`'s ``every``): every second
#: sample (50 Hz at the 0.01 s plant step). Turbulence and sensor noise put new information in every sample (a
#: turbulent run's file is 10x a calm one's), so a stride, not a coarser quantization, is what shrinks it: the 400
#: turbulent runs of the main job 30.6 -> 20.4 MB. A calm run keeps every sample. The flown metrics and verdict
#: of every run are in its file's metadata and in ``results.json``.
TURBULENT_EVERY = 2


def _every(rec: dict[str, Any]) -> int:
    """The sample stride a run is saved with: :data:`TURBULENT_EVERY` in turbulence, else 1."""
    return 1 if rec.get("wind", "none") == "none" else TURBULENT_EVERY


def _write_run(path: Path, rec: dict[str, Any], traj: Trajectory, source: str | None) -> None:
    from fwctl.sim.runs import save_run

    save_run(path, traj, every=_every(rec), estimator=rec["estimator"], wind=rec["wind"], seed=rec["seed"],
             start=rec["start"], scenario_file=source, metrics=rec["metrics"], verdict=rec.get("verdict"),
             verdict_detail=rec.get("verdict_detail"))  # fmt: skip


def _save(out: Path, rec: dict[str, Any], traj: Trajectory, source: str | None) -> str:
    """Save one run under ``out/runs``; returns its path relative to ``out``."""
    rel = _run_file(rec)
    _write_run(out / rel, rec, traj, source)
    return rel


def record_and_file(
    run: tuple[dict[str, Any], Trajectory | None, str | None], save: bool
) -> tuple[dict[str, Any], bytes | None]:
    """On the worker that holds a run: its record and, if ``save``, its ``.npz`` file's bytes.

    The client receives these instead of the trajectory: the compression runs in parallel on the workers and
    the client only writes the bytes (wherever the workers run).
    """
    import tempfile

    rec, traj, source = run
    if not save or traj is None:
        return rec, None
    with tempfile.TemporaryDirectory(prefix="fwctl-run-") as tmp:
        path = Path(tmp) / "run.npz"
        _write_run(path, rec, traj, source)
        return rec, path.read_bytes()


def warm_estimator(aircraft: str) -> float:
    """Build (or load from the disk cache) the EKF of an aircraft in this process; returns the time taken [s]."""
    from fwctl.sim.estimator import make_estimator

    t0 = time.perf_counter()
    ac = _aircraft(aircraft)
    make_estimator(ac, standard_scenario("altitude-step", ac))
    return time.perf_counter() - t0


def plot_group(path: str | Path, title: str, *runs: tuple[dict[str, Any], Trajectory | None, Any]) -> str | None:
    """The figure of one group of runs (their trajectories on the same axes); None if none of them flew."""
    from fwctl.plotting.figure import save_figure
    from fwctl.plotting.runs import plot_runs

    trajs = [run[1] for run in runs if run[1] is not None]
    if not trajs:
        return None
    return str(save_figure(plot_runs(trajs, title=title), path))


def render_group(title: str, *runs: tuple[dict[str, Any], Trajectory | None, Any]) -> bytes | None:
    """:func:`plot_group` on a worker: the PNG's bytes (the client writes the file, wherever the worker runs)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="fwctl-compare-") as tmp:
        path = plot_group(Path(tmp) / "figure.png", title, *runs)
        return None if path is None else Path(path).read_bytes()


def _groups(cases: Sequence[Case]) -> dict[tuple[str, str, str, str], list[int]]:
    """The runs of each figure: per (aircraft, scenario, estimator, turbulence), each case's first run (seed)."""
    groups: dict[tuple[str, str, str, str], list[int]] = {}
    seen: set[Case] = set()
    for i, case in enumerate(cases):
        if case not in seen:
            seen.add(case)
            groups.setdefault(case[:4], []).append(i)
    return groups


def _figure(out: Path, key: tuple[str, str, str, str]) -> tuple[Path, str]:
    ac, sc, est, wind = key
    return out / "figures" / f"{slug(ac)}_{slug(sc)}_{est}_{wind}.png", f"{ac}: {sc} ({est} state, turbulence {wind})"


def fly_comparison(
    cases: Sequence[Case],
    out_dir: str | Path,
    settings: Settings = Settings(),
    *,
    seeds: Sequence[int] | None = None,
    progress: bool = True,
    n_workers: int = 2,
    scheduler: str | None = None,
) -> list[dict[str, Any]]:
    """Fly every case, write one figure per group, and return the records in the order of ``cases``.

    A case may appear several times with different ``seeds`` (a turbulent case over N seeds); the figure of a
    group shows each case's first run.

    Parameters
    ----------
    cases : sequence of Case
        The runs.
    out_dir : path-like
        Folder of the report; figures go to ``out_dir/figures``, the runs' time series to ``out_dir/runs``.
    settings : Settings
        What every run shares (seed, start condition, duration, whether to save the runs).
    seeds : sequence of int, optional
        The seed of each case (same length as ``cases``); default ``settings.seed`` for all.
    progress : bool
        Show the progress bar (tqdm, on stderr).
    n_workers : int
        Worker processes of the local cluster; 0 flies the runs in this process, one after another.
        Ignored with ``scheduler``.
    scheduler : str, optional
        Address (or ``*.json`` scheduler file) of an existing Dask scheduler.

    Returns
    -------
    list of dict
        One record per case (see :func:`fly_case`).

    Raises
    ------
    ValueError
        On a bad worker count.
    """
    from tqdm import tqdm

    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 0:
        raise ValueError(f"n_workers must be an int >= 0, got {n_workers!r}")
    if seeds is not None and len(seeds) != len(cases):
        raise ValueError(f"one seed per case: {len(seeds)} seeds for {len(cases)} cases")
    per = [settings] * len(cases) if seeds is None else [dataclasses.replace(settings, seed=int(s)) for s in seeds]
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    groups = _groups(cases)
    bar = tqdm(total=len(cases), desc="compare", unit="run", file=sys.stderr, disable=not progress,
               dynamic_ncols=True)  # fmt: skip
    with bar:
        if n_workers == 0 and scheduler is None:
            results = []
            for case, st in zip(cases, per, strict=True):
                bar.set_postfix_str(" ".join(case), refresh=False)
                results.append(fly_case(case, st))
                _keep(out, settings, *results[-1])
                bar.update(1)
            for key, idx in groups.items():
                plot_group(*_figure(out, key), *(results[i] for i in idx))
            return [rec for rec, _, _ in results]
        return _fly_on_dask(cases, groups, out, per, bar, n_workers, scheduler)


def _keep(out: Path, settings: Settings, rec: dict[str, Any], traj: Trajectory | None, source: str | None) -> None:
    if settings.save_runs and traj is not None:
        rec["run_file"] = _save(out, rec, traj, source)


def _fly_on_dask(
    cases: Sequence[Case],
    groups: dict[tuple[str, str, str, str], list[int]],
    out: Path,
    per: Sequence[Settings],
    bar: Any,
    n_workers: int,
    scheduler: str | None,
) -> list[dict[str, Any]]:
    from distributed import as_completed

    from fwctl.studies.campaign import open_client

    token = uuid.uuid4().hex[:8]  # keys unique per call: comparisons sharing a scheduler never collide
    records: list[dict[str, Any] | None] = [None] * len(cases)
    runs: dict[str, int] = {}  # future key -> case index
    futures: dict[int, Any] = {}  # case index -> future, kept until its group's figure is submitted
    left = {key: len(idx) for key, idx in groups.items()}
    group_of = {i: key for key, idx in groups.items() for i in idx}
    with open_client(scheduler, max(n_workers, 1)) as client:

        def submit(idx: Sequence[int]) -> list[Any]:
            futs = client.map(fly_case, [cases[i] for i in idx], [per[i] for i in idx], pure=False,
                              key=[f"fwctl_compare-{token}-{i}" for i in idx])  # fmt: skip
            small = client.map(record_and_file, futs, save=per[0].save_runs, pure=False,
                               key=[f"fwctl_compare-{token}-{i}-record" for i in idx])  # fmt: skip
            for i, f, g in zip(idx, futs, small, strict=True):
                runs[g.key] = i
                if i in group_of:  # kept until its group's figure is submitted
                    futures[i] = f
            return small

        ekf_aircraft = sorted({c[0] for c in cases if c[2] == "ekf"})
        held = {a: [i for i, c in enumerate(cases) if c[2] == "ekf" and c[0] == a] for a in ekf_aircraft}
        warm = {client.submit(warm_estimator, a, pure=False, key=f"fwctl_compare-{token}-warm-{a}"): a
                for a in ekf_aircraft}  # fmt: skip
        first = [i for i, c in enumerate(cases) if c[2] != "ekf"]
        plots = []
        n_err = 0
        pending = as_completed([*warm, *submit(first)], loop=client.loop, with_results=False)
        for fut in pending:
            if fut in warm:  # the filter is built (a failure here shows again, recorded, in each EKF run)
                pending.update(submit(held.pop(warm.pop(fut))))
                fut.release()
                continue
            i = runs.pop(fut.key)
            rec, npz = fut.result()
            fut.release()
            if npz is not None:
                rec["run_file"] = rel = _run_file(rec)
                (out / rel).parent.mkdir(parents=True, exist_ok=True)
                (out / rel).write_bytes(npz)
            records[i] = rec
            bar.update(1)
            if "error" in rec:
                n_err += 1
                bar.set_postfix(errors=n_err, refresh=False)
            key = group_of.get(i)
            if key is None:  # a further seed of a case: not in the figure
                continue
            left[key] -= 1
            if left[key] == 0:  # the figure takes the trajectories from the workers that hold them
                path, title = _figure(out, key)
                plots.append(
                    (
                        path,
                        client.submit(
                            render_group,
                            title,
                            *(futures.pop(j) for j in groups[key]),
                            pure=False,
                            key=f"fwctl_compare-{token}-plot-{len(plots)}",
                        ),
                    )
                )
        for path, png in zip([p for p, _ in plots], client.gather([f for _, f in plots]), strict=True):
            if png is not None:
                path.write_bytes(png)
    return [r for r in records if r is not None]


@dataclass(frozen=True)
class CompareConfig:
    """What the comparison flies.

    Attributes
    ----------
    aircraft : tuple of str
        Aircraft names or paths.
    controllers : tuple of str
        Controller names, or ``module:Factory`` / ``file.py:Factory`` references to a user's controller.
    scenarios : tuple of str
        Standard scenario names or paths of scenario files.
    estimators : tuple of str
        ``truth`` and/or ``ekf``.
    turbulence : tuple of str
        Turbulence levels for the step scenarios (``gust-rejection`` always flies in moderate turbulence).
    seed : int
        Seed of turbulence and sensors (the first of a turbulent case's seeds).
    seeds : int
        Seeds of each turbulent case, ``seed .. seed + seeds - 1`` (calm cases are deterministic and fly
        once); the report gives each case's medians, ranges and majority verdict
        (:func:`fwctl.studies.seeds.case_records`), ``results.json`` every run with its ``seed``.
    va, altitude, gamma : float or None
        Start airspeed [m/s], altitude [m] and flight-path angle [rad] of every run; None: the scenario's
        ``[start]``, then the aircraft file's ``[cruise]`` (level flight).
    save_runs : bool
        Save every run's time series as ``runs/<case>.npz`` beside ``results.json`` (``run_file`` in each record).
    duration : float, optional
        Flight time of every run [s]; default each scenario's.
    robustness_runs : int
        Perturbed aircraft of the robustness section's worst case (:mod:`fwctl.studies.robustness`; 0: nominal
        margins only).
    compute_delay : bool
        Fly with one controller sample of computation delay (:func:`fwctl.sim.harness.run`; default on, and
        the report says so).
    linear_scenarios : tuple of str
        Scenarios of the robustness section's linear prediction beside the flight, per design with a linear model
        (:func:`fwctl.reports.robustness.linear_vs_flown_lines`; the first gets figures); empty: none.
    scheduled : bool
        Fly the scheduled designs (:data:`fwctl.design.registry.SCHEDULED`; the robustness section analyses the
        fixed designs).
    """

    aircraft: tuple[str, ...] = ("aerosonde", "cessna172")
    controllers: tuple[str, ...] = ("pid", "lqr", "mpc", "nmpc")
    scenarios: tuple[str, ...] = SCENARIOS
    estimators: tuple[str, ...] = ("truth", "ekf")
    turbulence: tuple[str, ...] = ("none", "light")
    seed: int = DEFAULT_SEED
    seeds: int = 5
    va: float | None = None
    altitude: float | None = None
    gamma: float | None = None
    save_runs: bool = True
    duration: float | None = None
    robustness_runs: int = 20
    compute_delay: bool = True
    linear_scenarios: tuple[str, ...] = ("altitude-step", "course-step")
    scheduled: bool = False


def scenario_label(sc: str) -> str:
    """How the report names a scenario: a standard one by its name, a scenario file by the ``name`` it states."""
    from fwctl.sim.scenario_file import SHIPPED_SCENARIOS, read_scenario

    if sc in SHIPPED_SCENARIOS:
        return sc
    raw, _ = read_scenario(sc)
    return str(raw.get("name", sc))


def scenario_turbulence(sc: str, levels: tuple[str, ...]) -> tuple[str, ...]:
    """The turbulence levels a scenario is flown in: the one its file states when that is not ``"none"`` (the
    turbulence is part of the scenario, as in ``gust-rejection``), else every one of ``levels``."""
    from fwctl.sim.scenario_file import read_scenario

    raw, _ = read_scenario(sc)
    wind = raw.get("wind", {})
    level = wind.get("turbulence", "none") if isinstance(wind, dict) else "none"
    return levels if level == "none" else (str(level),)


def cases(cfg: CompareConfig) -> list[Case]:
    """The runs of the comparison matrix, in the report's order: aircraft x scenario x estimator x turbulence x
    controller (a scenario whose file states a turbulence, as ``gust-rejection``'s moderate, only in that one:
    :func:`scenario_turbulence`), a turbulent case once per seed, consecutively (:func:`case_seeds` gives the
    seeds)."""
    return [case for case, _ in _matrix(cfg)]


def case_seeds(cfg: CompareConfig) -> list[int]:
    """The seed of each run of :func:`cases` (:func:`fwctl.studies.seeds.seeds_of`)."""
    return [seed for _, seed in _matrix(cfg)]


def _matrix(cfg: CompareConfig) -> list[tuple[Case, int]]:
    out = []
    winds_of = {sc: scenario_turbulence(sc, cfg.turbulence) for sc in cfg.scenarios}
    for ac, sc, est in itertools.product(cfg.aircraft, cfg.scenarios, cfg.estimators):
        winds = winds_of[sc]
        for wind, ctrl in itertools.product(winds, cfg.controllers):
            out += [((ac, sc, est, wind, ctrl), s) for s in seeds_of(wind, cfg.seed, cfg.seeds)]
    return out


@dataclass(frozen=True)
class Comparison:
    """The result of :func:`run_comparison`.

    Attributes
    ----------
    config : CompareConfig
        What was flown.
    records : tuple of dict
        One record per run (:func:`fly_case`), in the order of :func:`cases`, with ``run_file`` where the run was
        saved.
    elapsed_s : float
        Wall time of the flights and their figures [s].
    """

    config: CompareConfig
    records: tuple[dict[str, Any], ...]
    elapsed_s: float

    def to_json(self) -> dict[str, Any]:
        """The ``results.json`` document: ``{"config": the configuration's fields, "runs": the records}``."""
        return {"config": dict(vars(self.config)), "runs": list(self.records)}

    def verdict_counts(self) -> dict[str, int]:
        """How many runs got each verdict (``-`` for a record without one), in the order first met."""
        out: dict[str, int] = {}
        for r in self.records:
            out[r.get("verdict", "-")] = out.get(r.get("verdict", "-"), 0) + 1
        return out


def run_comparison(
    cfg: CompareConfig,
    out_dir: str | Path,
    progress: bool = True,
    *,
    n_workers: int = 2,
    scheduler: str | None = None,
) -> Comparison:
    """Fly the comparison matrix and write the runs' figures (and their time series).

    The runs are independent tasks on Dask (:func:`fly_comparison`): a ``LocalCluster`` of
    ``n_workers`` processes, or the existing ``scheduler``; ``n_workers=0`` flies them in this process. The
    records come in the matrix order whatever order the runs finish in. A run that raises (e.g. a controller
    design failure) is recorded with its error; the others go on. The report is
    :func:`fwctl.reports.compare.write_report`'s.
    """
    settings = Settings(seed=cfg.seed, va=cfg.va, altitude=cfg.altitude, gamma=cfg.gamma, duration=cfg.duration,
                        save_runs=cfg.save_runs, compute_delay=cfg.compute_delay,
                        scheduled=cfg.scheduled)  # fmt: skip
    t0 = time.perf_counter()
    records = fly_comparison(cases(cfg), out_dir, settings, seeds=case_seeds(cfg), progress=progress,
                             n_workers=n_workers, scheduler=scheduler)  # fmt: skip
    return Comparison(cfg, tuple(records), time.perf_counter() - t0)


def robustness_studies(cfg: CompareConfig) -> dict[str, RobustnessStudy]:
    """The robustness study of every aircraft of the comparison (:func:`fwctl.studies.robustness.robustness_study`
    at the runs' start condition, with their computation delay; ``cfg.robustness_runs`` perturbed aircraft and the
    linear prediction of ``cfg.linear_scenarios``)."""
    start = StartOverride(cfg.va, cfg.altitude, cfg.gamma)
    return {ac: robustness_study(ac, cfg.controllers, runs=cfg.robustness_runs, va=cfg.va, altitude=cfg.altitude,
                                 gamma=cfg.gamma, compute_delay=cfg.compute_delay,
                                 linear_scenarios=cfg.linear_scenarios, start=start)
            for ac in cfg.aircraft}  # fmt: skip
