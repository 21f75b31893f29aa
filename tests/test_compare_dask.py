"""The comparison on Dask: the same records and figures as flying the runs one after another in this process."""

from __future__ import annotations

import numpy as np
import pytest

from fwctl.cli import main
from fwctl.studies.compare import TIMING_FIELDS, CompareConfig, run_comparison


def _without_timing(rec: dict) -> dict:
    out = {k: v for k, v in rec.items() if k not in TIMING_FIELDS}
    out["metrics"] = {k: v for k, v in rec["metrics"].items() if k not in TIMING_FIELDS}
    return out


def test_dask_comparison_is_bit_identical_to_the_serial_one(tmp_path):
    """Two local workers (EKF runs behind the per-aircraft warm-up task) give records equal to the last bit
    (timing fields aside) and byte-identical figures, in the matrix order."""
    cfg = CompareConfig(aircraft=("aerosonde",), controllers=("pid", "lqr"), scenarios=("course-step",),
                        estimators=("truth", "ekf"), turbulence=("light",), duration=4.0, seeds=2)  # fmt: skip
    from fwctl.estimation.ekf_model import fused_steps

    misses = fused_steps.cache_info().misses
    serial = run_comparison(cfg, tmp_path / "serial", progress=False, n_workers=0).records
    assert fused_steps.cache_info().misses - misses <= 1  # one EKF build (or disk load) for both EKF runs
    dask = run_comparison(cfg, tmp_path / "dask", progress=False, n_workers=2).records
    # each turbulent case over its 2 seeds, consecutively, every run with its seed and its own file
    assert [(r["controller"], r["estimator"], r["seed"]) for r in dask] == [
        (c, e, s) for e in ("truth", "ekf") for c in ("pid", "lqr") for s in (0, 1)]
    assert len({r["run_file"] for r in dask}) == 8 and dask[1]["run_file"].endswith("_light_seed1.npz")
    assert dask[0]["metrics"]["course"]["rms_error"] != dask[1]["metrics"]["course"]["rms_error"]
    assert "error" not in serial[0] and serial[0]["metrics"]["course"]
    assert [_without_timing(r) for r in dask] == [_without_timing(r) for r in serial]
    figs = sorted(p.name for p in (tmp_path / "serial" / "figures").iterdir())
    assert figs == ["aerosonde_course-step_ekf_light.png", "aerosonde_course-step_truth_light.png"]
    for name in figs:
        png = (tmp_path / "serial" / "figures" / name).read_bytes()
        assert (tmp_path / "dask" / "figures" / name).read_bytes() == png
    for r in dask:  # the saved runs, compressed on the workers and written by the client
        with np.load(tmp_path / "dask" / r["run_file"]) as a, np.load(tmp_path / "serial" / r["run_file"]) as b:
            assert a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files
                                                  if k not in ("meta", "compute_time", "estimator_compute_time"))


def test_compare_cli_rejects_a_bad_worker_count(capsys):
    assert main(["compare", "--workers", "-1", "--aircraft", "aerosonde"]) == 2
    assert "--workers must be >= 0" in capsys.readouterr().err
    with pytest.raises(ValueError, match="n_workers"):
        run_comparison(CompareConfig(aircraft=("aerosonde",)), "/nonexistent-never-written", progress=False,
                       n_workers=-1)


def test_bench_compare_mix_task_is_one_comparison_run():
    """The campaign bench's task flies a case of the comparison's mix and returns its record (errors raise)."""
    from fwctl.bench.campaign import compare_mix_cases, compare_task
    from fwctl.studies.campaign_run import RunSpec

    cases = compare_mix_cases(quick=True)
    assert len(cases) == 6 and cases[0][2] == "ekf"  # the warm-up run of each worker builds its EKF
    assert {c[4] for c in cases} == {"pid", "lqr", "mpc"} and {c[2] for c in cases} == {"truth", "ekf"}
    rec = compare_task(RunSpec("r", 1, {"case": ["aerosonde", "course-step", "truth", "light", "pid"]}), duration=2.0)
    assert rec["controller"] == "pid" and not rec["diverged"] and rec["metrics"]["course"]
    with pytest.raises(RuntimeError, match="unknown"):
        compare_task(RunSpec("r", 1, {"case": ["aerosonde", "course-step", "truth", "light", "nope"]}), duration=2.0)
