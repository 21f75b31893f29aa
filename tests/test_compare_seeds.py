"""A comparison case over several seeds: medians, ranges and the majority verdict (fwctl.reports.compare_seeds)."""

from __future__ import annotations

import pytest

from fwctl.reports.compare_seeds import case_records, seeds_of


def run(seed, verdict, rms, settle, ctrl="pid", wind="light"):
    return {
        "aircraft": "ac",
        "scenario": "altitude-step",
        "estimator": "truth",
        "wind": wind,
        "controller": ctrl,
        "seed": seed,
        "verdict": verdict,
        "verdict_detail": f"{verdict} on seed {seed}",
        "diverged": False,
        "metrics": {
            "altitude": {"rms_error": rms, "settling_time": settle, "overshoot": 0.1},
            "saturation": {"total": {"position": 0.0, "rate": 0.01 * seed}},
        },
    }


def test_seeds_of_a_case():
    assert seeds_of("none", 3, 5) == (3,)  # calm air is deterministic: one run
    assert seeds_of("light", 3, 5) == (3, 4, 5, 6, 7)
    with pytest.raises(ValueError, match=">= 1"):
        seeds_of("light", 0, 0)


def test_case_records_give_medians_ranges_and_the_majority_verdict():
    runs = [
        run(0, "settled", 1.0, 10.0),
        run(1, "not settled", 3.0, None),
        run(2, "settled", 2.0, 12.0),
        run(3, "settled", 5.0, 11.0),
        run(4, "not settled", 4.0, 13.0),
        run(0, "settled", 0.5, 9.0, ctrl="lqr", wind="none"),
    ]
    pid, lqr = case_records(runs)
    assert (pid["controller"], pid["n_runs"], pid["seeds"]) == ("pid", 5, [0, 1, 2, 3, 4])
    assert pid["verdict"] == "settled" and pid["verdict_label"] == "settled 3/5"
    assert pid["verdict_counts"] == {"not settled": 2, "settled": 3}
    assert pid["verdict_detail"] == "settled on seed 0"
    m, r = pid["metrics"]["altitude"], pid["metrics_range"]["altitude"]
    assert m["rms_error"] == 3.0 and r["rms_error"] == [1.0, 5.0]
    assert m["settling_time"] == 11.5 and r["settling_time"] == [10.0, 13.0]  # 4 of 5 settled: median of those
    assert pid["metrics"]["saturation"]["total"]["rate"] == pytest.approx(0.02)
    assert (
        lqr["verdict_label"] == "settled"
        and lqr["metrics_range"] == {}
        and lqr["metrics"]["altitude"]["rms_error"] == 0.5
    )
    # undefined on half the seeds: undefined
    two = case_records([run(0, "settled", 1.0, 10.0), run(1, "settled", 1.0, None)])[0]
    assert two["metrics"]["altitude"]["settling_time"] is None


def test_montecarlo_groups_get_the_same_majority_verdict():
    from fwctl.reports.montecarlo import add_verdict_counts

    rows = ["settled", "settled", "not settled", "chattering", "settled"]
    results = [{"status": "ok", "result": {"controllers": {"pid": {"verdict": v}}}} for v in rows]
    results.append({"status": "error"})
    g = add_verdict_counts({"groups": {"pid": {}}}, results)["groups"]["pid"]
    assert g["verdicts"]["settled"] == 3 and g["verdicts"]["chattering"] == 1 and sum(g["verdicts"].values()) == 5
    assert g["verdict"]["label"] == "settled 3/5" and g["verdict"]["verdict"] == "settled"
