"""Tail-derived lateral derivatives (docs/conventions.md section 5.8)."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources

import pytest

from fwctl.model.params import aircraft_from_dict, load_aircraft
from fwctl.model.tail import tail_derivatives, tail_report


def test_formulas_against_hand_computation(cessna):
    vt = cessna.vertical_tail
    d = tail_derivatives(vt, cessna.geometry.S, cessna.geometry.b)
    S, b = 16.1651, 10.9118
    k = 1.0 * 0.95 * -2.9
    assert d.CY_beta == pytest.approx(k * 1.04 / S, rel=1e-12)
    assert d.Cn_beta == pytest.approx(-k * 1.04 * 4.6 / (S * b), rel=1e-12)
    assert d.Cl_beta == pytest.approx(k * 1.04 * 0.9 / (S * b), rel=1e-12)
    # signs: the fin gives side force against sideslip, weathercock stability, and a stable rolling moment
    assert d.CY_beta < 0 < d.Cn_beta and d.Cl_beta < 0


def test_report_beside_tabulated_values(cessna):
    rep = tail_report(cessna)
    assert rep["Cn_beta"]["tabulated"] == 0.065
    # the tail alone gives most of the weathercock stability of the tabulated C_n_beta (0.065): 0.072 here
    assert 0.5 < rep["Cn_beta"]["tail_derived"] / rep["Cn_beta"]["tabulated"] < 1.5
    assert tail_report(load_aircraft("aerosonde")) is None


def test_missing_lateral_keys_are_filled_from_the_tail():
    raw = tomllib.loads((resources.files("fwctl") / "data" / "cessna172.toml").read_text())
    d = copy.deepcopy(raw)
    for k in ("CY_beta", "Cn_beta", "Cl_beta"):
        del d["aero"][k]
    ac = aircraft_from_dict(d)
    ref = tail_derivatives(ac.vertical_tail, ac.geometry.S, ac.geometry.b)
    assert (ac.aero.CY_beta, ac.aero.Cn_beta, ac.aero.Cl_beta) == (ref.CY_beta, ref.Cn_beta, ref.Cl_beta)
    # without tail data the keys stay required
    del d["vertical_tail"]
    with pytest.raises(ValueError, match="missing key"):
        aircraft_from_dict(d)
