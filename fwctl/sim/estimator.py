"""The estimator of a closed-loop run: an EKF and its sensor suite set up for one scenario."""

from __future__ import annotations

import dataclasses

import numpy as np

from fwctl.estimation import EKF, EKFSettings, SensorParams, SensorSuite
from fwctl.model.dynamics import Model
from fwctl.model.params import Aircraft
from fwctl.sim.scenario import Scenario

__all__ = ["make_estimator"]


def make_estimator(ac: Aircraft, scenario: Scenario, *, model: Model | None = None) -> tuple[EKF, SensorSuite]:
    """EKF and sensor suite for a scenario: sensors at the plant rate, seeded from the scenario's seed, the
    filter's gust model matched to the scenario's turbulence, the aircraft's ``[sensors]`` parameters.

    Parameters
    ----------
    ac : Aircraft
        The aircraft the filter *believes* in (the nominal one in a Monte-Carlo campaign).
    scenario : Scenario
        The run (plant step, seed, turbulence).
    model : Model, optional
        A compiled model of ``ac`` to reuse.

    Returns
    -------
    (EKF, SensorSuite)
    """
    params = dataclasses.replace(ac.sensors or SensorParams(), imu_rate=1.0 / scenario.dt)
    settings = EKFSettings.for_turbulence(scenario.wind.turbulence)
    ekf = EKF(model if model is not None else ac, sensors=params, settings=settings)
    rng = np.random.default_rng(np.random.SeedSequence([scenario.seed, 7]))
    return ekf, SensorSuite(ac, params, rng)
