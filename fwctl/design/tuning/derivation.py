"""How a shipped design was derived, and its re-derivation by ``fwctl tune --rederive``.

An aircraft file's ``[design.<controller>.derivation]`` table states the ``fwctl tune`` run whose result is the
design's tuned values in ``[design.<controller>]``:

* ``parameters``: the design settings fields tuned (``PIDDesign`` / ``BrysonWeights``; the table's other fields are
  choices kept as they are);
* ``start``: optional table of their start values [SI units, rad]; a tuned parameter not in it starts at its
  default (``PIDDesign``'s, ``BrysonWeights.for_airspeed``'s), i.e. the design without the file's value;
* ``robust`` (perturbed aircraft, default 0), ``compute_delay`` (default true), ``seed`` (default 0);
* ``max_evaluations``: the search's evaluation budget. There is no time budget, so the result is the same on every
  machine up to floating point;
* ``rtol``: the relative agreement of the derived and the shipped values [-] (default :data:`RTOL`, the search's
  tolerance in log-parameters).

The requirements are the aircraft's (``fwctl/data/requirements.toml`` with the file's ``[requirements]``). The
table is no design choice: the aircraft loader skips it (:class:`fwctl.model.params.DesignChoices`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from fwctl.design.tuning.parameters import TUNABLE
from fwctl.model.errors import DataFileError, read_toml

__all__ = ["RTOL", "Derivation", "DerivationError", "Agreement", "load_derivation", "start_aircraft", "rederive",
           "command_line"]  # fmt: skip

#: Default relative agreement of a re-derived and a shipped value [-]: the search's simplex tolerance, 1e-4 in
#: log-parameters (:func:`fwctl.design.tuning.optimizer.tune`).
RTOL = 1e-4
_KEYS = ("parameters", "start", "robust", "compute_delay", "seed", "max_evaluations", "rtol")


class DerivationError(DataFileError):
    """A design has no derivation, or its ``[design.<controller>.derivation]`` table is malformed."""


@dataclass(frozen=True)
class Derivation:
    """One ``[design.<controller>.derivation]`` table (module docstring).

    Attributes
    ----------
    controller : str
        ``"pid"``, ``"lqr"`` or ``"mpc"``.
    parameters : tuple of str
        The tuned parameters.
    start : dict of str to float
        Explicit start values [SI units, rad] (the others: their defaults).
    robust : int
        Perturbed aircraft the goals hold on.
    compute_delay : bool
        One sample of computation delay in the loop.
    seed : int
        Seed of the search's restarts.
    max_evaluations : int
        Evaluation budget.
    rtol : float
        Relative agreement of the derived and the shipped values [-].
    """

    controller: str
    parameters: tuple[str, ...]
    start: dict[str, float]
    robust: int
    compute_delay: bool
    seed: int
    max_evaluations: int
    rtol: float


@dataclass(frozen=True)
class Agreement:
    """The derived values beside the shipped ones.

    Attributes
    ----------
    shipped, derived : dict of str to float
        Tuned parameter -> the aircraft file's value and the re-derived one [their units].
    rtol : float
        Relative tolerance [-].
    """

    shipped: dict[str, float]
    derived: dict[str, float]
    rtol: float

    @property
    def relative(self) -> dict[str, float]:
        """Parameter -> ``|derived - shipped| / |shipped|`` [-]."""
        return {k: abs(self.derived[k] - v) / abs(v) for k, v in self.shipped.items()}

    @property
    def agrees(self) -> bool:
        """Every tuned parameter within ``rtol``."""
        return all(r <= self.rtol for r in self.relative.values())

    def to_json(self) -> dict[str, Any]:
        """The ``derivation`` entries of ``fwctl tune --rederive --json``."""
        rel = self.relative
        return {"shipped": dict(self.shipped), "derived": dict(self.derived), "relative_difference": rel,
                "max_relative_difference": max(rel.values()), "rtol": self.rtol, "agrees": self.agrees}  # fmt: skip


def _raw_design(ac: Any, source: str) -> dict[str, Any]:
    ship = resources.files("fwctl") / "data" / source
    if source.endswith(".toml") and "/" not in source and "\\" not in source and ship.is_file():
        raw = read_toml(ship, source, DerivationError)
    elif source and Path(source).is_file():
        raw = read_toml(Path(source), source, DerivationError)
    else:
        raise DerivationError(source or "<dict>", "design", f"the aircraft {ac.name!r} was not read from a file")
    design = raw.get("design", {})
    return design if isinstance(design, dict) else {}


def load_derivation(ac: Any, controller: str) -> Derivation:
    """The derivation of ``ac``'s design ``controller`` (its file is read again, as for the requirements).

    Raises
    ------
    DerivationError
        No such table, an unknown key, a value of the wrong type, a tuned parameter the file's
        ``[design.<controller>]`` does not set (there is nothing to agree with).
    """
    if controller not in TUNABLE:
        raise ValueError(f"fwctl tune tunes {', '.join(TUNABLE)}, not {controller!r}")
    src = str(getattr(ac, "source", ""))
    where = f"design.{controller}.derivation"
    table = _raw_design(ac, src).get(controller, {}).get("derivation")
    if not isinstance(table, dict):
        raise DerivationError(src, where, f"missing: the {controller} of {ac.name} states no derivation")
    if extra := sorted(set(table) - set(_KEYS)):
        raise DerivationError(src, f"{where}.{extra[0]}", f"unknown key (valid: {', '.join(_KEYS)})")
    params = table.get("parameters")
    if not (isinstance(params, list) and params and all(isinstance(p, str) for p in params)):
        raise DerivationError(src, f"{where}.parameters", f"must be a non-empty list of names, got {params!r}")
    start = table.get("start", {})
    if not isinstance(start, dict) or any(
        k not in params or isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v > 0)
        for k, v in start.items()
    ):
        raise DerivationError(src, f"{where}.start", "must be a table of positive finite start values of tuned "
                              f"parameters, got {start!r}")  # fmt: skip

    def integer(key: str, default: int, lowest: int) -> int:
        v = table.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < lowest:
            raise DerivationError(src, f"{where}.{key}", f"must be an integer >= {lowest}, got {v!r}")
        return int(v)

    delay = table.get("compute_delay", True)
    if not isinstance(delay, bool):
        raise DerivationError(src, f"{where}.compute_delay", f"must be true or false, got {delay!r}")
    rtol = table.get("rtol", RTOL)
    if isinstance(rtol, bool) or not isinstance(rtol, int | float) or not rtol > 0:
        raise DerivationError(src, f"{where}.rtol", f"must be a positive number, got {rtol!r}")
    shipped = ac.design.for_controller(controller)
    if missing := [p for p in params if not isinstance(shipped.get(p), float)]:
        raise DerivationError(src, f"{where}.parameters", f"{missing} are tuned but [design.{controller}] sets no "
                              "value for them")  # fmt: skip
    return Derivation(controller=controller, parameters=tuple(params), start={k: float(v) for k, v in start.items()},
                      robust=integer("robust", 0, 0), compute_delay=delay, seed=integer("seed", 0, 0),
                      max_evaluations=integer("max_evaluations", 400, 1), rtol=float(rtol))  # fmt: skip


def start_aircraft(ac: Any, d: Derivation) -> Any:
    """``ac`` with the derivation's start design: its ``[design.<controller>]`` without the tuned parameters' values,
    then the explicit start values."""
    table = {k: v for k, v in ac.design.for_controller(d.controller).items() if k not in d.parameters}
    table.update(d.start)
    return dataclasses.replace(ac, design=dataclasses.replace(ac.design, **{d.controller: tuple(table.items())}))


def command_line(ac: Any, d: Derivation) -> str:
    """The plain ``fwctl tune`` flags of the derivation (run on an aircraft file holding the start design)."""
    return (f"fwctl tune --aircraft {ac.name} --controller {d.controller} --parameters {','.join(d.parameters)}"
            + (f" --robust {d.robust}" if d.robust else "") + (" --compute-delay" if d.compute_delay else "")
            + f" --max-evaluations {d.max_evaluations} --seed {d.seed}")  # fmt: skip


def rederive(ac: Any, controller: str, progress: Callable[[str], None] | None = None) -> tuple[Any, Agreement]:
    """Run the derivation of ``ac``'s design ``controller`` (module docstring).

    Returns
    -------
    report : TuneReport
        The tuning (:func:`fwctl.design.tuning.session.tune_design`), started from :func:`start_aircraft`.
    agreement : Agreement
        The derived values beside the shipped ones.

    Raises
    ------
    DerivationError
        See :func:`load_derivation`.
    """
    from fwctl.design.tuning.session import tune_design

    d = load_derivation(ac, controller)
    rep = tune_design(start_aircraft(ac, d), controller, robust=d.robust, compute_delay=d.compute_delay,
                      max_evaluations=d.max_evaluations, max_seconds=math.inf, seed=d.seed, progress=progress,
                      only=d.parameters)  # fmt: skip
    shipped = ac.design.for_controller(controller)
    return rep, Agreement({p: float(shipped[p]) for p in d.parameters}, {p: float(rep.after[p]) for p in
                                                                         d.parameters}, d.rtol)  # fmt: skip
