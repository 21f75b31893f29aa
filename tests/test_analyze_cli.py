"""``fwctl analyze``: the JSON contract of issue 13, the table, the figures and the errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fwctl.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_analyze_json_contract(capsys, tmp_path, monkeypatch):
    from figcheck import assert_png_shows_lines

    from fwctl.plotting.figure import save_figure

    saved = []

    def spy(fig, path, **kw):
        saved.append((fig, save_figure(fig, path, **kw)))
        return saved[-1][1]

    monkeypatch.setattr("fwctl.plotting.analysis.save_figure", spy)
    code, out, err = _run(capsys, "analyze", "--aircraft", "cessna172", "--controller", "lqr", "--va", "55",
                          "--altitude", "1524", "--json", "--plot", str(tmp_path))
    assert code == 0, err
    d = json.loads(out)
    assert d["aircraft"] == "cessna172" and d["controller"] == "lqr"
    assert d["condition"]["Va"] == pytest.approx(55.0) and d["condition"]["altitude"] == 1524.0
    assert [lp["break_point"] for lp in d["loops"]] == ["delta_e", "delta_a", "delta_r", "delta_t", "phi_c"]
    for lp in d["loops"]:
        assert set(lp) >= {"break_point", "gain_margin_db", "phase_margin_deg", "delay_margin_s", "crossover_rad_s",
                           "disk_margin"}
        assert set(lp["disk_margin"]) == {"alpha", "gain_db", "phase_deg"}
    assert set(d["simultaneous_disk_margin"]) == {"alpha", "gain_db", "phase_deg"}
    assert d["Ms"] >= 1.0 and d["Mt"] > 0.0
    assert all(set(p) == {"mode", "real", "imag", "wn", "zeta"} for p in d["closed_loop_poles"])
    assert all(p["real"] < 0 for p in d["closed_loop_poles"])
    reqs = {r["name"]: r for r in d["requirements"]}
    assert reqs["Ms"]["limit"] == 2.0 and reqs["gain_margin_db delta_e"]["limit"] == 6.0
    assert reqs["phase_margin_deg delta_a"]["limit"] == 45.0
    assert all(set(r) == {"name", "value", "limit", "pass"} for r in d["requirements"])
    # the figures by content: each file written shows its figure's curves (tests/figcheck.py), and the pole map
    # holds the closed-loop poles of the JSON (both members of each pair)
    assert sorted(p.split("/")[-1] for p in d["figures"]) == sorted(p.name for _, p in saved) and len(saved) == 4
    for fig, p in saved:
        assert (tmp_path / p.name).is_file() and assert_png_shows_lines(fig, p) >= 1
    poles_fig = next(f for f, p in saved if p.name.endswith("_poles.png"))
    marks = sorted((x, y) for ln in poles_fig.axes[0].get_lines() if ln.get_marker() == "x"
                   for x, y in zip(ln.get_xdata(), ln.get_ydata(), strict=True))  # fmt: skip
    expect = sorted((p["real"], s * p["imag"]) for p in d["closed_loop_poles"] for s in (1, -1))
    assert len(marks) == len(expect) and np.allclose(marks, expect, rtol=1e-9, atol=1e-9)


def test_analyze_defaults_to_cruise_and_prints_failures(capsys):
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "pid")
    assert code == 0, err
    assert out.startswith("aerosonde / pid at Va 25 m/s, h 100 m")
    assert "phi_c" in out and "theta_c" in out  # the cascade loops
    verdicts = [ln.split()[0] for ln in out.splitlines() if ln.strip().startswith(("pass ", "FAIL "))]
    assert len(verdicts) == 2 * 4 + 2  # GM and PM per actuator input, Ms, closed-loop stability
    assert "kp_theta (pitch)" in out


def test_analyze_breaks_the_loop_where_asked(capsys):
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "mpc", "--break-at",
                          "theta, delta_t", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert [lp["break_point"] for lp in d["loops"]] == ["theta", "delta_t"]
    assert [r["name"] for r in d["requirements"]][:2] == ["gain_margin_db delta_t", "phase_margin_deg delta_t"]


@pytest.mark.parametrize(("argv", "msg"), [
    (("--controller", "nmpc"), "fwctl analyze: unknown controller 'nmpc'; valid: pid, lqr, mpc"),
    (("--controller", "lqr", "--break-at", "elevator"), "fwctl: ValueError: cannot break the lqr loop at ['elevator']"),
    (("--controller", "lqr", "--va", "-3"), "fwctl:"),
])
def test_analyze_errors_are_one_line(capsys, argv, msg):
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", *argv)
    assert code == 2 and out == ""
    assert err.startswith(msg) and len(err.strip().splitlines()) == 1
