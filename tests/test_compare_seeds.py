"""A comparison case over several seeds: medians, ranges and the majority verdict (fwctl.studies.seeds)."""

from __future__ import annotations

import pytest

from fwctl.studies.seeds import case_records, seeds_of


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
    from fwctl.studies.montecarlo import add_verdict_counts

    rows = ["settled", "settled", "not settled", "chattering", "settled"]
    results = [{"status": "ok", "result": {"controllers": {"pid": {"verdict": v}}}} for v in rows]
    results.append({"status": "error"})
    g = add_verdict_counts({"groups": {"pid": {}}}, results)["groups"]["pid"]
    assert g["verdicts"]["settled"] == 3 and g["verdicts"]["chattering"] == 1 and sum(g["verdicts"].values()) == 5
    assert g["verdict"]["label"] == "settled 3/5" and g["verdict"]["verdict"] == "settled"


def test_the_report_table_shows_the_majority_with_its_count_and_the_ranges():
    from fwctl.reports import compare

    full = {
        "altitude": {"rms_error": 1.0, "settling_time": 10.0, "overshoot": 0.1},
        "course": {"rms_error": 0.01, "settling_time": None, "overshoot": None},
        "airspeed": {"rms_error": 0.5, "settling_time": None, "overshoot": None},
        "saturation": {"total": {"position": 0.0, "rate": 0.0}},
        "envelope": {"phi_max_used": 0.1},
        "compute_time_median_s": 1e-4,
    }
    runs = []
    for s, (v, rms) in enumerate([("settled", 1.0), ("settled", 2.0), ("not settled", 5.0)]):
        m = {**full, "altitude": {**full["altitude"], "rms_error": rms}}
        runs.append({**run(s, v, rms, 10.0), "metrics": m})
    lines = compare._table(case_records(runs), "ac", "altitude-step")
    row = next(ln for ln in lines if ln.startswith("| pid |"))
    assert "| settled 2/3 |" in row and "2 (1-5)" in row  # median 2 m, range 1-5 m
    assert not [ln for ln in lines if ln.startswith("- pid")]  # the majority is settled: no detail line
    from fwctl.reports.compare_summary import VERDICT_COLOURS
    from fwctl.reports.html import markdown_to_html

    page = markdown_to_html("\n".join(lines), "t", VERDICT_COLOURS)
    assert f'style="background:{VERDICT_COLOURS["settled"]}">settled 2/3<' in page  # coloured with its count


def test_compare_cli_rejects_zero_seeds(capsys):
    from fwctl.cli import main

    assert main(["compare", "--seeds", "0", "--aircraft", "aerosonde"]) == 2
    assert "--seeds must be >= 1" in capsys.readouterr().err
