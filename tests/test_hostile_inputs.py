"""Hostile inputs a user can give (issue 23): each is exit 2 and one line on stderr naming the file and field, or
the flag, that caused it, caught before any allocation or solver; no traceback."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from fwctl.cli import main
from fwctl.model.errors import MAX_DATA_FILE_BYTES, AircraftFileError, read_toml
from fwctl.model.params import load_aircraft
from fwctl.model.trim import TrimError, trim

AEROSONDE = (Path(__file__).parents[1] / "fwctl" / "data" / "aerosonde.toml").read_text()


def _fails(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_a_non_utf8_aircraft_file_names_the_file_line_and_byte(tmp_path, capsys):
    f = tmp_path / "plane.toml"
    f.write_bytes(AEROSONDE.encode().replace(b"# wing area", b"# wing \xe9rea", 1))
    err = _fails(["trim", "--aircraft", str(f), "--va", "25"], capsys)
    line = AEROSONDE.splitlines().index(next(x for x in AEROSONDE.splitlines() if "# wing area" in x)) + 1
    assert str(f) in err and "not UTF-8" in err and "0xe9" in err and f"line {line}," in err


def test_a_non_utf8_scenario_file_names_the_file(tmp_path, capsys):
    f = tmp_path / "sc.toml"
    f.write_bytes(b'name = "caf\xe9"\nduration = 5.0\n')
    err = _fails(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", str(f)], capsys)
    assert str(f) in err and "[file]" in err and "line 1, column 12" in err


def test_an_oversized_data_file_is_refused_before_parsing(tmp_path):
    f = tmp_path / "huge.toml"
    f.write_bytes(b"#" * (MAX_DATA_FILE_BYTES + 1))
    with pytest.raises(AircraftFileError, match=r"huge.toml: \[file\] is \d+ bytes"):
        read_toml(f, str(f), AircraftFileError)


def test_invalid_toml_names_the_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[mass\nm = 1\n")
    with pytest.raises(AircraftFileError, match=r"broken.toml: \[toml\] invalid TOML: .*line 1"):
        load_aircraft(f)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [("S = 0.55", "S = 1e6", "wing loading"), ("S = 0.55", "S = 1e-4", "wing loading"),
     ("b = 2.8956", "b = 100.0", "aspect ratio")],
)  # fmt: skip
def test_absurd_geometry_is_an_aircraft_file_error(tmp_path, field, value, match):
    assert field in AEROSONDE
    f = tmp_path / "odd.toml"
    f.write_text(AEROSONDE.replace(field, value, 1))
    with pytest.raises(AircraftFileError, match=rf"odd.toml: \[geometry\.[Sb]\] .*{match}"):
        load_aircraft(f)


def test_the_shipped_aircraft_pass_the_geometry_guards():
    for name in ("aerosonde", "cessna172", "x8"):
        load_aircraft(name)


def test_a_run_length_beyond_memory_is_refused(tmp_path, capsys):
    f = tmp_path / "long.toml"
    f.write_text("duration = 1e9\n")
    err = _fails(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", str(f)], capsys)
    assert "long.toml: [duration]" in err and "samples" in err
    err = _fails(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "altitude-step",
                  "--duration", "1e9"], capsys)  # fmt: skip
    assert "duration 1e+09 s" in err and "MemoryError" not in err


@pytest.mark.parametrize(
    ("flags", "match"),
    [(["--va", "0"], "--va must be a finite airspeed > 0"), (["--va", "-5"], "--va must be a finite airspeed > 0"),
     (["--altitude", "1e7"], "--altitude 1e\\+07 m is outside"),
     (["--steady-wind", "nan", "0", "0"], "--steady-wind must be 3 finite numbers"),
     (["--va", "1e6"], "--va 1e\\+06.*Mach 2942")],
)  # fmt: skip
def test_start_flags_are_blamed_on_the_flag_not_the_scenario_file(flags, match, capsys):
    err = _fails(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "altitude-step",
                  "--duration", "1", *flags], capsys)  # fmt: skip
    assert "altitude-step.toml: [start]" not in err
    assert re.search(match, err), err


def test_a_wings_level_trim_that_fails_is_not_called_a_tight_turn(tmp_path):
    """A non-converged wings-level trim: the best iterate's bank is no cause, and the message must not say so."""
    with pytest.raises(TrimError) as exc:
        trim(load_aircraft("aerosonde"), 150.0)
    assert "turn too tight" not in str(exc.value)


def test_the_limit_hint_says_how_to_get_the_equilibrium():
    with pytest.raises(TrimError, match=r"to get this equilibrium anyway: enforce_limits=False, or --ignore-limits"):
        trim(load_aircraft("aerosonde"), 60.0)


def test_a_reference_after_the_end_of_the_run_is_a_file_error(tmp_path, capsys):
    f = tmp_path / "late.toml"
    f.write_text('duration = 20.0\n[[reference]]\nchannel = "altitude"\ntime = 30.0\ndelta = 10.0\n')
    err = _fails(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", str(f)], capsys)
    assert "late.toml: [reference[0].time] 30 s is not before the end of the run (duration = 20 s)" in err


def test_a_duration_that_cuts_a_reference_off_is_a_warning(capsys):
    assert main(["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "altitude-step",
                 "--duration", "0.5", "--json"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "warning: altitude-step: reference change(s) at 1 s" in err and "not flown" in err


def test_metrics_of_a_step_that_never_happened_are_absent(capsys):
    """A step scheduled after the end of a shortened run has no rise time, overshoot or settling time (null in
    JSON, - in the table), and the verdict says the run ended before it."""
    import json

    argv = ["simulate", "--aircraft", "aerosonde", "--controller", "pid", "--scenario", "altitude-step",
            "--duration", "0.5"]  # fmt: skip
    assert main([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    alt = doc["metrics"]["altitude"]
    assert alt["rise_time"] is None and alt["overshoot"] is None and alt["settling_time"] is None
    assert doc["verdict"] == "not settled" and "before the commanded change at t = 1 s" in doc["verdict_detail"]
    assert main(argv) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.strip().startswith("altitude"))
    assert row.split()[1:4] == ["-", "-", "-"]
