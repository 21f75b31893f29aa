"""Shared session-scoped fixtures: the shipped aircraft, their models and reference trims.

Every test that flies a shipped aircraft takes it from :func:`shipped_aircraft` (or the fixtures built on it): one
:class:`~fwctl.model.params.Aircraft` object per aircraft and process, so :func:`fwctl.sim.harness.model_for`
(keyed by the object) builds and JIT-compiles the plant of each aircraft once per test process instead of once
per test or module (about 0.5 s of C compiler each). The aircraft is a frozen dataclass: sharing it shares no
state between tests. The loader itself is tested on fresh loads (tests/test_params.py, tests/test_hostile_inputs.py).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import tomllib
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest  # noqa: E402

from fwctl.model.dynamics import Model  # noqa: E402
from fwctl.model.params import Aircraft, load_aircraft  # noqa: E402
from fwctl.model.trim import TrimPoint, trim  # noqa: E402
from fwctl.sim.harness import model_for  # noqa: E402

REFERENCE = Path(__file__).parent / "reference"


@functools.cache
def shipped_aircraft(name: str) -> Aircraft:
    """The shipped aircraft ``name`` (``"aerosonde"``, ``"cessna172"``, ``"x8"``), loaded once per process."""
    return load_aircraft(name)


def load_reference(name: str) -> dict:
    """Parse a TOML reference table from tests/reference."""
    return tomllib.loads((REFERENCE / name).read_text())


def seed_table_variant(ac: Aircraft) -> Aircraft:
    """The Cessna with C_D_alpha and C_D_delta_e negated: the variant seed 001's printed A and B were made with.

    docs/seed-notes.md section 6.2: the printed model was made with C_D = C_D0 - C_D_alpha alpha - C_D_delta_e delta_e.
    """
    a = ac.aero
    return dataclasses.replace(ac, aero=dataclasses.replace(a, CD_alpha=-a.CD_alpha, CD_delta_e=-a.CD_delta_e))


def trim_ref(sim):
    """The reference that holds a linear simulator at its current outputs (altitude, course, Va, sideslip)."""
    import numpy as np

    from fwctl.design.protocol import NREF, Ref
    from fwctl.model.state import Obs

    y = sim.observe()
    ref = np.zeros(NREF)
    ref[Ref.ALTITUDE], ref[Ref.COURSE] = -y[Obs.PD], y[Obs.CHI]
    ref[Ref.AIRSPEED], ref[Ref.SIDESLIP] = y[Obs.VA], y[Obs.BETA]
    return ref


@pytest.fixture(scope="session")
def aerosonde() -> Aircraft:
    return shipped_aircraft("aerosonde")


@pytest.fixture(scope="session")
def cessna() -> Aircraft:
    return shipped_aircraft("cessna172")


@pytest.fixture(scope="session")
def cessna_seed() -> Aircraft:
    return seed_table_variant(shipped_aircraft("cessna172"))


@pytest.fixture(scope="session")
def aerosonde_model(aerosonde: Aircraft) -> Model:
    return model_for(aerosonde)


@pytest.fixture(scope="session")
def aerosonde_rate_limited(aerosonde: Aircraft) -> Aircraft:
    """The Aerosonde without its [actuators] servos: the plant's rate-limited default actuators (lag, actuate())."""
    return dataclasses.replace(aerosonde, actuators=None)


@pytest.fixture(scope="session")
def aerosonde_rate_limited_model(aerosonde_rate_limited: Aircraft) -> Model:
    return model_for(aerosonde_rate_limited)


@pytest.fixture(scope="session")
def cessna_model(cessna: Aircraft) -> Model:
    return model_for(cessna)


@pytest.fixture(scope="session")
def trim_25ms(aerosonde_model: Model) -> TrimPoint:
    return trim(aerosonde_model, 25.0, altitude=100.0)


@pytest.fixture(scope="session")
def trim_cessna(cessna_model: Model) -> TrimPoint:
    return trim(cessna_model, 62.3866, altitude=1524.0)


@pytest.fixture(scope="session")
def x8() -> Aircraft:
    return shipped_aircraft("x8")


@pytest.fixture(scope="session")
def gym_pid_episode(x8):
    """Scenario 0 of the shipped fixed-wing-gym test set flown by the benchmark PID, and its commands."""
    from fwctl.gym.pid import GymPID
    from fwctl.gym.protocol import observe, run_episode
    from fwctl.gym.testset import load_test_set

    ac = x8
    sc = load_test_set()[0]
    ep = run_episode(ac, sc, GymPID())
    pid = GymPID()
    pid.reset()
    cmds = [pid.step(0.0, observe(ac, ep.x[k]), ep.targets[k]) for k in range(ep.steps)]
    return ep, cmds


@pytest.fixture
def isolated_table_cache(tmp_path, monkeypatch):
    """The PID gain-table disk cache in ``tmp_path`` (returned: its folder) and this process's caches of tables and
    point designs emptied (tests/test_climb_feedforward.py, tests/test_scheduled_workers.py)."""
    from fwctl.design import schedule_pid, table_cache

    monkeypatch.setattr(table_cache, "table_dir", lambda: tmp_path / "pid_tables")
    monkeypatch.setattr(schedule_pid, "_TABLES", {})
    monkeypatch.setattr(schedule_pid, "_POINTS", {})
    return tmp_path / "pid_tables"
