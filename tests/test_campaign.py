"""Tests of the Monte-Carlo campaign runner (fwctl.studies.campaign) on real Dask clusters over loopback.

External clusters are a ``dask scheduler`` and ``dask worker --no-nanny`` processes started here, each in its
own process group; finalizers kill the groups even when a test fails. Every wait is bounded.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import dask
import numpy as np
import pytest
from campaign_tasks import crashing_task, expected_result, failing_task, flaky_task, sleepy_task

from fwctl.studies.campaign import CampaignAbortedError, measure_throughput, run_campaign
from fwctl.studies.campaign_run import RunSpec, draw_specs, execute_run
from fwctl.studies.campaign_store import (
    META_NAME,
    RESULTS_NAME,
    CampaignLockedError,
    ResultWriter,
    directory_lock,
    load_results,
    scan_results,
    summarize,
)

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parent
STARTUP_TIMEOUT_S = 60.0  # generous bound for process start on a loaded 2-core machine
CAMPAIGN_TIMEOUT_S = 60.0  # no campaign below needs more than a few seconds; this only bounds a hang


# ----------------------------------------------------------------------------------------------------------
# process management


def _env() -> dict[str, str]:
    env = dict(os.environ)
    parts = [str(REPO_ROOT), str(TESTS_DIR), env.get("PYTHONPATH", "")]
    env["PYTHONPATH"] = os.pathsep.join(p for p in parts if p)
    env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def _kill_group(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:  # pragma: no cover - the kernel reaps SIGKILLed processes promptly
        pass


@dataclass
class Cluster:
    """A scheduler and workers running as separate process groups."""

    log_dir: Path
    scheduler_file: Path
    address: str = ""
    procs: list[subprocess.Popen[bytes]] = field(default_factory=list)
    workers: list[subprocess.Popen[bytes]] = field(default_factory=list)

    def spawn(self, args: list[str], name: str) -> subprocess.Popen[bytes]:
        log = open(self.log_dir / f"{name}.log", "wb")  # the child keeps its own descriptor
        proc = subprocess.Popen(
            [sys.executable, *args], stdout=log, stderr=subprocess.STDOUT, env=_env(), start_new_session=True
        )
        log.close()
        self.procs.append(proc)
        return proc

    def start_scheduler(self) -> None:
        self.spawn(
            [
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--dashboard-address",
                "127.0.0.1:0",
                "--scheduler-file",
                str(self.scheduler_file),
            ],
            "scheduler",
        )
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while time.monotonic() < deadline:
            try:
                self.address = json.loads(self.scheduler_file.read_text())["address"]
                return
            except (OSError, ValueError, KeyError):
                if self.procs[0].poll() is not None:
                    log = (self.log_dir / "scheduler.log").read_text()
                    raise RuntimeError(f"scheduler exited: {log}") from None
                time.sleep(0.05)
        raise TimeoutError("scheduler did not write its scheduler file")

    def add_workers(self, n: int) -> None:
        from distributed import Client

        for _ in range(n):
            i = len(self.workers)
            self.workers.append(
                self.spawn(
                    [
                        "-m",
                        "distributed.cli.dask_worker",
                        "--scheduler-file",
                        str(self.scheduler_file),
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                        "--dashboard-address",
                        "127.0.0.1:0",
                        "--host",
                        "127.0.0.1",
                        "--name",
                        f"w{i}",
                        "--death-timeout",
                        "30",
                    ],
                    f"worker{i}",
                )
            )
        with Client(self.address, set_as_default=False, timeout=STARTUP_TIMEOUT_S) as client:
            client.wait_for_workers(len(self.workers), timeout=STARTUP_TIMEOUT_S)

    def stop(self) -> None:
        for proc in reversed(self.procs):
            _kill_group(proc)


def _start_cluster(tmp: Path, n_workers: int) -> Cluster:
    cluster = Cluster(log_dir=tmp, scheduler_file=tmp / "scheduler.json")
    try:
        cluster.start_scheduler()
        cluster.add_workers(n_workers)
    except BaseException:
        cluster.stop()
        raise
    return cluster


@pytest.fixture(scope="module")
def shared_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    """Scheduler + 2 workers shared by the tests that do not kill anything."""
    cluster = _start_cluster(tmp_path_factory.mktemp("shared_cluster"), n_workers=2)
    yield cluster
    cluster.stop()


@pytest.fixture
def own_cluster(tmp_path: Path, request: pytest.FixtureRequest) -> Callable[[int], Cluster]:
    """Factory for a private cluster, killed at the end of the test even on failure."""

    def make(n_workers: int) -> Cluster:
        log_dir = tmp_path / "cluster"
        log_dir.mkdir()
        cluster = Cluster(log_dir=log_dir, scheduler_file=log_dir / "scheduler.json")
        request.addfinalizer(cluster.stop)
        cluster.start_scheduler()
        cluster.add_workers(n_workers)
        return cluster

    return make


# ----------------------------------------------------------------------------------------------------------
# helpers


def _specs(n: int, **params: Any) -> list[RunSpec]:
    return draw_specs(n, 2024, lambda rng: {"gain": float(rng.uniform(0.5, 1.5)), **params})


def _raw_ids(out: Path) -> Counter[str]:
    """run_id counts over every line of the results file (strict JSON per line)."""
    lines = (out / RESULTS_NAME).read_text().splitlines()
    return Counter(json.loads(line)["run_id"] for line in lines)


def _check_complete(out: Path, specs: list[RunSpec]) -> list[dict[str, Any]]:
    """Every spec recorded exactly once, with status ok and the expected result."""
    counts = _raw_ids(out)
    assert counts == Counter(s.run_id for s in specs)
    records = {r["run_id"]: r for r in load_results(out)}
    for s in specs:
        rec = records[s.run_id]
        assert rec["status"] == "ok", rec["error"]
        assert rec["seed"] == s.seed and rec["params"] == s.params
        assert rec["result"] == expected_result(s)  # exact: JSON round-trips floats exactly
    return list(records.values())


# ----------------------------------------------------------------------------------------------------------
# 1. campaign through an external scheduler


def test_campaign_through_external_scheduler(shared_cluster: Cluster, tmp_path: Path) -> None:
    specs = _specs(8, sleep_s=0.05)
    out = tmp_path / "camp"
    summary = run_campaign(
        specs, sleepy_task, out, scheduler=shared_cluster.address, progress=False, timeout=CAMPAIGN_TIMEOUT_S
    )
    assert (summary.n_run, summary.n_ok, summary.n_error, summary.n_skipped) == (8, 8, 0, 0)
    records = _check_complete(out, specs)
    worker_pids = {p.pid for p in shared_cluster.workers}
    assert {r["pid"] for r in records} <= worker_pids  # ran on the external workers, not in this process
    meta = json.loads((out / META_NAME).read_text())
    assert meta["scheduler"] == shared_cluster.address
    assert meta["n_specs"] == 8 and meta["task"] == "campaign_tasks:sleepy_task"
    assert meta["status"] == "finished" and meta["finished"] is not None

    # A complete campaign resumes without contacting any cluster: this address has no listener.
    before = (out / RESULTS_NAME).read_bytes()
    again = run_campaign(specs, sleepy_task, out, scheduler="tcp://127.0.0.1:9", progress=False)
    assert (again.n_run, again.n_skipped, again.n_ok) == (0, 8, 8)
    assert (out / RESULTS_NAME).read_bytes() == before
    assert len(json.loads((out / META_NAME).read_text())["sessions"]) == 2


# ----------------------------------------------------------------------------------------------------------
# 2. a worker dies mid-campaign


def test_worker_killed_mid_campaign(own_cluster: Callable[[int], Cluster], tmp_path: Path) -> None:
    cluster = own_cluster(2)
    victim = cluster.workers[0]
    markers = tmp_path / "markers"
    markers.mkdir()
    specs = _specs(12, sleep_s=0.4, marker_dir=str(markers))
    seen: list[dict[str, Any]] = []
    killed: dict[str, Any] = {}

    def kill_victim_mid_run(rec: dict[str, Any]) -> None:
        seen.append(rec)
        if killed or len(seen) < 3 or not any(r["pid"] == victim.pid for r in seen):
            return
        recorded = {r["run_id"] for r in seen}
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            # A run the victim started less than 0.2 s ago (of 0.4 s) is surely still in flight.
            fresh = [
                m.name.split(".")[0]
                for m in markers.glob(f"*.{victim.pid}.start")
                if m.name.split(".")[0] not in recorded and time.time() - m.stat().st_mtime < 0.2
            ]
            if fresh:
                _kill_group(victim)
                killed.update(run_ids=fresh, at=len(seen))
                return
            time.sleep(0.01)

    summary = run_campaign(
        specs,
        sleepy_task,
        tmp_path / "camp",
        scheduler=cluster.address,
        progress=False,
        on_result=kill_victim_mid_run,
        timeout=CAMPAIGN_TIMEOUT_S,
    )
    assert killed, "the victim never started a run to interrupt"
    assert victim.poll() is not None
    assert summary.n_ok == 12 and summary.n_error == 0
    records = {r["run_id"]: r for r in _check_complete(tmp_path / "camp", specs)}
    survivor = cluster.workers[1].pid
    for rid in killed["run_ids"]:  # the runs lost with the victim were re-executed by the survivor
        assert records[rid]["pid"] == survivor
    assert all(r["pid"] == survivor for r in seen[killed["at"] :])


# ----------------------------------------------------------------------------------------------------------
# 3. interrupt and resume


def test_interrupt_then_resume_runs_only_missing(shared_cluster: Cluster, tmp_path: Path) -> None:
    specs = _specs(10, sleep_s=0.1)
    out = tmp_path / "camp"
    first: list[str] = []

    def interrupt_after_four(rec: dict[str, Any]) -> None:
        first.append(rec["run_id"])
        if len(first) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(
            specs,
            sleepy_task,
            out,
            scheduler=shared_cluster.address,
            progress=False,
            on_result=interrupt_after_four,
            timeout=CAMPAIGN_TIMEOUT_S,
        )
    assert sorted(_raw_ids(out)) == sorted(first)
    assert json.loads((out / META_NAME).read_text())["status"] == "interrupted"
    snapshot = (out / RESULTS_NAME).read_bytes()

    second: list[str] = []
    summary = run_campaign(
        specs,
        sleepy_task,
        out,
        scheduler=shared_cluster.address,
        progress=False,
        on_result=lambda r: second.append(r["run_id"]),
        timeout=CAMPAIGN_TIMEOUT_S,
    )
    assert sorted(second) == sorted({s.run_id for s in specs} - set(first))
    assert (summary.n_skipped, summary.n_run, summary.n_ok) == (4, 6, 10)
    assert (out / RESULTS_NAME).read_bytes().startswith(snapshot)  # first results byte-for-byte untouched
    _check_complete(out, specs)
    meta = json.loads((out / META_NAME).read_text())
    assert [s["status"] for s in meta["sessions"]] == ["interrupted", "finished"]


_CLIENT_SCRIPT = textwrap.dedent(
    """
    import sys
    from campaign_tasks import sleepy_task
    from fwctl.studies.campaign import run_campaign
    from fwctl.studies.campaign_run import draw_specs
    specs = draw_specs(12, 2024, lambda rng: {"gain": float(rng.uniform(0.5, 1.5)), "sleep_s": 0.15})
    run_campaign(specs, sleepy_task, sys.argv[1], scheduler=sys.argv[2], progress=False)
    """
)


def test_client_killed_then_resume_repairs_torn_line(shared_cluster: Cluster, tmp_path: Path) -> None:
    out = tmp_path / "camp"
    specs = _specs(12, sleep_s=0.15)  # the same draws as the client script
    client = Cluster(log_dir=tmp_path, scheduler_file=shared_cluster.scheduler_file)
    proc = client.spawn(["-c", _CLIENT_SCRIPT, str(out), shared_cluster.address], "client")
    try:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / RESULTS_NAME).exists() and len((out / RESULTS_NAME).read_bytes().splitlines()) >= 3:
                break
            time.sleep(0.01)
        assert proc.poll() is None, (tmp_path / "client.log").read_text()
        _kill_group(proc)
    finally:
        client.stop()
    lines = (out / RESULTS_NAME).read_bytes().splitlines(keepends=True)
    assert 3 <= len(lines) < 12
    survivors = b"".join(lines)
    # Simulate the crash landing mid-write: a torn, unterminated last record.
    with open(out / RESULTS_NAME, "ab") as fh:
        fh.write(lines[0][: len(lines[0]) // 2])
    assert len(load_results(out)) == len(lines)  # the torn fragment is ignored by readers

    summary = run_campaign(
        specs, sleepy_task, out, scheduler=shared_cluster.address, progress=False, timeout=CAMPAIGN_TIMEOUT_S
    )
    assert summary.n_skipped == len(lines) and summary.n_run == 12 - len(lines)
    data = (out / RESULTS_NAME).read_bytes()
    assert data.startswith(survivors)
    _check_complete(out, specs)
    meta = json.loads((out / META_NAME).read_text())
    assert [s["status"] for s in meta["sessions"]] == [
        "running",
        "finished",
    ]  # the killed session never closed


def test_scheduler_lost_aborts_then_resumes_on_another_cluster(
    own_cluster: Callable[[int], Cluster], shared_cluster: Cluster, tmp_path: Path
) -> None:
    cluster = own_cluster(2)
    specs = _specs(10, sleep_s=0.2)
    out = tmp_path / "camp"
    seen: list[str] = []

    def kill_scheduler_after_two(rec: dict[str, Any]) -> None:
        seen.append(rec["run_id"])
        if len(seen) == 2:
            _kill_group(cluster.procs[0])

    with pytest.raises(CampaignAbortedError):
        run_campaign(
            specs,
            sleepy_task,
            out,
            scheduler=cluster.address,
            progress=False,
            on_result=kill_scheduler_after_two,
            timeout=CAMPAIGN_TIMEOUT_S,
        )
    assert sorted(_raw_ids(out)) == sorted(seen)
    assert json.loads((out / META_NAME).read_text())["status"] == "aborted"
    summary = run_campaign(
        specs, sleepy_task, out, scheduler=shared_cluster.address, progress=False, timeout=CAMPAIGN_TIMEOUT_S
    )
    assert (summary.n_skipped, summary.n_ok) == (len(seen), 10)
    _check_complete(out, specs)


# ----------------------------------------------------------------------------------------------------------
# 4. failing runs


def test_errors_recorded_on_local_cluster_then_retried(shared_cluster: Cluster, tmp_path: Path) -> None:
    specs = [RunSpec(s.run_id, s.seed, {**s.params, "fail": i % 2 == 1}) for i, s in enumerate(_specs(8, sleep_s=0.01))]
    out = tmp_path / "camp"
    summary = run_campaign(
        specs, failing_task, out, n_workers=2, progress=False, retries=0, timeout=CAMPAIGN_TIMEOUT_S
    )  # default path: a LocalCluster
    assert (summary.n_ok, summary.n_error, summary.scheduler) == (4, 4, "local")
    records = {r["run_id"]: r for r in load_results(out)}
    for i, s in enumerate(specs):
        rec = records[s.run_id]
        if i % 2:
            assert rec["status"] == "error" and rec["result"] is None
            assert rec["error"] == f"ValueError: bad draw {s.run_id}" and rec["error_type"] == "ValueError"
            assert "failing_task" in rec["traceback"]
            assert rec["worker"].startswith("tcp://127.0.0.1:")
        else:
            assert rec["status"] == "ok" and rec["result"] == expected_result(s)
    assert json.loads((out / META_NAME).read_text())["scheduler"] == "local"

    # Errors are final unless retry_failed: nothing to run, so no cluster is contacted.
    again = run_campaign(specs, failing_task, out, scheduler="tcp://127.0.0.1:9", progress=False)
    assert (again.n_run, again.n_error) == (0, 4)

    # retry_failed re-runs only the errors (with a task tolerating the bad draws), here via a scheduler file.
    rerun: list[str] = []
    fixed = run_campaign(
        specs,
        sleepy_task,
        out,
        scheduler=str(shared_cluster.scheduler_file),
        progress=False,
        retry_failed=True,
        on_result=lambda r: rerun.append(r["run_id"]),
        timeout=CAMPAIGN_TIMEOUT_S,
    )
    assert sorted(rerun) == [s.run_id for i, s in enumerate(specs) if i % 2]
    assert (fixed.n_ok, fixed.n_error) == (8, 0)
    _check_complete(out, specs)  # error lines replaced: each run exactly once


def test_retries_resubmit_failed_attempts(
    shared_cluster: Cluster, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    markers = tmp_path / "markers"
    markers.mkdir()
    specs = _specs(4, marker_dir=str(markers))
    out = tmp_path / "camp"
    summary = run_campaign(
        specs,
        flaky_task,
        out,
        scheduler=shared_cluster.address,
        progress=True,
        retries=1,
        timeout=CAMPAIGN_TIMEOUT_S,
    )
    assert (summary.n_ok, summary.n_retried) == (4, 4)
    captured = capsys.readouterr()
    assert "4/4" in captured.err and captured.out == ""  # tqdm bar on stderr, nothing on stdout
    assert all(r["attempt"] == 2 for r in _check_complete(out, specs))

    out0 = tmp_path / "camp0"
    for m in markers.iterdir():
        m.unlink()
    none = run_campaign(
        specs,
        flaky_task,
        out0,
        scheduler=shared_cluster.address,
        progress=False,
        retries=0,
        timeout=CAMPAIGN_TIMEOUT_S,
    )
    assert (none.n_ok, none.n_error, none.n_retried) == (0, 4, 0)
    assert all(r["error_type"] == "RuntimeError" for r in load_results(out0))


def test_run_that_kills_its_worker_is_recorded_as_killed_worker(tmp_path: Path) -> None:
    specs = [RunSpec(s.run_id, s.seed, {**s.params, "crash": i == 1}) for i, s in enumerate(_specs(8, sleep_s=0.05))]
    out = tmp_path / "camp"
    # allowed-failures 0: the first worker death condemns the task. Worker-saturation 1.0 (with more tasks
    # than 2 x threads, so the scheduler queues them): only the running task is on the dying worker, so no
    # innocent run is blamed with it. The nannies restart the workers.
    config = {"distributed.scheduler.allowed-failures": 0, "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(config):
        summary = run_campaign(
            specs, crashing_task, out, n_workers=2, progress=False, retries=1, timeout=CAMPAIGN_TIMEOUT_S
        )
    assert (summary.n_ok, summary.n_error, summary.n_retried) == (7, 1, 1)
    records = {r["run_id"]: r for r in load_results(out)}
    crashed = records[specs[1].run_id]
    assert crashed["error_type"] == "distributed.scheduler.KilledWorker" and crashed["attempt"] == 2
    assert _raw_ids(out) == Counter(s.run_id for s in specs)
    for s in specs[:1] + specs[2:]:
        assert records[s.run_id]["result"] == expected_result(s)


# ----------------------------------------------------------------------------------------------------------
# 5. specs, summaries and the store (no cluster)


def test_draw_specs_deterministic_prefix_stable_and_as_documented() -> None:
    def perturb(rng: np.random.Generator) -> dict[str, float]:
        return {"mass": float(rng.normal(1.0, 0.05)), "cl_alpha": float(rng.normal(1.0, 0.1))}

    a, b = draw_specs(6, 11, perturb), draw_specs(6, 11, perturb)
    assert a == b
    assert draw_specs(3, 11, perturb) == a[:3]  # extending a campaign keeps the first runs
    assert draw_specs(6, 12, perturb) != a
    assert len({s.seed for s in a}) == 6 and [s.run_id for s in a] == [f"run{i:06d}" for i in range(6)]
    # The documented construction, recomputed independently for run 4.
    rng = np.random.default_rng(np.random.SeedSequence(11).spawn(6)[4])
    assert a[4].seed == int(rng.integers(0, 2**63, dtype=np.int64))
    assert a[4].params == perturb(rng)
    assert draw_specs(0, 11) == [] and draw_specs(2, 11)[1].params == {}


@pytest.mark.parametrize(
    "kwargs",
    [
        {"run_id": "", "seed": 1},
        {"run_id": "a\nb", "seed": 1},
        {"run_id": "a", "seed": -1},
        {"run_id": "a", "seed": True},
        {"run_id": "a", "seed": 1.5},
        {"run_id": "a", "seed": 1, "params": {"x": float("nan")}},
        {"run_id": "a", "seed": 1, "params": {"x": object()}},
        {"run_id": "a", "seed": 1, "params": [1, 2]},
    ],
)
def test_runspec_rejects_bad_input(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        RunSpec(**kwargs)


def test_runspec_normalizes_numpy_params_and_bad_arguments_raise(tmp_path: Path) -> None:
    spec = RunSpec("r", np.int64(3), {"k": np.float32(0.5), "v": np.arange(2)})
    assert spec.params == {"k": 0.5, "v": [0, 1]} and type(spec.seed) is int
    with pytest.raises(ValueError, match="duplicate run_id"):
        run_campaign([spec, spec], sleepy_task, tmp_path, progress=False)
    with pytest.raises(ValueError, match="n_workers"):
        run_campaign([spec], sleepy_task, tmp_path, n_workers=0, progress=False)
    with pytest.raises(ValueError, match="retries"):
        run_campaign([spec], sleepy_task, tmp_path, retries=-1, progress=False)
    with pytest.raises(ValueError):
        draw_specs(-1, 0)
    with pytest.raises(ValueError):
        draw_specs(2, 0, lambda rng: [1.0])


def test_execute_run_records_task_failures_without_raising() -> None:
    spec = RunSpec("r", 5, {})
    ok = execute_run(spec, lambda s: {"x": np.float32(0.25), "arr": np.ones(2), "nan": math.nan})
    assert ok["status"] == "ok" and ok["result"]["x"] == 0.25 and ok["result"]["arr"] == [1.0, 1.0]
    assert math.isnan(ok["result"]["nan"]) and ok["worker"] is None and ok["duration_s"] >= 0.0
    bad_type = execute_run(spec, lambda s: 42)
    assert bad_type["status"] == "error" and bad_type["error"].startswith("TypeError: task must return a dict")
    unserializable = execute_run(spec, lambda s: {"x": object()})
    assert unserializable["status"] == "error" and unserializable["error_type"] == "TypeError"


def _record(run_id: str, seed: int, status: str = "ok", **result: Any) -> dict[str, Any]:
    return {
        "run_id": run_id,
        "seed": seed,
        "params": {},
        "status": status,
        "result": result or None,
        "error": None if status == "ok" else "ValueError: x",
    }


def test_store_tolerates_torn_tail_and_writer_repairs_it(tmp_path: Path) -> None:
    path = tmp_path / RESULTS_NAME
    with ResultWriter(path) as w:
        w.append(_record("a", 1, v=1))
        w.append(_record("b", 2, "error"))
    with open(path, "ab") as fh:
        fh.write(b'{"run_id": "c", "se')  # torn by a crash
    scan = scan_results(path)
    assert scan.torn_tail and [r["run_id"] for _, r in scan.entries] == ["a", "b"]
    with ResultWriter(path) as w:  # reopening truncates the fragment before appending
        w.append(_record("b", 2, v=2))
    lines = path.read_text().splitlines()
    assert [json.loads(x)["run_id"] for x in lines] == ["a", "b", "b"]
    best = load_results(tmp_path)
    assert [(r["run_id"], r["status"]) for r in best] == [("a", "ok"), ("b", "ok")]  # ok wins over error

    with open(path, "ab") as fh:
        fh.write(b"not json\n")
    with pytest.warns(RuntimeWarning, match="undecodable"):
        assert len(load_results(tmp_path)) == 2
    with pytest.raises(FileNotFoundError):
        load_results(tmp_path / "nowhere")


def test_resume_refuses_specs_of_a_different_campaign(tmp_path: Path) -> None:
    specs = _specs(3)
    with ResultWriter(tmp_path / RESULTS_NAME) as w:
        w.append(execute_run(specs[0], expected_result))
    other = draw_specs(3, 999)
    with pytest.raises(ValueError, match="different seed or params"):
        run_campaign(other, sleepy_task, tmp_path, scheduler="tcp://127.0.0.1:9", progress=False)


def test_directory_lock_excludes_a_second_campaign(tmp_path: Path) -> None:
    with directory_lock(tmp_path), pytest.raises(CampaignLockedError):
        run_campaign(_specs(1), sleepy_task, tmp_path, scheduler="tcp://127.0.0.1:9", progress=False)


def test_summarize_hand_computed() -> None:
    results = [
        _record("r0", 0, controllers={"pid": {"e": 1.0, "diverged": False}, "lqr": {"e": 10.0, "diverged": False}}),
        _record("r1", 1, controllers={"pid": {"e": 2.0, "diverged": False}, "lqr": {"e": 1e9, "diverged": True}}),
        _record("r2", 2, controllers={"pid": {"e": 3.0, "diverged": False}, "lqr": {"e": 20.0}}),
        _record("r3", 3, controllers={"pid": {"e": 4.0, "diverged": False}, "lqr": {"e": None, "diverged": False}}),
        _record(
            "r4",
            4,
            controllers={"pid": {"e": math.nan, "diverged": True}, "lqr": {"e": 30.0, "diverged": False}},
        ),
        _record("r5", 5, "error"),
    ]
    s = summarize(results)
    assert (s["n_records"], s["n_ok"], s["n_error"]) == (6, 5, 1)
    assert list(s["groups"]) == ["pid", "lqr"]
    pid, lqr = s["groups"]["pid"], s["groups"]["lqr"]
    assert (pid["n_runs"], pid["n_diverged"], pid["divergence_rate"]) == (5, 1, 0.2)
    pe = pid["metrics"]["e"]
    # Hand-computed on [1, 2, 3, 4] (the NaN of the diverged run is missing); 1e-12: float rounding only.
    assert (pe["n"], pe["n_missing"], pe["n_excluded_diverged"]) == (4, 1, 0)
    assert pe["mean"] == pytest.approx(2.5, abs=1e-12)
    assert pe["std"] == pytest.approx(math.sqrt(5.0 / 3.0), abs=1e-12)  # sample std, ddof=1
    assert pe["p95"] == pytest.approx(3.85, abs=1e-12)  # linear: 3 + 0.85 * (4 - 3)
    assert (pe["min"], pe["max"]) == (1.0, 4.0)
    # lqr: r2 has no diverged flag (unknown), r1 diverged so its 1e9 is excluded, r3 is None.
    assert (lqr["n_diverged"], lqr["n_diverged_unknown"]) == (1, 1)
    assert lqr["divergence_rate"] == pytest.approx(1 / 4, abs=1e-12)
    le = lqr["metrics"]["e"]
    assert (le["n"], le["n_missing"], le["n_excluded_diverged"]) == (3, 1, 1)
    assert le["mean"] == pytest.approx(20.0, abs=1e-12)
    assert le["p95"] == pytest.approx(29.0, abs=1e-12)  # linear: 20 + 0.9 * (30 - 20)

    with_div = summarize(results, ["e", "absent"], include_diverged=True)["groups"]["lqr"]["metrics"]
    assert with_div["e"]["n"] == 4 and with_div["e"]["max"] == 1e9
    assert with_div["absent"]["n"] == 0 and with_div["absent"]["n_missing"] == 5
    assert math.isnan(with_div["absent"]["mean"])

    flat = summarize([_record("r", 0, e=2.0, diverged=True)], group_key=None)
    assert flat["groups"]["all"]["divergence_rate"] == 1.0
    with pytest.raises(ValueError, match="controllers"):
        summarize([_record("r", 0, e=2.0)])
    with pytest.raises(ValueError, match="not numeric"):
        summarize([_record("r", 0, controllers={"pid": {"e": "high"}})], ["e"])


def test_measure_throughput_respects_the_serial_bound() -> None:
    # 4 runs of 0.2 s on one single-threaded worker cannot exceed 1 / 0.2 = 5 runs/s, whatever the load: the
    # bound fails if the clock misses a run or the count is wrong. No lower bound: how slow a loaded machine
    # makes the overheads is not this test's business (the bench's campaign section measures throughput).
    specs = _specs(4, sleep_s=0.2)
    rate = measure_throughput(sleepy_task, specs, n_workers=1)
    assert 0.0 < rate <= 5.0
