"""``fwctl analyze``: the JSON contract of issue 13, the table, the figures and the errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fwctl.cli import main
from fwctl.cli.analyze import table_analyze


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
    assert reqs["Ms"]["limit"] == 2.0 and reqs["gain_margin_upper_db delta_e"]["limit"] == 6.0
    assert reqs["gain_margin_lower_db delta_e"]["limit"] == -6.0 and reqs["phase_margin_deg delta_a"]["limit"] == 45.0
    assert reqs["phase_margin_deg phi_c"]["limit"] == 45.0  # the course loop's cascade point
    for r in d["requirements"]:
        assert set(r) - {"frequency_rad_s", "sensitive_to"} == {"name", "value", "limit", "unit", "pass"}
        assert ("sensitive_to" in r) == (not r["pass"] and r["value"] is not None)
        assert ("frequency_rad_s" in r) == r["name"].startswith("closed_loop_damping ")
    for lp in d["loops"]:  # null: unbounded (no phase crossover on that side)
        assert lp["gain_margin_upper_db"] is None or lp["gain_margin_upper_db"] > 0
        assert lp["gain_margin_lower_db"] is None or lp["gain_margin_lower_db"] < 0
    # the Cessna's [actuators] servos, in the loop analysed
    assert d["actuator_model"] == ("second-order surface servos (omega0 25 rad/s, zeta 0.7, direct mixing), "
                                   "first-order throttle lag 0.5 s")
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


def test_analyze_defaults_to_cruise_and_prints_failures(capsys, tmp_path):
    # the seeds' textbook cascade (the shipped closed-loop design passes every requirement: test_pid_closed_loop)
    textbook = tmp_path / "textbook.toml"
    # the textbook pitch-error saturation (10 deg) and separation (4), not the shipped robust design's 12 deg and 3.3
    textbook.write_text('[design.pid]\nmethod = "textbook"\ne_theta_max = 0.17453292519943295\nseparation = 4.0\n')
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "pid", "--design",
                          str(textbook), "--json")  # fmt: skip
    assert code == 0, err
    d = json.loads(out)
    text = table_analyze(d)
    assert text.startswith("aerosonde / pid at Va 25 m/s, h 100 m")
    assert "actuator model: second-order surface servos (omega0 40 rad/s" in text
    assert "GM+[dB] GM-[dB]" in text and "gain-reduction margin" in text
    lines = text.splitlines()
    verdicts = [ln.split()[1] for ln in lines if ln.strip().startswith(("pass ", "FAIL "))]
    damping = [v for v in verdicts if v == "closed_loop_damping"]
    assert len(verdicts) == 3 * (4 + 2) + 2 + len(damping) and damping  # GM+, GM-, PM per input and cascade point
    i = next(k for k, ln in enumerate(lines) if "FAIL  phase_margin_deg theta_c" in ln)
    assert lines[i + 1].split()[0] in ("raise", "lower") and "per +10 %" in lines[i + 1]
    # 2.17 rad/s without servos, 2.16 rad/s with the Aerosonde's 40 rad/s servos and the law's rate roll-off
    assert any("FAIL  closed_loop_damping pitch/altitude cascade at 2.16 rad/s" in ln for ln in lines)
    modes = [p["mode"] for p in d["closed_loop_poles"]]
    assert len(modes) == len(set(modes)) and "kp_theta (pitch)" in text


def test_analyze_breaks_the_loop_where_asked(capsys):
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "mpc", "--break-at",
                          "theta, delta_t", "--json", "--no-sensitivity")
    assert code == 0, err
    d = json.loads(out)
    assert [lp["break_point"] for lp in d["loops"]] == ["theta", "delta_t"]
    names = [r["name"] for r in d["requirements"]]
    assert names[:3] == ["gain_margin_upper_db delta_t", "gain_margin_lower_db delta_t", "phase_margin_deg delta_t"]
    assert not any(n.endswith(" theta") for n in names)  # a measured output is no requirement's break point


@pytest.mark.parametrize(("argv", "msg"), [
    (("--controller", "nmpc"), "fwctl analyze: unknown controller 'nmpc'; valid: pid, lqr, mpc"),
    (("--controller", "lqr", "--break-at", "elevator"), "fwctl: ValueError: cannot break the lqr loop at ['elevator']"),
    (("--controller", "lqr", "--va", "-3"), "fwctl:"),
])
def test_analyze_errors_are_one_line(capsys, argv, msg):
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", *argv)
    assert code == 2 and out == ""
    assert err.startswith(msg) and len(err.strip().splitlines()) == 1


def test_error_in_a_design_file_names_the_design_file(capsys, tmp_path):
    # the design file is merged over the aircraft file in a temporary copy; its errors must name the user's file
    bad = tmp_path / "mine.toml"
    bad.write_text("[design.pid]\nbogus = 3\n")
    code, out, err = _run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "pid", "--design", str(bad))
    assert code == 2 and out == ""
    assert f"{bad} (design file, merged over aerosonde): [design.pid.bogus] unknown key" in err, err
    assert "fwctl_design_" not in err
