"""The comparison summary: per-criterion ranking, a winner only when dominant, the trade-off (synthetic records)."""

from __future__ import annotations

import math

import pytest

from fwctl.reports.compare_summary import tradeoff_sentence
from fwctl.studies.ranking import CRITERIA, criteria_table, dominant, radar_scores, rankings, verdict_matrix


def record(ctrl: str, *, rms: float = 1.0, settle: float | None = 10.0, step_us: float = 10.0, sat: float = 0.0,
           bank: float = 0.3, verdict: str = "settled", scenario: str = "altitude-step") -> dict:
    ch = {"rise_time": 1.0, "overshoot": 0.05, "settling_time": settle, "steady_state_error": 0.0, "rms_error": rms}
    none = {"rise_time": None, "overshoot": None, "settling_time": None, "steady_state_error": 0.0, "rms_error": rms}
    total = {"position": sat, "rate": 0.0}
    m = {"altitude": ch, "course": none, "airspeed": none, "control_effort": 0.01, "duration_flown": 60.0,
         "total_variation": {"delta_e": 0.1, "delta_a": 0.1, "delta_r": 0.0, "delta_t": 0.05},
         "saturation": {"total": total}, "envelope": {"phi_max_used": bank, "alpha_max_used": 0.1},
         "compute_time_median_s": step_us * 1e-6}
    return {"aircraft": "ac", "scenario": scenario, "estimator": "truth", "wind": "none", "controller": ctrl,
            "diverged": verdict == "diverged", "verdict": verdict, "metrics": m}


def test_a_controller_better_everywhere_is_the_winner():
    recs = [record("a", rms=1.0), record("b", rms=2.0, step_us=20.0, sat=0.1)]
    t = criteria_table(recs, "ac", ("a", "b"))
    assert dominant(t) == "a"
    assert "**a**" in tradeoff_sentence(t, rankings(t)) and "winner" in tradeoff_sentence(t, rankings(t))


def test_a_trade_off_names_no_winner_and_says_who_leads_where():
    recs = [record("a", rms=1.0, step_us=500.0), record("b", rms=2.0, step_us=5.0)]
    t = criteria_table(recs, "ac", ("a", "b"))
    assert dominant(t) is None
    r = rankings(t)
    assert r["altitude_rms"] == [["a"], ["b"]] and r["compute_time"] == [["b"], ["a"]]
    assert r["control_effort"] == [["a", "b"]]  # equal values tie
    s = tradeoff_sentence(t, r)
    assert "no winner" in s and "a leads on" in s and "altitude RMS" in s and "b leads on compute time" in s
    # radar: 1 for the best on each criterion, (best + d) / (value + d) for the other
    sc = radar_scores(t)
    i = [c.key for c in CRITERIA].index("altitude_rms")
    assert sc["a"][i] == 1.0 and sc["b"][i] == pytest.approx((1.0 + 0.1) / (2.0 + 0.1))


def test_unsettled_channel_counts_the_duration_and_a_failed_run_ranks_last():
    recs = [record("a", settle=None), record("b", settle=30.0), record("c", verdict="diverged")]
    t = criteria_table(recs, "ac", ("a", "b", "c"))
    assert t["settling_time"] == {"a": 60.0, "b": 30.0, "c": math.inf}
    assert rankings(t)["settling_time"][-1] == ["c"]
    assert t["oscillating"]["a"] == 0.0
    cols, rows = verdict_matrix(recs, "ac", ("a", "b", "c"), ("altitude-step",))
    assert cols == ["altitude-step / truth / none"] and [r[1][0]["verdict"] for r in rows] == ["settled"] * 2 + [
        "diverged"]


def test_absent_metrics_of_a_faulty_run_do_not_break_the_tables():
    """A run that ended before a metric could be measured has ``None`` there (course RMS, peak bank, compute time):
    the table skips it instead of failing on ``math.degrees(None)``; the other controller's figures stand."""
    bad = record("bad", rms=None, bank=None)
    bad["metrics"]["compute_time_median_s"] = None
    t = criteria_table([record("good"), bad], "ac", ("good", "bad"))
    assert t["course_rms"]["good"] == pytest.approx(math.degrees(1.0)) and math.isnan(t["course_rms"]["bad"])
    assert math.isnan(t["peak_bank"]["bad"]) and math.isnan(t["compute_time"]["bad"])
    assert rankings(t)["course_rms"][0] == ["good"]


def test_one_controller_gets_a_sentence_that_makes_sense():
    t = criteria_table([record("only")], "ac", ("only",))
    s = tradeoff_sentence(t, rankings(t))
    assert s.startswith("One controller was flown (only)") and "(no winner): ." not in s
