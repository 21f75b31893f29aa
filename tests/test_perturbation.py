"""Monte-Carlo perturbations of the aircraft: aero, mass, inertia (the mass distribution) and CG position."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fwctl.model.errors import AircraftFileError
from fwctl.model.linearize import linearize
from fwctl.model.params import validate
from fwctl.model.perturb import (
    CG_KEY,
    INERTIA_KEYS,
    aero_fields,
    perturbation,
    perturbed_aircraft,
    perturbed_inertia,
    perturbed_names,
)
from fwctl.model.state import X
from fwctl.model.trim import trim
from fwctl.studies.campaign_run import draw_specs


def _inertia(m, x, y, z):
    return (np.sum(m * (y**2 + z**2)), np.sum(m * (x**2 + z**2)), np.sum(m * (x**2 + y**2)), np.sum(m * x * z))


def test_inertia_perturbation_is_a_stretched_body(aerosonde):
    """Independent check: a cloud of point masses, its inertia, the cloud stretched by sqrt(f) along each axis."""
    rng = np.random.default_rng(3)
    m = rng.uniform(0.1, 1.0, 200)
    x, y = rng.normal(0, 1.0, 200), rng.normal(0, 1.5, 200)
    z = rng.normal(0, 0.3, 200) + 0.2 * x  # a product of inertia Jxz != 0
    Jx, Jy, Jz, Jxz = _inertia(m, x, y, z)
    base = dataclasses.replace(aerosonde.mass, Jx=Jx, Jy=Jy, Jz=Jz, Jxz=Jxz)
    f = (1.08, 0.93, 1.1)
    got = perturbed_inertia(base, *f)
    ref = _inertia(m, x * math.sqrt(f[0]), y * math.sqrt(f[1]), z * math.sqrt(f[2]))
    np.testing.assert_allclose((got.Jx, got.Jy, got.Jz, got.Jxz), ref, rtol=1e-12)
    assert got.m == base.m
    same = perturbed_inertia(aerosonde.mass, 1.0, 1.0, 1.0)
    np.testing.assert_allclose((same.Jx, same.Jy, same.Jz, same.Jxz),
                               (aerosonde.mass.Jx, aerosonde.mass.Jy, aerosonde.mass.Jz, aerosonde.mass.Jxz),
                               rtol=1e-14)  # fmt: skip


def test_every_draw_stays_a_rigid_body_where_independent_factors_would_not(aerosonde, cessna):
    for ac in (aerosonde, cessna):
        perturb = perturbation(0.10, aero_fields(ac))
        for spec in draw_specs(200, 7, perturb):
            p = perturbed_aircraft(ac, spec.params)  # validates: rigid-body triangle inequality, CG on the chord
            assert abs(p.geometry.cg_mac - ac.geometry.cg_mac) <= 0.05 + 1e-12
    # the naive alternative, Jx and Jy 10 % down and Jz 10 % up, is no rigid body for the Aerosonde
    m = aerosonde.mass
    naive = dataclasses.replace(aerosonde, mass=dataclasses.replace(m, Jx=0.9 * m.Jx, Jy=0.9 * m.Jy, Jz=1.1 * m.Jz))
    with pytest.raises(AircraftFileError, match="triangle"):
        validate(naive)


def test_new_groups_keep_the_aero_and_mass_draws_of_older_campaigns(aerosonde):
    fields = aero_fields(aerosonde)
    old = draw_specs(5, 11, perturbation(0.1, fields, ("aero", "mass")))
    new = draw_specs(5, 11, perturbation(0.1, fields))
    for a, b in zip(old, new, strict=True):
        assert a.seed == b.seed and all(b.params[k] == v for k, v in a.params.items())
        assert set(b.params) == set(a.params) | set(INERTIA_KEYS) | {CG_KEY}
    assert perturbed_names(fields, ("cg",)) == [CG_KEY]
    with pytest.raises(ValueError, match="unknown perturbation group"):
        perturbation(0.1, fields, ("aero", "wing"))
    with pytest.raises(ValueError, match="spread"):
        perturbation(1.5, fields)


def test_cg_shift_moves_the_static_margin_by_cl_alpha_times_the_shift(aerosonde):
    """An aft CG shift d (fraction of the MAC) adds about CL_alpha d to Cm_alpha (small-angle moment transfer):
    the pitch stiffness M_w of the linear model drops by rho Va S c CL_alpha d / (2 Jy), within 10 %
    (the drag and the tilt of the lift with alpha make up the rest)."""
    d = 0.05
    aft = perturbed_aircraft(aerosonde, {CG_KEY: d})
    assert aft.geometry.cg_mac == pytest.approx(aerosonde.geometry.cg_mac + d)
    Va = 25.0
    lin0, lin1 = (linearize(a, trim(a, Va, altitude=0.0)) for a in (aerosonde, aft))
    dMw = lin1.A[X.Q, X.W] - lin0.A[X.Q, X.W]
    g, rho = aerosonde.geometry, 1.225
    expect = rho * Va * g.S * g.c * aerosonde.aero.CL_alpha * d / (2 * aerosonde.mass.Jy)
    assert dMw > 0 and dMw == pytest.approx(expect, rel=0.10)
    with pytest.raises(AircraftFileError, match="cg_mac"):
        perturbed_aircraft(aerosonde, {CG_KEY: 0.9})


def test_cli_montecarlo_rejects_an_unknown_group(capsys):
    from fwctl.cli import main

    assert main(["montecarlo", "--aircraft", "aerosonde", "--controllers", "pid", "--scenario", "altitude-step",
                 "--runs", "1", "--perturb", "aero,wings"]) == 2  # fmt: skip
    assert "wings" in capsys.readouterr().err


# -- the draws against their stated distribution (module docstring of fwctl.model.perturb) ---------------------
N_DRAWS = 4000


def _draws(ac, spread, groups=("aero", "mass", "inertia", "cg"), n=N_DRAWS, seed=5):
    """``n`` draws as the campaigns make them (draw_specs), as {key: array of the n values}."""
    specs = draw_specs(n, seed, perturbation(spread, aero_fields(ac), groups))
    return {k: np.array([s.params[k] for s in specs]) for k in specs[0].params}


@pytest.mark.parametrize("spread", [0.10, 0.30])
def test_every_perturbed_quantity_is_uniform_with_the_stated_spread(aerosonde, spread):
    """Every factor is uniform on [1 - s, 1 + s] and the CG shift uniform on [-s/2, +s/2] of the MAC (mean, standard
    deviation s / sqrt(3), bounds, and a Kolmogorov-Smirnov test against that uniform law at the 0.1 % level), each
    drawn independently of the others (every pairwise correlation within 4.5 standard errors, 1 / sqrt(N))."""
    from scipy import stats

    d = _draws(aerosonde, spread)
    keys = list(d)
    assert keys == [*aero_fields(aerosonde), "mass", *INERTIA_KEYS, CG_KEY]
    assert len(aero_fields(aerosonde)) >= 20 and "Cn_r" in keys and "CY_beta" in keys and "CL_alpha" in keys
    se = 1.0 / math.sqrt(N_DRAWS)
    for k, v in d.items():
        lo, half = (-spread / 2, spread / 2) if k == CG_KEY else (1.0 - spread, spread)
        mid, std = lo + half, half / math.sqrt(3.0)
        assert v.min() >= lo and v.max() <= lo + 2 * half, k
        assert v.min() < lo + 0.01 * half and v.max() > lo + 1.99 * half, k  # the whole interval is used
        assert abs(v.mean() - mid) < 4 * std * se, (k, v.mean())
        assert abs(v.std() / std - 1.0) < 4 * math.sqrt(0.2) * se, (k, v.std())  # Var(s^2) = 0.8 sigma^4 (uniform)
        assert stats.kstest(v, stats.uniform(loc=lo, scale=2 * half).cdf).pvalue > 1e-3, k
    corr = np.corrcoef(np.array([d[k] for k in keys]))
    off = np.abs(corr[~np.eye(len(keys), dtype=bool)])
    assert off.max() < 4.5 * se, off.max()


def _inertia_tensor(mass):
    return np.array([[mass.Jx, 0.0, -mass.Jxz], [0.0, mass.Jy, 0.0], [-mass.Jxz, 0.0, mass.Jz]])


def test_each_draw_is_applied_to_its_own_group_and_to_nothing_else(aerosonde):
    """The aircraft of a draw, field by field, against the draw: aero derivatives and mass times their factors;
    the inertia that of the body stretched by the square roots of the Sx, Sy, Sz factors (second moments
    S_i = (J_j + J_k - J_i) / 2 recomputed here, Jxz times sqrt(fx fz)); cg_mac plus the shift; everything else
    exactly nominal."""
    ac = aerosonde
    m0 = ac.mass
    S = np.array([m0.Jy + m0.Jz - m0.Jx, m0.Jx + m0.Jz - m0.Jy, m0.Jx + m0.Jy - m0.Jz]) / 2
    fields = aero_fields(ac)
    ratios = []
    for spec in draw_specs(50, 21, perturbation(0.10, fields)):
        f = spec.params
        p = perturbed_aircraft(ac, f)
        for fl in dataclasses.fields(ac.aero):
            nominal = getattr(ac.aero, fl.name)
            if fl.name in fields:
                assert getattr(p.aero, fl.name) == pytest.approx(nominal * f[fl.name], rel=1e-15), fl.name
            else:  # the stall-blend shape, alpha_max and options: untouched
                assert getattr(p.aero, fl.name) == nominal, fl.name
        fx, fy, fz = (f[k] for k in INERTIA_KEYS)
        assert p.mass.m == pytest.approx(m0.m * f["mass"], rel=1e-15)
        np.testing.assert_allclose((p.mass.Jx, p.mass.Jy, p.mass.Jz, p.mass.Jxz),
                                   (fy * S[1] + fz * S[2], fx * S[0] + fz * S[2], fx * S[0] + fy * S[1],
                                    m0.Jxz * math.sqrt(fx * fz)), rtol=1e-13)  # fmt: skip
        ratios.append((p.mass.Jx / m0.Jx, p.mass.Jy / m0.Jy, p.mass.Jz / m0.Jz))
        assert p.geometry.cg_mac == pytest.approx(ac.geometry.cg_mac + f[CG_KEY], abs=1e-15)
        assert dataclasses.replace(p.geometry, cg_mac=ac.geometry.cg_mac) == ac.geometry
        assert dataclasses.replace(p.mass, m=m0.m, Jx=m0.Jx, Jy=m0.Jy, Jz=m0.Jz, Jxz=m0.Jxz) == m0
        assert dataclasses.replace(p, aero=ac.aero, mass=m0, geometry=ac.geometry) == ac
    r = np.array(ratios)
    assert np.all(np.abs(r - 1.0) <= 0.10 + 1e-12) and np.all(r.std(axis=0) > 0.02)  # applied, within the spread


@pytest.mark.parametrize("groups", [("aero",), ("mass",), ("inertia",), ("cg",), ("aero", "cg"), ("mass", "inertia")])
def test_groups_not_selected_are_untouched(aerosonde, groups):
    """``--perturb`` groups: a draw holds the keys of the selected groups only, and the aircraft it makes differs
    from the nominal one in those groups' fields only (every selected group moving in every draw)."""
    ac = aerosonde
    fields = aero_fields(ac)
    m0 = ac.mass
    for spec in draw_specs(20, 2, perturbation(0.10, fields, groups)):
        assert list(spec.params) == perturbed_names(fields, groups)
        p = perturbed_aircraft(ac, spec.params)
        moved = {"aero": p.aero != ac.aero, "mass": p.mass.m != m0.m,
                 "inertia": (p.mass.Jx, p.mass.Jy, p.mass.Jz, p.mass.Jxz) != (m0.Jx, m0.Jy, m0.Jz, m0.Jxz),
                 "cg": p.geometry.cg_mac != ac.geometry.cg_mac}  # fmt: skip
        assert {g for g, v in moved.items() if v} == set(groups)
        if "aero" in groups:
            assert all(getattr(p.aero, k) != getattr(ac.aero, k) for k in fields if getattr(ac.aero, k) != 0.0)
        assert dataclasses.replace(p, aero=ac.aero, mass=m0, geometry=ac.geometry) == ac


@pytest.mark.parametrize("spread", [0.10, 0.50, 0.95])
def test_every_draw_is_a_rigid_body_at_any_spread(aerosonde, cessna, spread):
    """For any spread below 1 the inertia of every draw is a rigid body's: the tensor positive definite and each
    principal moment no larger than the sum of the other two (checked here on the eigenvalues, independently of
    ``validate``), with positive mass."""
    for ac in (aerosonde, cessna):
        groups = ("aero", "mass", "inertia") if spread > 0.2 else ("aero", "mass", "inertia", "cg")  # CG on the chord
        for spec in draw_specs(300, 13, perturbation(spread, aero_fields(ac), groups)):
            p = perturbed_aircraft(ac, spec.params)
            lam = np.linalg.eigvalsh(_inertia_tensor(p.mass))
            assert lam.min() > 0 and p.mass.m > 0
            assert np.all(lam <= lam.sum() - lam + 1e-12 * lam.sum()), lam
