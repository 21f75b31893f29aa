"""``fwctl tune --rederive`` re-derives the shipped designs (issue 21, item 4: "``fwctl tune`` re-derives each (to
the optimizer's tolerance) in <= 60 s on 2 cores").

Each aircraft file's ``[design.<controller>.derivation]`` states the tuning whose result its ``[design.<controller>]``
values are (:mod:`fwctl.design.tuning.derivation`). The full re-derivation of every design is marked ``rederive``
(off by default: ``pytest -m rederive``, ~3 min of CPU); the default suite re-derives the cheapest one (the Aerosonde
MPC, ~6 s of CPU) and checks the table's parsing.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from fwctl.design.tuning.derivation import DerivationError, load_derivation, rederive, start_aircraft
from fwctl.model.params import load_aircraft

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = [(a, c) for a in ("aerosonde", "cessna172", "x8") for c in ("pid", "lqr", "mpc")]
#: Designs whose file states no derivation yet (strict: a derivation added makes its entry fail here).
NOT_YET: dict[tuple[str, str], str] = {}
#: Issue 21's bound on one re-derivation [s], compared with the CPU time of the tuning (the wall time of an unloaded
#: 2-core machine: the tuning runs in one process with one BLAS thread).
TARGET_S = 60.0


def _check(name: str, controller: str) -> None:
    ac = load_aircraft(name)
    rep, agreement = rederive(ac, controller)
    assert agreement.agrees, f"{name} {controller}: derived {agreement.derived}, shipped {agreement.shipped}"
    failing = [r["name"] for r in rep.rows() if r["hard"] and not r["pass_after"]]
    assert not failing, f"{name} {controller}: hard requirements failing after the derivation: {failing}"
    assert rep.cpu_seconds <= TARGET_S, f"{name} {controller}: {rep.cpu_seconds:.1f} s of CPU"
    d = load_derivation(ac, controller)
    assert rep.search.evaluations <= d.max_evaluations and rep.robust == d.robust
    assert {p.name for p in rep.parameters} == set(d.parameters)


@pytest.mark.rederive
@pytest.mark.parametrize(("name", "controller"), DESIGNS, ids=[f"{a}-{c}" for a, c in DESIGNS])
def test_every_shipped_design_is_re_derived_by_fwctl_tune(name, controller, request):
    if (name, controller) in NOT_YET:
        request.applymarker(pytest.mark.xfail(strict=True, raises=DerivationError, reason=NOT_YET[name, controller]))
    _check(name, controller)


def test_the_aerosonde_mpc_is_re_derived_by_fwctl_tune():
    _check("aerosonde", "mpc")


def test_the_derivation_table_is_no_design_choice_and_states_the_start(tmp_path):
    ac = load_aircraft("aerosonde")
    assert "derivation" not in ac.design.for_controller("lqr")  # the loader skips it
    d = load_derivation(ac, "lqr")
    assert d.parameters == ("delta_r",) and d.robust == 20 and d.compute_delay and d.max_evaluations > 0
    start = start_aircraft(ac, d).design.for_controller("lqr")
    assert "delta_r" not in start and start["sideslip"] == 0.1  # the tuned one from its default, the others kept
    with pytest.raises(DerivationError, match=r"design\.pid\.derivation\] missing"):
        load_derivation(load_aircraft(_without(tmp_path, "pid")), "pid")
    with pytest.raises(DerivationError, match="aircraft 'aerosonde' was not read from a file"):
        load_derivation(dataclasses.replace(ac, source="<dict>"), "lqr")


def _without(tmp_path: Path, controller: str) -> str:
    """The Aerosonde's file without its ``[design.<controller>.derivation]`` table (every shipped design has one)."""
    text = (ROOT / "fwctl" / "data" / "aerosonde.toml").read_text(encoding="utf-8")
    head, tail = text.split(f"[design.{controller}.derivation]\n", 1)
    path = tmp_path / "aerosonde.toml"
    path.write_text(head + tail[tail.index("\n[") :], encoding="utf-8")
    return str(path)


def _file(tmp_path: Path, derivation: str) -> str:
    text = (ROOT / "fwctl" / "data" / "aerosonde.toml").read_text(encoding="utf-8")
    head, tail = text.split("[design.lqr.derivation]\n", 1)
    tail = tail[tail.index("\n[") :]  # the shipped table dropped
    path = tmp_path / "aerosonde.toml"
    path.write_text(head + "[design.lqr.derivation]\n" + derivation + tail, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize(("table", "error"), [
    ('parameters = ["delta_r"]\nbudget = 3\n', r"derivation\.budget\] unknown key"),
    ("parameters = []\n", r"derivation\.parameters\] must be a non-empty list"),
    ('parameters = ["delta_e"]\n', r"\['delta_e'\] are tuned but \[design\.lqr\] sets no value"),
    ('parameters = ["delta_r"]\nrobust = -1\n', r"derivation\.robust\] must be an integer >= 0"),
    ('parameters = ["delta_r"]\nstart = { sideslip = 0.1 }\n', r"derivation\.start\] must be a table"),
    ('parameters = ["delta_r"]\ncompute_delay = 1\n', r"compute_delay\] must be true or false"),
])  # fmt: skip
def test_a_malformed_derivation_is_an_error_naming_its_key(tmp_path, table, error):
    ac = load_aircraft(_file(tmp_path, table))
    with pytest.raises(DerivationError, match=error):
        load_derivation(ac, "lqr")


def test_rederive_takes_no_flag_of_its_own_run():
    out = subprocess.run([sys.executable, "-m", "fwctl", "tune", "--aircraft", "aerosonde", "--controller", "lqr",
                          "--rederive", "--robust", "3", "--json"], capture_output=True, text=True, cwd=ROOT,
                         timeout=120)  # fmt: skip
    assert out.returncode != 0 and "--rederive runs the aircraft file's derivation; it takes no --robust" in out.stderr
    assert not out.stdout.strip() or "error" in json.loads(out.stdout)


def test_the_readable_table_says_whether_the_shipped_values_agree():
    from fwctl.cli.tune import table_tune

    doc = {"aircraft": "aerosonde", "controller": "mpc", "passed": {"before": 30, "after": 31, "of": 35},
           "evaluations": 4, "seconds": 14.8, "stopped": "converged", "message": "m", "parameters": {},
           "requirements": [], "derivation": {"command": "fwctl tune --aircraft aerosonde", "agrees": False,
                                              "max_relative_difference": 0.02, "rtol": 1e-4}}  # fmt: skip
    assert "the shipped values DO NOT agree (largest relative difference 2.00e-02, tolerance 0.0001)" in table_tune(doc)
