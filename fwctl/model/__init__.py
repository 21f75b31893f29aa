"""The aircraft model: one nonlinear 6-DOF model that every other package uses.

Aircraft are data files (:func:`~fwctl.model.params.load_aircraft`); the equations of motion are written once
(:mod:`fwctl.model.dynamics`, over NumPy or CasADi symbols) and give trim (:func:`~fwctl.model.trim.trim`),
exact linearization by automatic differentiation (:func:`~fwctl.model.linearize.linearize`), the textbook
transfer functions (:func:`~fwctl.model.transfer.transfer_functions`) and the dynamic modes with their
flying-qualities levels (:func:`~fwctl.model.modes.modes`). The atmosphere (:mod:`fwctl.model.atmosphere`),
wind and Dryden turbulence (:mod:`fwctl.model.wind`), actuators and the state / input / observation indices
(:mod:`fwctl.model.state`) live here too. Nothing in this package imports another fwctl package.

The names below are imported lazily, so that ``import fwctl.model.params`` does not build the CasADi model.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

#: Public name -> the module that defines it (one import path per name: ``fwctl.model.NAME`` is that object).
_HOMES = {
    "Aircraft": "fwctl.model.params",
    "AircraftFileError": "fwctl.model.errors",
    "DataFileError": "fwctl.model.errors",
    "load_aircraft": "fwctl.model.params",
    "Model": "fwctl.model.dynamics",
    "TrimError": "fwctl.model.trim",
    "TrimPoint": "fwctl.model.trim",
    "trim": "fwctl.model.trim",
    "LinearModel": "fwctl.model.linearize",
    "linearize": "fwctl.model.linearize",
    "transfer_functions": "fwctl.model.transfer",
    "tf_coefficients": "fwctl.model.transfer",
    "Mode": "fwctl.model.modes",
    "modes": "fwctl.model.modes",
    "X": "fwctl.model.state",
    "Ctrl": "fwctl.model.state",
    "Obs": "fwctl.model.state",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name in _HOMES:
        return getattr(import_module(_HOMES[name]), name)
    raise AttributeError(f"module 'fwctl.model' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
