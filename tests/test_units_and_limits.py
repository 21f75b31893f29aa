"""Issue 12 (model side): units in messages, no 'nan', altitude ranges, limits_exceeded, readable reprs, the
aircraft file's cruise condition."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fwctl.model.linearize import linearize
from fwctl.model.params import AircraftFileError, load_aircraft
from fwctl.model.trim import RESIDUAL_TOL, TrimError, trim

DATA = Path(__file__).parent.parent / "fwctl" / "data"


def test_gamma_error_in_radians_and_degrees(aerosonde_model):
    with pytest.raises(TrimError, match=r"got 3 rad \(171\.9 deg\)") as ei:
        trim(aerosonde_model, 25.0, gamma=3.0)
    assert ei.value.limit == "request"


@pytest.mark.parametrize("kwargs", [dict(Va=float("nan")), dict(Va=25.0, R=float("nan")),
                                    dict(Va=25.0, gamma=float("nan")), dict(Va=25.0, altitude=float("nan"))])
def test_no_nan_in_error_messages(aerosonde_model, kwargs):
    with pytest.raises(TrimError) as ei:
        trim(aerosonde_model, **kwargs)
    assert "nan" not in str(ei.value).lower()


@pytest.mark.parametrize(("name", "h"), [("aerosonde", -20000.0), ("aerosonde", 25000.0), ("cessna172", -600.0),
                                         ("cessna172", 20001.0)])
def test_altitude_outside_the_atmosphere_range_is_rejected(request, name, h):
    m = request.getfixturevalue("aerosonde_model" if name == "aerosonde" else "cessna_model")
    with pytest.raises(TrimError, match=r"outside the range .* \[-500, 20000\] m") as ei:
        trim(m, m.aircraft.cruise.Va, altitude=h)
    assert ei.value.limit == "request"


def test_ignore_limits_returns_the_equilibrium_and_what_it_exceeds(aerosonde_model):
    """Seed 002's project (docs/seed-notes.md section 4.13): 17 m/s, R = 150 m needs 25.1 deg of elevator (limit 25)."""
    ac = aerosonde_model.aircraft
    with pytest.raises(TrimError, match=r"elevator -25\.1\d deg outside \[-25\.00, 25\.00\] deg") as ei:
        trim(aerosonde_model, 17.0, R=150.0)
    assert ei.value.limit == "elevator" and "--ignore-limits" in str(ei.value)
    tp = trim(aerosonde_model, 17.0, R=150.0, enforce_limits=False)
    assert tp.residual <= RESIDUAL_TOL
    ex = tp.limits_exceeded(ac)
    assert list(ex) == ["delta_e"]
    assert ex["delta_e"] == pytest.approx(ac.limits.delta_e_min - tp.u[0], rel=1e-12)
    assert 0 < ex["delta_e"] < math.radians(0.2)
    assert trim(aerosonde_model, 25.0).limits_exceeded(ac) == {}


def test_ignore_limits_covers_alpha(cessna_model):
    ac = cessna_model.aircraft
    with pytest.raises(TrimError) as ei:
        trim(cessna_model, 25.0, altitude=1000.0)
    assert ei.value.limit == "stall"
    tp = trim(cessna_model, 25.0, altitude=1000.0, enforce_limits=False)
    ex = tp.limits_exceeded(ac)
    assert ex["alpha"] == pytest.approx(tp.alpha - ac.aero.alpha_max, rel=1e-12) and ex["alpha"] > 0


def test_readable_reprs(trim_25ms, aerosonde_model):
    r = repr(trim_25ms)
    assert r.startswith("TrimPoint(aerosonde: Va=25 m/s, gamma=0 deg, R=inf m, h=100 m;") and "array" not in r
    lr = repr(linearize(aerosonde_model, trim_25ms))
    assert lr.startswith("LinearModel(aerosonde about Va=25 m/s") and "array" not in lr and len(lr) < 600


def test_shipped_cruise_conditions_and_python_default_altitude(cessna_model):
    a, c = load_aircraft("aerosonde"), load_aircraft("cessna172")
    assert (a.cruise.Va, a.cruise.altitude, a.cruise.stated) == (25.0, 100.0, True)
    assert (c.cruise.Va, c.cruise.altitude, c.cruise.stated) == (55.0, 1524.0, True)
    assert trim(cessna_model, 55.0).altitude == 1524.0  # the Python default equals the CLI's


def test_renamed_copy_keeps_its_cruise_and_a_file_without_one_says_so(tmp_path):
    text = (DATA / "aerosonde.toml").read_text().replace('name = "aerosonde"', 'name = "my_uav"')
    (tmp_path / "my_uav.toml").write_text(text)
    mine = load_aircraft(tmp_path / "my_uav.toml")
    assert (mine.name, mine.cruise.Va, mine.cruise.altitude) == ("my_uav", 25.0, 100.0)
    start = text.index("[cruise]")
    bare = text[:start] + text[text.index("[limits]"):]
    (tmp_path / "bare.toml").write_text(bare)
    cr = load_aircraft(tmp_path / "bare.toml").cruise
    assert (cr.Va, cr.altitude, cr.stated) == (23.5, 100.0, False)
    (tmp_path / "bad.toml").write_text(text.replace("Va = 25.0", "Va = 50.0"))
    with pytest.raises(AircraftFileError, match=r"bad\.toml: \[cruise\.Va\] must be within") as ei:
        load_aircraft(tmp_path / "bad.toml")
    assert ei.value.field == "cruise.Va"
    (tmp_path / "low.toml").write_text(text.replace("altitude = 100.0", "altitude = -20000.0"))
    with pytest.raises(AircraftFileError, match=r"\[cruise\.altitude\]"):
        load_aircraft(tmp_path / "low.toml")
