"""``fwctl envelope`` (issue 26, item 1): the trim and flying-qualities map, its boundaries and its figures.

References: the map's cruise point against ``fwctl trim`` and ``fwctl modes`` at the same condition (1e-9); the stall
speed against an independent solve of the force and moment balance at the limiting angle of attack or elevator
(scipy ``fsolve`` on the model's ``xdot`` with the limit held fixed, not the trim's Newton iteration nor the map's
bisection), within the bisection tolerance; the CAP against its formula from the aircraft file (1e-9) and a hand
computation from the linear model (2 %); feasibility that flips as a limit is moved across the trim value.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import shipped_aircraft
from matplotlib.colors import to_rgb
from matplotlib.image import imread
from scipy.optimize import fsolve

from fwctl.cli import main
from fwctl.model.atmosphere import STANDARD_ATMOSPHERE
from fwctl.model.dynamics import Model
from fwctl.model.flying_qualities import CAP_BOUNDS, cap, cap_level, lift_slope, n_per_alpha
from fwctl.model.linearize import linearize
from fwctl.model.state import NW, X
from fwctl.model.trim import trim
from fwctl.plotting.envelope_map import _FEASIBILITY, QUANTITIES, plot_envelope_map, save_envelope_figures
from fwctl.studies.envelope_map import (
    GAMMA_TOL,
    MODE_NAMES,
    VA_TOL,
    altitude_boundaries,
    envelope_map,
    map_point,
)


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def cessna():
    ac = shipped_aircraft("cessna172")
    return ac, Model(ac)


@pytest.fixture(scope="module")
def aerosonde():
    ac = shipped_aircraft("aerosonde")
    return ac, Model(ac)


@pytest.fixture(scope="module")
def cessna_map(cessna):
    _, model = cessna
    va = tuple(20.0 + 5.0 * i for i in range(13))  # 20 .. 80 m/s, cruise 55 included
    return envelope_map(model, va=va, altitude=(0.0, 1524.0, 3000.0), gamma=(0.0, math.radians(3.0)))


# -- the cruise point is fwctl trim / fwctl modes ------------------------------------------------------------------
@pytest.mark.parametrize("name, va, alt", [("aerosonde", "25", "100"), ("cessna172", "55", "1524")])
def test_cruise_point_equals_trim_and_modes(capsys, name, va, alt):
    rc, out, _ = run(capsys, "envelope", "--aircraft", name, "--va", f"{va}:{va}:1", "--altitude", alt,
                     "--gamma-deg", "0", "--json")  # fmt: skip
    assert rc == 0
    (p,) = json.loads(out)["points"]
    _, tout, _ = run(capsys, "trim", "--aircraft", name, "--va", va, "--altitude", alt, "--json")
    _, mout, _ = run(capsys, "modes", "--aircraft", name, "--va", va, "--altitude", alt, "--json")
    t, m = json.loads(tout), json.loads(mout)
    assert p["feasible"] and p["limits_exceeded"] == {} and t["limits_exceeded"] == {}
    assert p["alpha"] == pytest.approx(t["alpha"], abs=1e-9)
    assert p["delta_e"] == pytest.approx(t["inputs"]["delta_e"], abs=1e-9)
    assert p["delta_t"] == pytest.approx(t["inputs"]["delta_t"], abs=1e-9)
    assert list(p["modes"]) == [x["name"] for x in m["modes"]] == list(MODE_NAMES)
    for x in m["modes"]:
        got = p["modes"][x["name"]]
        assert got["wn"] == pytest.approx(x["wn"], rel=1e-9, abs=1e-12)
        assert got["zeta"] == pytest.approx(x["zeta"], rel=1e-9, abs=1e-12)
        assert got["level"] == x["level"]


def test_map_grid_point_equals_the_cli_trim(cessna_map, cessna):
    ac, model = cessna
    p = cessna_map.point(55.0, 1524.0, 0.0)
    tp = trim(model, 55.0, altitude=1524.0)
    assert p.feasible and p.alpha == pytest.approx(tp.alpha, abs=1e-9)
    assert p.delta_t == pytest.approx(float(tp.u[3]), abs=1e-9)


# -- stall and top speed -------------------------------------------------------------------------------------------
def _stall_at_fixed(model, altitude: float, alpha=None, delta_e=None) -> float:
    """Level-flight airspeed [m/s] where the force and moment balance holds with alpha (or delta_e) held at a limit.

    Unknowns (Va, the free one of alpha / delta_e, delta_t); equations u_dot = w_dot = q_dot = 0 of the model in
    still air, wings level, theta = alpha (gamma = 0), q = 0.
    """
    w0 = np.zeros(NW)

    def res(z):
        va, free, dt = z
        a, de = (alpha, free) if alpha is not None else (free, delta_e)
        x = np.zeros(12)
        x[X.PD] = -altitude
        x[X.U], x[X.W], x[X.THETA] = va * math.cos(a), va * math.sin(a), a
        xd = model.xdot(x, np.array([de, 0.0, 0.0, dt]), w0)
        return [xd[X.U], xd[X.W], xd[X.Q]]

    guess = (30.0, 0.0, 0.2) if alpha is not None else (15.0, 0.25, 0.5)
    z, info, ier, msg = fsolve(res, guess, full_output=True, xtol=1e-13)
    assert ier == 1, msg
    assert max(abs(r) for r in res(z)) < 1e-8
    return float(z[0])


@pytest.mark.parametrize("altitude", [0.0, 3000.0])
def test_stall_speed_is_the_alpha_limit_speed(cessna, altitude):
    ac, model = cessna
    b = altitude_boundaries(model, altitude)
    assert b.stall_limit == "alpha"
    v_ref = _stall_at_fixed(model, altitude, alpha=ac.aero.alpha_max)
    # the reported speed is feasible, VA_TOL below it is not: the true boundary lies in [stall - VA_TOL, stall]
    assert b.stall_va - VA_TOL <= v_ref <= b.stall_va + 1e-9
    # and the textbook estimate from C_L_max alone (no elevator lift, no thrust component) is within 2 %
    rho = float(STANDARD_ATMOSPHERE.density(altitude))
    cl_max = ac.aero.CL0 + ac.aero.CL_alpha * ac.aero.alpha_max
    v_simple = math.sqrt(2 * ac.mass.m * ac.mass.g / (rho * ac.geometry.S * cl_max))
    assert b.stall_va == pytest.approx(v_simple, rel=0.02)


def test_stall_speed_is_the_elevator_limit_speed_for_the_aerosonde(aerosonde):
    ac, model = aerosonde
    b = altitude_boundaries(model, 100.0)
    assert b.stall_limit == "delta_e"  # full up elevator before alpha_max
    v_ref = _stall_at_fixed(model, 100.0, delta_e=ac.limits.delta_e_min)
    assert b.stall_va - VA_TOL <= v_ref <= b.stall_va + 1e-9
    # with unlimited elevator the alpha limit takes over, at the lower speed of the alpha-limit balance
    wide = dataclasses.replace(ac, limits=dataclasses.replace(ac.limits, delta_e_min=-1.2, delta_e_max=1.2))
    wmodel = Model(wide)
    bw = altitude_boundaries(wmodel, 100.0)
    assert bw.stall_limit == "alpha"
    v_alpha = _stall_at_fixed(wmodel, 100.0, alpha=wide.aero.alpha_max)
    assert bw.stall_va - VA_TOL <= v_alpha <= bw.stall_va + 1e-9
    assert bw.stall_va < b.stall_va - 1.0


def test_top_speed_is_full_throttle(cessna):
    ac, model = cessna
    b = altitude_boundaries(model, 1524.0)
    assert b.max_va_limit == "delta_t"
    at = trim(model, b.max_va, altitude=1524.0)  # feasible: no TrimError
    assert ac.limits.delta_t_max - 0.01 <= at.u[3] <= ac.limits.delta_t_max
    beyond = trim(model, b.max_va + VA_TOL, altitude=1524.0, enforce_limits=False)
    assert beyond.limits_exceeded(ac).keys() == {"delta_t"}


def test_climb_and_sink_are_at_full_throttle_and_idle_and_optimal(cessna):
    ac, model = cessna
    b = altitude_boundaries(model, 0.0)
    climb = trim(model, b.best_climb_va, gamma=b.max_climb_gamma, altitude=0.0, enforce_limits=False)
    assert climb.u[3] == pytest.approx(ac.limits.delta_t_max, abs=1e-5)
    assert b.max_climb_rate == pytest.approx(-climb.xdot[X.PD], rel=1e-9)
    sink = trim(model, b.min_sink_va, gamma=b.min_sink_gamma, altitude=0.0, enforce_limits=False)
    assert sink.u[3] == pytest.approx(ac.limits.delta_t_min, abs=1e-5)
    assert b.min_sink_rate == pytest.approx(sink.xdot[X.PD], rel=1e-9) and b.min_sink_rate > 0
    # no other airspeed in the envelope climbs faster at full throttle (sampled; the root solve at each speed)
    for va in np.linspace(b.stall_va, b.max_va, 9)[1:-1]:
        g = _gamma_for_throttle(model, float(va), ac.limits.delta_t_max)
        assert va * math.sin(g) <= b.max_climb_rate + 1e-6
    # climb rate falls with altitude (thinner air, less thrust), the stall speed rises
    top = altitude_boundaries(model, 3000.0)
    assert top.max_climb_rate < b.max_climb_rate and top.stall_va > b.stall_va


def _gamma_for_throttle(model, va: float, throttle: float) -> float:
    from scipy.optimize import brentq

    def f(g):
        return float(trim(model, va, gamma=g, altitude=0.0, enforce_limits=False).u[3]) - throttle

    return brentq(f, 0.0, 1.0, xtol=GAMMA_TOL)


# -- feasibility follows the limits --------------------------------------------------------------------------------
def test_feasibility_flips_with_the_limits(aerosonde):
    ac, model = aerosonde
    base = map_point(model, 25.0, 100.0)
    assert base.feasible and base.limits_exceeded == {}

    def with_limits(**kw):
        a = ac
        lim = {k: v for k, v in kw.items() if k != "alpha_max"}
        if lim:
            a = dataclasses.replace(a, limits=dataclasses.replace(a.limits, **lim))
        if "alpha_max" in kw:
            a = dataclasses.replace(a, aero=dataclasses.replace(a.aero, alpha_max=kw["alpha_max"]))
        return map_point(Model(a), 25.0, 100.0)

    eps = 1e-3
    p = with_limits(delta_t_max=base.delta_t - eps)
    assert not p.feasible and set(p.limits_exceeded) == {"delta_t"}
    assert p.limits_exceeded["delta_t"] == pytest.approx(eps, abs=1e-9)
    assert with_limits(delta_t_max=base.delta_t + eps).feasible
    p = with_limits(alpha_max=base.alpha - eps)
    assert not p.feasible and set(p.limits_exceeded) == {"alpha"}
    assert with_limits(alpha_max=base.alpha + eps).feasible
    p = with_limits(delta_e_min=base.delta_e + eps)  # delta_e < 0 at cruise: up elevator beyond the limit
    assert not p.feasible and set(p.limits_exceeded) == {"delta_e"}
    assert p.limits_exceeded["delta_e"] == pytest.approx(eps, abs=1e-9)
    # an infeasible trim keeps its equilibrium: the same alpha, throttle and modes as the feasible one
    assert p.alpha == pytest.approx(base.alpha, abs=1e-12) and p.modes == base.modes


def test_the_map_names_the_limits_across_the_envelope(cessna_map):
    low, high = cessna_map.point(20.0, 0.0), cessna_map.point(80.0, 0.0)
    assert not low.feasible and "alpha" in low.limits_exceeded
    assert not high.feasible and set(high.limits_exceeded) == {"delta_t"}
    # a climb needs more throttle than level flight at the same speed
    assert cessna_map.point(55.0, 0.0, math.radians(3.0)).delta_t > cessna_map.point(55.0, 0.0).delta_t
    b0 = cessna_map.boundaries[0]
    for v in cessna_map.va:
        p = cessna_map.point(v, 0.0)
        assert p.feasible == (b0.stall_va <= v <= b0.max_va)


def test_a_trim_that_does_not_converge_is_infeasible_not_an_error(aerosonde):
    _, model = aerosonde
    p = map_point(model, 10.0, 100.0)  # far below the lift peak
    assert not p.feasible and p.limits_exceeded == {"convergence": None}
    assert p.alpha is None and p.modes == {} and p.cap is None and "did not converge" in p.note


# -- CAP -----------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["aerosonde", "cessna172"])
def test_cap_recomputed_independently(name):
    ac = shipped_aircraft(name)
    model = Model(ac)
    va, h = ac.cruise.Va, ac.cruise.altitude
    p = map_point(model, va, h)
    tp = trim(model, va, altitude=h)
    lin = linearize(model, tp)
    A = lin.lon_matrices[0][:4, :4]
    lam = np.linalg.eigvals(A)
    w_sp = float(np.max(np.abs(lam)))  # the short period: the fastest longitudinal pair
    rho = 1.2682 if name == "aerosonde" else float(STANDARD_ATMOSPHERE.density(h))  # the file's / the ISA's
    n_alpha = 0.5 * rho * va**2 * ac.geometry.S * ac.aero.CL_alpha / (ac.mass.m * ac.mass.g)
    # 1e-7: the Aerosonde's stall blend is not quite zero at cruise alpha (its lift slope is CL_alpha - 2e-8)
    assert p.n_alpha == pytest.approx(n_alpha, rel=1e-7)
    assert p.cap == pytest.approx(w_sp**2 / n_alpha, rel=1e-7)
    # the linear model's own n/alpha, -Z_w Va / g, carries the drag term of the normal force as well (about 1 %)
    n_alpha_lin = -A[1, 1] * va / ac.mass.g
    assert p.cap == pytest.approx(w_sp**2 / n_alpha_lin, rel=0.02)
    assert p.cap_level == cap_level(p.cap, ac.flight_phase_category)


def test_cap_levels_follow_mil_std_1797a_bands():
    (l1, l2) = CAP_BOUNDS["B"]
    assert (l1, l2) == ((0.085, 3.6), (0.038, 10.0))
    assert [cap_level(v, "B") for v in (0.085, 0.0849, 0.038, 0.0379, 3.6, 3.61, 10.0, 10.01)] == [1, 2, 2, 3, 1, 2,
                                                                                                    2, 3]  # fmt: skip
    assert [cap_level(v, "C") for v in (0.16, 0.159, 0.05, 0.049)] == [1, 2, 2, 3]
    assert [cap_level(v, "A") for v in (0.28, 0.279, 0.16, 0.159)] == [1, 2, 2, 3]
    assert cap_level(math.nan, "B") == 3
    assert cap(2.0, 4.0) == 1.0
    with pytest.raises(ValueError, match="n/alpha"):
        cap(2.0, 0.0)
    with pytest.raises(ValueError, match="category"):
        cap_level(1.0, "D")


def test_lift_slope_is_the_local_slope_of_the_stall_blended_curve():
    from fwctl.model import aero
    from fwctl.model.frames import NUMPY

    ac = shipped_aircraft("x8")  # pyfly: the stall blend is active below alpha_max
    for a in (0.05, 0.2, 0.25):
        h = 1e-6
        fd = (aero.lift_drag_coefficients(ac, a + h, NUMPY)[0] - aero.lift_drag_coefficients(ac, a - h, NUMPY)[0]) / (
            2 * h
        )
        assert lift_slope(ac, a) == pytest.approx(float(fd), rel=1e-6)
    assert lift_slope(ac, 0.25) < 0.5 * ac.aero.CL_alpha  # near the lift peak the slope collapses
    ac = shipped_aircraft("cessna172")
    assert lift_slope(ac, 0.1) == ac.aero.CL_alpha
    assert n_per_alpha(ac, 50.0, 0.0, 0.1) == pytest.approx(
        0.5
        * float(STANDARD_ATMOSPHERE.density(0.0))
        * 2500
        * ac.geometry.S
        * ac.aero.CL_alpha
        / (ac.mass.m * ac.mass.g),
        rel=1e-9,
    )


# -- JSON, table, errors -------------------------------------------------------------------------------------------
def test_json_fields(capsys):
    rc, out, err = run(capsys, "envelope", "--aircraft", "aerosonde", "--va", "10:30:5", "--gamma-deg", "0,4", "--json")
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert d["aircraft"] == "aerosonde"
    assert len(d["points"]) == 5 * 1 * 2
    keys = {"va", "altitude", "gamma", "feasible", "limits_exceeded", "alpha", "delta_e", "delta_t", "modes", "cap",
            "cap_level"}  # fmt: skip
    for p in d["points"]:
        assert keys <= set(p)
        if p["alpha"] is not None:
            assert list(p["modes"]) == list(MODE_NAMES)
            for m in p["modes"].values():
                assert set(m) == {"wn", "zeta", "level"}
    assert {p["va"] for p in d["points"]} == {10.0, 15.0, 20.0, 25.0, 30.0}
    assert sorted({p["gamma"] for p in d["points"]}) == pytest.approx([0.0, math.radians(4.0)], abs=1e-15)
    b = d["boundaries"]
    assert {"stall_va", "max_va", "max_climb_rate", "min_sink_rate"} <= set(b)
    assert all(len(v) == 1 for v in b.values())  # one altitude
    p10 = next(p for p in d["points"] if p["va"] == 10.0)
    assert p10["feasible"] is False and p10["limits_exceeded"] == {"convergence": None}


def test_default_grid_spans_the_boundaries(cessna):
    ac, _ = cessna
    em = envelope_map(ac)
    assert len(em.altitude) == 5 and em.altitude[0] == 0.0 and em.altitude[-1] == 2 * ac.cruise.altitude
    assert em.gamma == (0.0,) and len(em.va) == 12
    assert em.va[0] < min(b.stall_va for b in em.boundaries) and em.va[-1] > max(b.max_va for b in em.boundaries)
    assert any(p.feasible for p in em.points) and not all(p.feasible for p in em.points)


def test_table(capsys):
    rc, out, _ = run(capsys, "envelope", "--aircraft", "cessna172", "--va", "20:60:3", "--altitude", "0:3000:2")
    assert rc == 0
    lines = out.splitlines()
    assert lines[0].startswith("cessna172: envelope map (class I, category B")
    assert any("alpha" in ln and ln.split()[0] == "0" for ln in lines)  # the stall limit of the sea-level row
    rows = [ln for ln in lines if ln.strip().startswith(("20.0", "40.0", "60.0"))]
    assert len(rows) == 6 and "alpha" in rows[0] and "ok" in rows[1]


@pytest.mark.parametrize("argv, needle", [
    (["--va", "30:20:3"], "MIN 30 is above MAX 20"),
    (["--va", "20:30:0"], "N must be an integer >= 1"),
    (["--va", "20:30:x"], "N must be an integer >= 1"),
    (["--va", "20:30"], "must be MIN:MAX:N"),
    (["--va", "-5:30:3"], "airspeeds must be positive"),  # a negative MIN is a value, not an option
    (["--va=-5:30:3"], "airspeeds must be positive"),
    (["--va", "20:30:1"], "N = 1 needs MIN = MAX"),
    (["--altitude", "0:90000:3"], "outside the range"),
    (["--altitude", "3000:0:3"], "MIN 3000 is above MAX 0"),
    (["--altitude", "-900:0:3"], "outside the range"),
    (["--gamma-deg", "0,95"], "within (-90, 90) deg"),
    (["--gamma-deg", "a"], "comma-separated numbers"),
    (["--va", "nan:30:3"], "non-finite"),
    (["--va", "10:30:100000000"], "more than 500 values"),
    (["--va", "10:30:200", "--altitude", "0:3000:200"], "more than 20000"),
])  # fmt: skip
def test_bad_ranges_exit_2_with_one_line(capsys, argv, needle):
    rc, out, err = run(capsys, "envelope", "--aircraft", "aerosonde", *argv)
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err, err


# -- figures -------------------------------------------------------------------------------------------------------
def test_figures_written_and_show_the_feasibility(cessna_map, tmp_path, capsys):
    paths = save_envelope_figures(cessna_map, tmp_path)
    assert [p.name for p in paths] == [f"cessna172_envelope_{stem}.png" for _, stem in QUANTITIES.values()]
    # the feasibility figure by its pixels: each cell's centre shows its class colour
    fig = plot_envelope_map(cessna_map, "feasibility")
    png = tmp_path / "feas.png"
    fig.savefig(png, dpi=100)
    img = imread(png)[:, :, :3]
    H, W = img.shape[:2]
    colours = {
        "feasible": np.array(to_rgb(_FEASIBILITY[0][1])),
        "alpha": np.array(to_rgb(_FEASIBILITY[1][1])),
        "throttle": np.array(to_rgb(_FEASIBILITY[3][1])),
    }
    hits = total = 0
    for j, ax in enumerate(fig.axes[: len(cessna_map.gamma)]):
        for h in cessna_map.altitude:
            for v in cessna_map.va:
                p = cessna_map.point(v, h, cessna_map.gamma[j])
                want = "feasible" if p.feasible else ("alpha" if "alpha" in p.limits_exceeded else "throttle")
                fx, fy = (ax.transData + fig.transFigure.inverted()).transform((v + 1.2, h + 150.0))
                px = img[int((1 - fy) * H), int(fx * W)]
                total += 1
                hits += np.allclose(px, colours[want], atol=0.02)
    assert hits >= 0.95 * total, f"{hits} of {total} cells show their class colour"
    # the level maps hatch every infeasible cell
    lv = plot_envelope_map(cessna_map, "short_period")
    hatched = sum(1 for ax in lv.axes for patch in ax.patches if patch.get_hatch())
    assert hatched == sum(not p.feasible for p in cessna_map.points)


def test_plot_flag_writes_the_figures(capsys, tmp_path):
    rc, out, err = run(capsys, "envelope", "--aircraft", "aerosonde", "--va", "12:32:5", "--plot", str(tmp_path),
                       "--json")  # fmt: skip
    assert rc == 0
    figs = json.loads(out)["figures"]
    # more than empty axes (~3 kB as a palette PNG, fwctl.plotting.figure.save_figure; these 7-13 kB)
    assert len(figs) == len(QUANTITIES) and all((tmp_path / f.split("/")[-1]).stat().st_size > 5_000 for f in figs)
    assert err.count("fwctl envelope: wrote") == len(QUANTITIES)


# -- item 3: the cruise design's margins across the envelope ------------------------------------------------------
@pytest.fixture(scope="module")
def lqr_margins(aerosonde):
    from fwctl.studies.envelope_margins import envelope_margins

    ac, model = aerosonde
    return envelope_margins(ac, "lqr", (10.0, 18.0, 25.0, 32.0), (100.0,), (0.0,), model=model, workers=1)


def test_margins_at_the_design_point_equal_fwctl_analyze(lqr_margins, capsys):
    p = next(p for p in lqr_margins.points if p.design_point)
    assert (p.va, p.altitude, p.gamma) == (25.0, 100.0, 0.0) and p.analysed
    rc, out, _ = run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "lqr", "--no-sensitivity", "--json")
    assert rc == 0
    a = json.loads(out)
    assert p.requirements_pass == all(r["pass"] for r in a["requirements"])
    assert set(p.failed) == {r["name"] for r in a["requirements"] if not r["pass"]}
    assert p.Ms == pytest.approx(a["Ms"], rel=1e-9)
    acts = [lp for lp in a["loops"] if lp["break_point"] in ("delta_e", "delta_a", "delta_r", "delta_t")]
    assert p.min_disk_alpha == pytest.approx(min(lp["disk_margin"]["alpha"] for lp in acts), rel=1e-9)


def test_margins_off_design_are_the_cruise_design_not_a_redesign(lqr_margins, aerosonde):
    from fwctl.design.analysis.report import analyze
    from fwctl.design.registry import make_controller

    ac, model = aerosonde
    p = next(p for p in lqr_margins.points if p.va == 18.0)
    assert p.analysed and not p.design_point
    tp0 = trim(model, 25.0, altitude=100.0)
    cruise = make_controller("lqr", ac, tp0, model=model, lin=linearize(model, tp0))
    tp = trim(model, 18.0, altitude=100.0)
    lin = linearize(model, tp)
    assert p.Ms == pytest.approx(analyze(ac, lin, cruise, labels=False).Ms, rel=1e-9)
    local = make_controller("lqr", ac, tp, model=model, lin=lin)
    local_ms = analyze(ac, lin, local, labels=False).Ms
    assert abs(local_ms - p.Ms) > 1e-3  # a design made there would differ
    # ... and is what the local designs report there; at cruise the local design is the cruise design
    from fwctl.studies.envelope_margins import envelope_margins

    loc = envelope_margins(ac, "lqr", (18.0, 25.0), (100.0,), (0.0,), model=model, workers=1, local=True)
    assert loc.design is None and all(q.design_point for q in loc.points)
    assert loc.points[0].Ms == pytest.approx(local_ms, rel=1e-9)
    cruise_pt = next(q for q in lqr_margins.points if q.design_point)
    assert loc.points[1].as_dict() == cruise_pt.as_dict()
    # infeasible trims are not analysed: analysed exactly where the map's trim is feasible
    (low,) = [q for q in lqr_margins.points if q.va == 10.0]
    assert not low.analysed and low.requirements_pass is None and "no feasible trim" in low.note
    for q in lqr_margins.points:
        assert q.analysed == map_point(model, q.va, q.altitude, q.gamma).feasible


def test_margins_in_two_processes_equal_one(lqr_margins, aerosonde):
    from fwctl.studies.envelope_margins import envelope_margins

    ac, model = aerosonde
    two = envelope_margins(ac, "lqr", lqr_margins.va, lqr_margins.altitude, lqr_margins.gamma, model=model, workers=2)
    assert two.to_json() == lqr_margins.to_json()


def test_margin_figure_marks_failures_and_infeasible_cells(lqr_margins, tmp_path):
    import dataclasses as dc

    from fwctl.plotting.envelope_map import plot_envelope_margins, save_margin_figure

    pts = list(lqr_margins.points)
    pts[2] = dc.replace(pts[2], requirements_pass=False, failed=("Ms",))  # one failing point, to be framed
    fake = dc.replace(lqr_margins, points=tuple(pts))
    fig = plot_envelope_margins(fake)
    ax = fig.axes[0]
    framed = [pa for pa in ax.patches if not pa.get_fill() and not pa.get_hatch()]
    hatched = [pa for pa in ax.patches if pa.get_hatch()]
    assert len(framed) == sum(p.analysed and not p.requirements_pass for p in fake.points) == 1
    assert len(hatched) == sum(not p.analysed for p in fake.points) == 1
    assert save_margin_figure(lqr_margins, tmp_path).name == "aerosonde_envelope_margins_lqr.png"


def test_controller_flag_json_and_errors(capsys):
    rc, out, _ = run(capsys, "envelope", "--aircraft", "aerosonde", "--va", "18:25:2", "--gamma-deg", "0",
                     "--controller", "lqr", "--workers", "1", "--json")  # fmt: skip
    assert rc == 0
    m = json.loads(out)["margins"]["lqr"]
    assert m["design_point"] == {"va": 25.0, "altitude": 100.0, "gamma": 0.0}
    for p in m["points"]:
        assert {"va", "altitude", "design_point", "requirements_pass", "min_disk_alpha", "Ms"} <= set(p)
    assert [p["design_point"] for p in m["points"]] == [False, True]
    rc, out, _ = run(capsys, "envelope", "--aircraft", "aerosonde", "--va", "18:25:2", "--gamma-deg", "0",
                     "--controller", "lqr", "--workers", "1", "--local-designs", "--json")  # fmt: skip
    d = json.loads(out)
    assert rc == 0 and d["local_margins"]["lqr"]["design"] == "local" and d["margins"]["lqr"]["design"] == "cruise"
    assert d["local_margins"]["lqr"]["design_point"] is None
    assert [p["design_point"] for p in d["local_margins"]["lqr"]["points"]] == [True, True]
    rc, _, err = run(capsys, "envelope", "--aircraft", "aerosonde", "--local-designs")
    assert rc == 2 and "need --controller" in err
    rc, _, err = run(capsys, "envelope", "--aircraft", "aerosonde", "--controller", "nmpc")
    assert rc == 2 and "unknown controller 'nmpc'" in err and "pid, lqr, mpc" in err
    rc, _, err = run(capsys, "envelope", "--aircraft", "aerosonde", "--controller", "lqr", "--workers", "0")
    assert rc == 2 and "--workers must be >= 1" in err


def test_margins_with_computation_delay_equal_fwctl_analyze(aerosonde, capsys):
    from fwctl.studies.envelope_margins import envelope_margins

    ac, model = aerosonde
    em = envelope_margins(ac, "mpc", (25.0,), (100.0,), (0.0,), model=model, workers=1, compute_delay=True)
    (p,) = em.points
    assert p.design_point and p.analysed and em.to_json()["compute_delay"] is True
    rc, out, _ = run(capsys, "analyze", "--aircraft", "aerosonde", "--controller", "mpc", "--compute-delay",
                     "--no-sensitivity", "--json")  # fmt: skip
    a = json.loads(out)
    assert rc == 0 and a["compute_delay"] is True
    assert p.Ms == pytest.approx(a["Ms"], rel=1e-9)
    assert p.requirements_pass == all(r["pass"] for r in a["requirements"])
    plain = envelope_margins(ac, "mpc", (25.0,), (100.0,), (0.0,), model=model, workers=1)
    assert abs(plain.points[0].Ms - p.Ms) > 1e-6  # the delay changes the loop
