"""Aircraft files: loading, validation and the sign conventions of the shipped data."""

from __future__ import annotations

import copy
import tomllib
from importlib import resources

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fwctl.model.dynamics import Model
from fwctl.model.params import AircraftFileError, aircraft_from_dict, load_aircraft
from fwctl.model.state import Ctrl, X
from fwctl.model.tail import TAIL_FILLED


def raw(name: str) -> dict:
    return tomllib.loads((resources.files("fwctl") / "data" / f"{name}.toml").read_text())


@pytest.mark.parametrize("name", ["aerosonde", "cessna172"])
def test_builtin_files_load(name):
    ac = load_aircraft(name)
    assert ac.name == name
    assert ac.mass.m > 0 and ac.geometry.S > 0


def test_load_from_user_path(tmp_path):
    p = tmp_path / "my.toml"
    p.write_text((resources.files("fwctl") / "data" / "aerosonde.toml").read_text())
    ac = load_aircraft(p)
    assert ac.source == str(p)
    assert ac.mass.m == 11.0


def test_aerosonde_values_match_reference(aerosonde):
    # docs/aerosonde.md section 2, exact transcription.
    assert aerosonde.mass.Jxz == 0.1204 and aerosonde.atmosphere.rho == 1.2682
    assert aerosonde.propulsion.KV == pytest.approx(60 / (2 * np.pi * 145), rel=1e-6)
    assert aerosonde.propulsion.V_max == pytest.approx(3.7 * 12)
    assert aerosonde.limits.delta_e_max == pytest.approx(np.radians(25), abs=5e-5)


def test_cessna_values_match_seed(cessna):
    # docs/seed-notes.md section 3.1 (OCR decoded: C_L_uparrow = C_L_alpha, *_ie = *_delta_e, C_*_dagger = alphadot).
    a = cessna.aero
    assert (a.CL_alpha, a.CL_delta_e, a.CL_q, a.CL_alphadot) == (5.143, 0.43, 3.9, 0.0)
    assert (a.Cm_alphadot, a.Cl_delta_a, a.Cn_delta_r) == (-7.27, -0.178, -0.0657)
    assert cessna.propulsion.n_rho == 0.75 and cessna.propulsion.alpha_F == pytest.approx(np.radians(1.0))


def test_missing_file_names_builtins():
    with pytest.raises(AircraftFileError, match="built-in names: aerosonde, cessna172"):
        load_aircraft("no_such_plane")


def test_invalid_toml(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[mass\nm = 1")
    with pytest.raises(AircraftFileError, match="invalid TOML") as ei:
        load_aircraft(p)
    assert str(p) in str(ei.value)


@pytest.mark.parametrize(
    ("section", "key", "value", "field", "message"),
    [
        ("mass", "m", 0.0, "mass.m", "must be > 0"),
        ("mass", "m", -3.0, "mass.m", "must be > 0"),
        ("mass", "Jxz", 5.0, "mass.Jxz", "not positive definite"),
        ("mass", "Jz", 50.0, "mass.Jz", "triangle inequality"),
        ("geometry", "S", 0.0, "geometry.S", "must be > 0"),
        ("limits", "delta_e_min", 0.5, "limits.delta_e_max", "inverted limits"),
        ("limits", "Va_min", 80.0, "limits.Va_max", "inverted limits"),
        ("limits", "delta_t_max", 1.5, "limits.delta_t_max", "within \\[0, 1\\]"),
        ("aero", "CL_alpha", -1.0, "aero.CL_alpha", "lift slope"),
        ("propulsion", "D_prop", 0.0, "propulsion.D_prop", "must be > 0"),
        ("propulsion", "type", "jet", "propulsion.type", "is not one of"),
        ("atmosphere", "model", "mars", "atmosphere.model", "is not one of"),
        ("mass", "m", "heavy", "mass.m", "must be a number"),
        ("mass", "m", float("nan"), "mass.m", "must be finite"),
    ],
)
def test_nonphysical_values_rejected(section, key, value, field, message):
    d = raw("aerosonde")
    d[section][key] = value
    with pytest.raises(AircraftFileError, match=message) as ei:
        aircraft_from_dict(d, source="x.toml")
    assert ei.value.field == field
    assert ei.value.source == "x.toml"
    assert "x.toml" in str(ei.value)


def test_unknown_and_missing_keys_named():
    d = raw("cessna172")
    d["aero"]["CL_alhpa"] = 5.0  # a typo must fail loudly
    with pytest.raises(AircraftFileError, match="unknown key") as ei:
        aircraft_from_dict(d)
    assert ei.value.field == "aero.CL_alhpa"
    d = raw("cessna172")
    del d["mass"]["Jy"]
    with pytest.raises(AircraftFileError, match="missing key") as ei:
        aircraft_from_dict(d)
    assert ei.value.field == "mass.Jy"
    d = raw("cessna172")
    d["wings"] = {}
    with pytest.raises(AircraftFileError, match="unknown section"):
        aircraft_from_dict(d)
    d = raw("cessna172")
    del d["limits"]
    with pytest.raises(AircraftFileError, match="missing section"):
        aircraft_from_dict(d)


_SECTIONS = ["mass", "geometry", "aero", "limits"]


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(["aerosonde", "cessna172"]),
    section=st.sampled_from(_SECTIONS),
    idx=st.integers(min_value=0, max_value=100),
    mutation=st.sampled_from(["delete", "rename", "string", "bool"]),
)
def test_loader_rejects_every_malformed_file(name, section, idx, mutation):
    """Property: deleting, misspelling or mistyping any key gives AircraftFileError naming that key."""
    d = copy.deepcopy(raw(name))
    keys = sorted(d[section])
    key = keys[idx % len(keys)]
    if mutation == "delete":
        # with a [vertical_tail] section the tail fills these three (tests/test_tail.py)
        assume(not (section == "aero" and key in TAIL_FILLED and "vertical_tail" in d))
        del d[section][key]
        expected = f"{section}.{key}"
    elif mutation == "rename":
        d[section][key + "_x"] = d[section].pop(key)
        expected = f"{section}.{key}_x"
    elif mutation == "string":
        d[section][key] = "12"
        expected = f"{section}.{key}"
    else:
        d[section][key] = True
        expected = f"{section}.{key}"
    with pytest.raises(AircraftFileError) as ei:
        aircraft_from_dict(d)
    assert ei.value.field == expected


@pytest.mark.parametrize("name", ["aerosonde", "cessna172"])
def test_control_sign_conventions(name, request):
    """docs/conventions.md section 3: +delta_e nose down, +delta_a rolls right, +delta_r +side force and -yaw moment."""
    ac = load_aircraft(name)
    m = Model(ac)
    x = np.zeros(12)
    x[X.PD], x[X.U] = -1000.0, 1.2 * ac.limits.Va_min
    u = np.array([0.0, 0.0, 0.0, 0.5])
    _, _, B = m.jac(x, u, np.zeros(6))
    B = np.asarray(B)
    assert ac.aero.Cm_delta_e < 0
    assert B[X.Q, Ctrl.ELEVATOR] < 0
    assert B[X.P, Ctrl.AILERON] * np.sign(ac.aero.Cl_delta_a) > 0  # roll follows the sign of C_l_delta_a
    assert B[X.V, Ctrl.RUDDER] > 0
    assert B[X.R, Ctrl.RUDDER] < 0
    assert B[X.U, Ctrl.THROTTLE] > 0


def test_cessna_aileron_sign_is_the_seeds():
    """Seed 001 prints C_l_delta_a = -0.178 (and dp/d(delta_a) = -50.19): its aileron is positive right-wing-down
    trailing edge, the opposite of Beard & McLain's (docs/seed-notes.md section 6.2). We keep the seed's data and
    sign, so a positive Cessna aileron rolls left; controllers use the sign of a_phi2 from the model, never a
    hard-coded one."""
    ac = load_aircraft("cessna172")
    assert ac.aero.Cl_delta_a < 0


def test_design_section_sets_pid_choices_checked_by_name():
    from fwctl.design.pid_design import PIDDesign, design_pid, pid_design_for
    from fwctl.model.trim import trim

    d = raw("aerosonde")
    d["design"] = {"pid": {"zeta_phi": 1.2, "h_hold": 30}}
    ac = aircraft_from_dict(d, "mine.toml")
    assert ac.design.for_controller("pid") == {"zeta_phi": 1.2, "h_hold": 30.0}
    assert pid_design_for(ac) == PIDDesign(zeta_phi=1.2, h_hold=30.0)
    g = design_pid(ac, trim(ac, 25.0, altitude=100.0))
    assert g.design.zeta_phi == 1.2 and g.design.h_hold == 30.0
    for bad, field, words in (({"hinf": {"q": 1.0}}, "design.hinf", "unknown controller"),
                              ({"pid": {"zeta_phi": [1.0]}}, "design.pid.zeta_phi", "finite number"),
                              ({"pid": 3.0}, "design.pid", "must be a table")):  # fmt: skip
        d["design"] = bad
        with pytest.raises(AircraftFileError, match=words) as ei:
            aircraft_from_dict(d, "mine.toml")
        assert ei.value.field == field
    for bad, field, words in (({"zeta_phy": 1.0}, "design.pid.zeta_phy", "unknown key"),
                              ({"h_hold": -5.0}, "design.pid.h_hold", "positive")):  # fmt: skip
        d["design"] = {"pid": bad}
        ac = aircraft_from_dict(d, "mine.toml")  # the model does not know PIDDesign: checked at design time
        with pytest.raises(AircraftFileError, match=words) as ei:
            pid_design_for(ac)
        assert ei.value.field == field and "mine.toml" in str(ei.value)
