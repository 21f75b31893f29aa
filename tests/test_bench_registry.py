"""The registry of ``fwctl bench``: sections as (run, format) pairs, BLAS limited at run time, baselines as data."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import types
from pathlib import Path

import pytest

import fwctl.bench.registry as registry
from fwctl.bench.closed_loop import compare_checkouts, load_baseline
from fwctl.bench.registry import SECTION_MODULES, SECTIONS, BenchOptions, Section, format_bench, get_section, run_bench

ROOT = Path(__file__).resolve().parents[1]


def test_every_section_is_registered_with_its_run_and_format():
    assert SECTIONS == ("model", "closed_loop", "lqr", "mpc", "mpc_backends", "export", "ekf", "campaign", "nmpc",
                        "gym", "analysis", "analysis_speed", "rederive")
    for name in SECTIONS:
        sec = get_section(name)
        assert isinstance(sec, Section) and sec.name == name and sec.summary
        assert callable(sec.run) and callable(sec.format)
    with pytest.raises(KeyError, match="unknown bench section 'plant'"):
        get_section("plant")
    with pytest.raises(KeyError, match="unknown bench sections"):
        run_bench(("model", "plant"))


@pytest.fixture
def fake_section(monkeypatch):
    """A registered section that records what it was run with and the BLAS threads it saw."""
    from threadpoolctl import threadpool_info

    seen: dict = {}

    def run(opts: BenchOptions) -> dict:
        seen["opts"] = opts
        seen["blas_threads"] = {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}
        return {"value": 3}

    mod = types.ModuleType("fake_bench_section")
    mod.SECTION = Section("fake", "a test section", run, lambda d: [f"fake value {d['value']}"])
    monkeypatch.setitem(sys.modules, "fake_bench_section", mod)
    monkeypatch.setattr(registry, "SECTION_MODULES", {**SECTION_MODULES, "fake": "fake_bench_section"})
    monkeypatch.setattr(registry, "SECTIONS", (*SECTIONS, "fake"))
    return seen


def test_run_bench_limits_blas_to_one_thread_and_passes_the_options(fake_section):
    import numpy as np  # noqa: F401  (BLAS is loaded before the bench runs: the limit is applied at run time)
    from threadpoolctl import threadpool_info, threadpool_limits

    with threadpool_limits(limits=2, user_api="blas"):  # a caller's setting, which the bench must override
        two = {i["filepath"] for i in threadpool_info() if i["user_api"] == "blas" and i["num_threads"] == 2}
        if not two:  # (a single-threaded build, as the OpenBLAS that scs ships, stays at 1 whatever is asked)
            pytest.skip("no BLAS here can be set to 2 threads, so a limit to 1 cannot be told from its default")
        doc = run_bench(("fake",), BenchOptions(quick=True, cpu_time=True))
    assert doc == {"fake": {"value": 3}}
    assert fake_section["opts"] == BenchOptions(quick=True, cpu_time=True)
    assert two <= set(fake_section["blas_threads"]) and set(fake_section["blas_threads"].values()) == {1}
    assert format_bench(doc) == "fake value 3"


def test_importing_the_bench_sets_no_environment_variable():
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    env["PYTHONPATH"] = str(ROOT)
    code = ("import importlib, os, fwctl.bench, fwctl.cli.bench\n"
            "from fwctl.bench.registry import SECTION_MODULES\n"
            "for m in SECTION_MODULES.values():\n    importlib.import_module(m)\n"
            "print(sorted(k for k in os.environ if k.endswith('_NUM_THREADS')))")  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_the_baseline_is_package_data():
    b = load_baseline()
    shipped = json.loads((ROOT / "fwctl" / "bench" / "baselines" / "closed_loop.json").read_text())
    assert b == shipped and b["commit"] and b["clock"] == "thread CPU time"
    assert b["per_step_total_s"] > b["per_step_plant_harness_s"] > b["plant_step_s"] > 0
    with pytest.raises(FileNotFoundError):
        load_baseline("no_such_baseline")


def test_baseline_checkout_must_be_a_source_checkout(tmp_path):
    with pytest.raises(ValueError, match="not a source checkout"):
        BenchOptions(baseline_checkout=tmp_path)
    assert BenchOptions(baseline_checkout=ROOT).baseline_checkout == ROOT


def test_checkout_probe_measures_the_imported_fwctl():
    """The probe's figures (in process here; ``compare_checkouts`` runs its source in a subprocess per checkout)."""
    from fwctl.bench.checkout_probe import measure

    r = measure(repeat=1)
    fields = {f"{k}_{s}" for k in ("total", "hold", "plant_step") for s in ("min_us", "median_us", "cpu_min_us")}
    assert set(r) == fields | {"load", "source"}
    assert Path(r["source"]) == ROOT / "fwctl"
    # thread CPU time never exceeds the wall clock of the same run; the PID run does the hold run's work and more
    assert 0 < r["plant_step_cpu_min_us"] and r["hold_cpu_min_us"] <= r["hold_min_us"] * (1 + 1e-9) + 1e-3


def test_compare_checkouts_refuses_what_is_not_a_checkout(tmp_path):
    with pytest.raises(ValueError, match="not a source checkout"):
        compare_checkouts(tmp_path, rounds=1, repeat=1)
    (tmp_path / "fwctl").mkdir()  # an empty package folder: the probe cannot import fwctl's closed loop from it
    with pytest.raises(RuntimeError, match="probe"):
        compare_checkouts(tmp_path, rounds=1, repeat=1)


def test_cli_refuses_a_bad_section_or_checkout_in_one_line(tmp_path, capsys):
    from fwctl.cli import main

    for argv, needle in ((["bench", "--sections", "plant"], "unknown bench section 'plant'"),
                         (["bench", "--sections", "closed_loop", "--baseline-checkout", str(tmp_path)],
                          "not a source checkout")):  # fmt: skip
        assert main(argv) == 2
        out, err = capsys.readouterr()
        assert out == "" and needle in err and len(err.strip().splitlines()) == 1 and err.startswith("fwctl bench:")
