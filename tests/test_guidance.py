"""Guidance geometry and laws (issue 25): segments, half-planes, fillets, Dubins paths, vector field, L1, NPFG.

References are independent of the code under test: closed-form geometry (distances, tangency, arc lengths),
the textbook limits of each law, and brute-force minima.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import shipped_aircraft

from fwctl.guidance import (
    L1,
    NPFG,
    Arc,
    HalfPlane,
    Line,
    NPFGSettings,
    PathManager,
    VectorField,
    Waypoint,
    bank_feedforward,
    bearing_feasibility,
    build_path,
    dubins,
    make_guidance,
    min_turn_radius,
)
from fwctl.sim.mission_file import MissionFileError, parse_mission

DEG = math.pi / 180.0


def test_line_cross_track_sign_and_value():
    line = Line(10.0, 20.0, 30 * DEG)
    # a point 5 m to the right of the line (course + 90 deg), 40 m along it
    c, s = math.cos(30 * DEG), math.sin(30 * DEG)
    pn, pe = 10 + 40 * c - 5 * s, 20 + 40 * s + 5 * c
    pp = line.local(pn, pe)
    assert pp.e == pytest.approx(5.0, abs=1e-12)
    assert (pp.n, pp.e_closest) == pytest.approx((10 + 40 * c, 20 + 40 * s), abs=1e-12)
    assert pp.kappa == 0.0 and pp.chi_p == pytest.approx(30 * DEG)


@pytest.mark.parametrize("direction", [1, -1])
def test_arc_local_geometry(direction):
    arc = Arc(0.0, 0.0, 100.0, direction, 2 * math.pi)
    pp = arc.local(0.0, 90.0)  # east of the centre, 10 m inside
    assert pp.e == pytest.approx(direction * 10.0)  # inside is right of a clockwise path, left of a ccw one
    assert pp.chi_p == pytest.approx(math.pi if direction == 1 else 0.0, abs=1e-12)  # cw at east: heading south
    assert pp.kappa == pytest.approx(direction / 100.0)
    assert math.hypot(pp.n, pp.e_closest) == pytest.approx(100.0)


def test_half_plane_and_line_switching():
    hp = HalfPlane(100.0, 0.0, 1.0, 0.0)
    assert not hp.contains(99.9, 50.0) and hp.contains(100.0, -50.0)
    with pytest.raises(ValueError, match="unit vector"):
        HalfPlane(0.0, 0.0, 2.0, 0.0)


def _square(n=4, side=500.0):
    pts = [(0.0, 0.0), (side, 0.0), (side, side), (0.0, side), (0.0, 2 * side)][:n]
    return [Waypoint(a, b, 100.0) for a, b in pts]


def test_fillets_are_tangent_to_both_legs():
    R = 120.0
    legs = build_path(_square(), [], "fillets", R, 25.0)
    arcs = [lg.segment for lg in legs if lg.kind == "fillet"]
    lines = [lg.segment for lg in legs if lg.kind == "line"]
    assert len(arcs) == 2 and len(lines) == 3
    for arc, before, after in zip(arcs, lines[:-1], lines[1:], strict=True):
        for ln in (before, after):  # the centre is R from both carrier lines
            assert abs(ln.local(arc.cn, arc.ce).e) == pytest.approx(R, rel=1e-12)
        assert arc.sweep == pytest.approx(math.pi / 2)
        # the next line starts where the fillet ends, on the circle
        assert math.hypot(after.rn - arc.cn, after.re - arc.ce) == pytest.approx(R)
    assert [lg.waypoint for lg in legs] == [-1, 1, -1, 2, 3]


def test_fillet_that_does_not_fit_names_the_waypoint():
    with pytest.raises(ValueError, match="waypoint 1"):
        build_path(_square(side=100.0), [], "fillets", 150.0, 25.0)


def test_lines_switch_on_bisector_half_planes():
    legs = build_path(_square(), [], "lines", 100.0, 25.0)
    hp = legs[0].segment.end
    assert (hp.qn, hp.qe) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))  # bisects north and east
    pm = PathManager(legs)
    pm.update(0.0, 0.0, 0.0)
    assert pm.index == 0
    pm.update(1.0, 499.0, 2.0)  # (499 - 500) + 2 > 0: inside the bisector half-plane
    assert pm.index == 1 and pm.reached == {0: 0.0, 1: 1.0}


def _dubins_length_brute(ps, chi_s, pe, chi_e, R):
    """Shortest CSC length by sampling the straight part's course (independent of dubins()'s tangent formulas)."""
    best = math.inf
    psi = np.linspace(-math.pi, math.pi, 400001)
    t = np.stack([np.cos(psi), np.sin(psi)])
    for ls in (1, -1):
        for le in (1, -1):
            cs = np.array(ps) + R * np.array([math.cos(chi_s + ls * math.pi / 2), math.sin(chi_s + ls * math.pi / 2)])
            ce = np.array(pe) + R * np.array([math.cos(chi_e + le * math.pi / 2), math.sin(chi_e + le * math.pi / 2)])
            z1 = cs[:, None] + R * np.stack([np.cos(psi - ls * math.pi / 2), np.sin(psi - ls * math.pi / 2)])
            z2 = ce[:, None] + R * np.stack([np.cos(psi - le * math.pi / 2), np.sin(psi - le * math.pi / 2)])
            d = z2 - z1
            ok = (np.abs(d[0] * t[1] - d[1] * t[0]) < 0.01 * R) & (np.sum(d * t, axis=0) >= 0)
            L = R * (np.mod(ls * (psi - chi_s), 2 * math.pi) + np.mod(le * (chi_e - psi), 2 * math.pi)) + np.hypot(*d)
            if ok.any():
                best = min(best, float(L[ok].min()))
    return best


@pytest.mark.parametrize(
    "case",
    [
        ((0, 0), 0.0, (600, 300), 90 * DEG),
        ((0, 0), 0.0, (100, -400), 180 * DEG),
        ((0, 0), 45 * DEG, (-300, 200), -30 * DEG),
        ((0, 0), 0.0, (500, 400), 0.0),
        ((0, 0), 0.0, (500, -400), 0.0),
    ],
)
def test_dubins_continuous_tangent_and_shortest(case):
    ps, chi_s, pe, chi_e = case
    R = 100.0
    L, segs = dubins(ps, chi_s, pe, chi_e, R)
    if pe[0] == 500:  # a lateral offset at the same course: a crossing tangent (right-straight-left or mirror)
        assert [k for k, _ in segs] == ["dubins_arc", "dubins_line", "dubins_arc"]
        assert segs[0][1].direction == -segs[2][1].direction
    # continuity and tangency: each segment starts where the last ended, on the same course
    p, chi = np.array(ps, float), chi_s
    total = 0.0
    for _, seg in segs:
        pp = seg.local(*p)
        assert abs(pp.e) < 1e-6 and abs(math.remainder(pp.chi_p - chi, 2 * math.pi)) < 1e-6
        end = seg.end
        assert abs(seg.local(end.rn, end.re).e) < 1e-6  # the end point lies on the segment
        p = np.array([end.rn, end.re])
        chi = math.atan2(end.qe, end.qn)
        total += seg.radius * seg.sweep if isinstance(seg, Arc) else math.hypot(end.rn - seg.rn, end.re - seg.re)
    assert p == pytest.approx(np.array(pe, float), abs=1e-6)
    assert abs(math.remainder(chi - chi_e, 2 * math.pi)) < 1e-9
    assert total == pytest.approx(L, rel=1e-9)
    assert L == pytest.approx(_dubins_length_brute(ps, chi_s, pe, chi_e, R), rel=2e-3)


def test_vector_field_limits():
    vf = VectorField()
    s = vf.settings
    line = Line(0.0, 0.0, 0.0)
    on = vf.command(line.local(0.0, 0.0), 0, 0, 25, 0, 0, 0, 25, 0, 0.01)
    assert on.course == 0.0
    far = vf.command(line.local(0.0, 1e6), 0, 1e6, 25, 0, 0, 0, 25, 0, 0.01)
    assert far.course == pytest.approx(-s.chi_inf, rel=1e-4)  # far right: chi_q - chi_inf
    arc = Arc(0.0, 0.0, 100.0, 1, math.inf)
    out = vf.command(arc.local(1e6, 0.0), 1e6, 0, 25, 0, 0, 0, 25, 0, 0.01)  # far north, cw orbit
    assert out.course == pytest.approx(-math.pi, abs=1e-4) or out.course == pytest.approx(math.pi, abs=1e-4)


def test_l1_reference_point_on_circle_at_distance_L():
    arc = Arc(0.0, 0.0, 150.0, -1, math.inf)
    pn, pe = 170.0, 30.0
    pp = arc.local(pn, pe)
    rn, re = L1().reference_point(pp, pn, pe, 120.0)
    assert math.hypot(rn, re) == pytest.approx(150.0)
    assert math.hypot(rn - pn, re - pe) == pytest.approx(120.0)
    assert math.atan2(re, rn) < math.atan2(pe, pn)  # ahead on a ccw orbit: the bearing from the centre decreases


def test_l1_steady_circle_needs_no_feedforward():
    """On the circle with the velocity on the tangent, a = 2 V^2 sin(eta) / L1 = V^2 / R (Park et al.)."""
    R, V = 200.0, 25.0
    arc = Arc(0.0, 0.0, R, 1, math.inf)
    law = L1()
    pn, pe = 0.0, R  # east point, cw: heading south
    law.reset()
    cmd = law.command(arc.local(pn, pe), pn, pe, -V, 0.0, 0.0, 0.0, V, math.pi, 0.01)
    assert cmd.course_rate * V == pytest.approx(V * V / R, rel=1e-9)


def test_bank_feedforward_is_the_coordinated_turn():
    """The bank fed forward for a law's course rate: Beard & McLain's orbit feed-forward
    ``atan(Vg^2 / (g R cos(chi - psi)))`` for a ground course, ``atan(Va chi_dot / g)`` for an air-relative one."""
    from dataclasses import replace

    g, R = 9.81, 200.0
    arc = Arc(0.0, 0.0, R, 1, math.inf)  # clockwise: the course increases, a right (positive) bank
    cmd = VectorField().command(arc.local(0.0, R), 0.0, R, -25.0, 0.0, 0.0, 0.0, 25.0, math.pi, 0.01)  # on the circle
    assert cmd.course_rate == pytest.approx(25.0 / R)
    assert bank_feedforward(cmd, -25.0, 0.0, -25.0, 0.0, g=g) == pytest.approx(math.atan(25.0**2 / (g * R)))
    # crabbing 14 deg into a 5 m/s crosswind at 20 m/s over the ground: the turn needs more lateral acceleration
    crab = math.atan2(5.0, 20.0)
    turning = replace(cmd, course_rate=20.0 / R)
    phi = bank_feedforward(turning, 20.0, 0.0, 20.0, 5.0, g=g)
    assert phi == pytest.approx(math.atan(20.0**2 / (g * R * math.cos(crab))), rel=1e-12)
    # the cosine is held at min_cos beyond a 60 deg crab
    assert bank_feedforward(turning, 20.0, 0.0, 5.0, 20.0, g=g) == pytest.approx(math.atan(2 * 20.0**2 / (g * R)))
    # NPFG's air-relative rate kappa Vg^2 / Va: the air velocity's lateral acceleration kappa Vg^2 (5 m/s tailwind)
    npfg = NPFG().command(arc.local(0.0, R), 0.0, R, -30.0, 0.0, -5.0, 0.0, 25.0, math.pi, 0.01)
    assert npfg.air_relative
    assert bank_feedforward(npfg, -30.0, 0.0, -25.0, 0.0, g=g) == pytest.approx(math.atan(30.0**2 / (g * R)))
    with pytest.raises(ValueError, match="min_cos"):
        bank_feedforward(cmd, 1.0, 0.0, 1.0, 0.0, min_cos=0.0)


def test_bearing_feasibility():
    assert bearing_feasibility(1, 0, 0, 0, 20, 1.5) == 1.0
    assert bearing_feasibility(1, 0, -25, 0, 20, 1.5) == 0.0  # headwind beyond the airspeed
    assert bearing_feasibility(1, 0, 25, 0, 20, 1.5) == 1.0  # a tailwind is no obstacle
    mid = bearing_feasibility(1, 0, 0, 19.25, 20, 1.5)  # crosswind half-way into the buffer
    assert mid == pytest.approx(0.5, abs=1e-12)


def test_npfg_raises_airspeed_for_min_ground_speed():
    law = NPFG(NPFGSettings(min_ground_speed=5.0, va_max=35.0))
    line = Line(0.0, 0.0, 0.0)
    cmd = law.command(line.local(0, 0), 0, 0, 2.0, 0.0, -10.0, 0.0, 12.0, 0.0, 0.01)  # 10 m/s headwind
    assert cmd.airspeed == pytest.approx(15.0)
    assert cmd.feasibility == 1.0 and cmd.air_relative
    cmd = law.command(line.local(0, 0), 0, 0, -5.0, 0.0, -30.0, 0.0, 25.0, 0.0, 0.01)  # wind beyond the airspeed
    assert cmd.feasibility == 0.0
    assert cmd.course == pytest.approx(0.0)  # heads into the wind
    assert cmd.airspeed == 35.0  # the ceiling


def test_min_turn_radius():
    assert min_turn_radius(25.0, 45 * DEG, 5.0, bank_fraction=1.0) == pytest.approx(900 / 9.81)
    with pytest.raises(ValueError):
        min_turn_radius(25.0, 2.0)


def test_make_guidance_names():
    assert {make_guidance(n).name for n in ("vf", "l1", "npfg")} == {"vf", "l1", "npfg"}
    with pytest.raises(ValueError, match="valid: vf, l1, npfg"):
        make_guidance("pure-pursuit")


@pytest.fixture(scope="module")
def aerosonde():
    return shipped_aircraft("aerosonde")


_OK = {"name": "m", "waypoint": [{"n": 0, "e": 0, "altitude": 100}, {"n": 500, "e": 0, "altitude": 100}]}


@pytest.mark.parametrize(
    "raw, field",
    [
        ({**_OK, "radious": 3}, "radious"),
        ({**_OK, "path": "spline"}, "path"),
        ({"waypoint": [{"n": 0, "e": 0}]}, "waypoint[0].altitude"),
        ({"waypoint": [{"n": 0, "e": 0, "altitude": 100}]}, "waypoint"),
        (
            {
                "orbit": [
                    {"center_n": 0, "center_e": 0, "radius": 100, "altitude": 100, "direction": "left", "turns": 1}
                ]
            },
            "orbit[0].direction",
        ),
        ({**_OK, "start": {"va": 99.0}}, "start.va"),
        ({**_OK, "wind": {"turbulence": "extreme"}}, "wind.turbulence"),
        ({**_OK, "wind": {"steady": [1, 2]}}, "wind.steady"),
    ],
)
def test_mission_file_errors_name_file_and_field(aerosonde, raw, field):
    with pytest.raises(MissionFileError) as exc:
        parse_mission(raw, aerosonde, "my.toml")
    assert exc.value.field == field and str(exc.value).startswith("my.toml: [")
