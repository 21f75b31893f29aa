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
