"""State estimation: sensor models (Beard & McLain ch. 7) and a full-state EKF on the 6-DOF model."""

from __future__ import annotations

from fwctl.estimation.ekf import EKF, EKFSettings
from fwctl.estimation.ekf_reference import FilterpyEKF
from fwctl.estimation.protocol import Estimator, Truth
from fwctl.estimation.sensors import GpsSample, Measurement, SensorParams, SensorSuite
from fwctl.estimation.truth import TruthEstimator, obs_vector

__all__ = [
    "EKF",
    "EKFSettings",
    "Estimator",
    "FilterpyEKF",
    "GpsSample",
    "Measurement",
    "SensorParams",
    "SensorSuite",
    "Truth",
    "TruthEstimator",
    "obs_vector",
]
