"""The tunable parameters of a built-in design, found in its design settings dataclass, and the design re-made
from them.

* PID: the fields of :class:`~fwctl.design.pid_design.PIDDesign` (the successive-loop-closure choices: damping
  ratios, bandwidth separations, error-to-saturation angles, ...);
* LQR and MPC: the fields of :class:`~fwctl.design.linear_settings.BrysonWeights` (maximum acceptable deviations
  of the states, tracking errors, integrals, inputs and, for the MPC, input rates), both axes together.

Every positive finite ``float`` field is a candidate, so a field added to these dataclasses is tuned without a
change here; those the small-signal loop does not depend on (a slew limit, the LQR's rate weights) are found
inactive by :mod:`fwctl.design.tuning.optimizer` and left as they are. Bounds: a factor :data:`SPAN` either
way, narrowed to what the dataclass's own validation accepts (found by bisection on log-values). Units: the
analysis package's tables (:data:`fwctl.design.analysis.sensitivity.PID_PARAMETERS`,
:data:`~fwctl.design.analysis.sensitivity.BRYSON_UNITS`), else the first ``[unit]`` of the field's description in
the class docstring when it names one unit, else ``"?"``.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from dataclasses import dataclass
from typing import Any

from fwctl.design.analysis.sensitivity import BRYSON_UNITS, PID_PARAMETERS, redesign
from fwctl.design.linear_settings import BrysonWeights
from fwctl.design.lqr import LQRController
from fwctl.design.mpc import MPCController
from fwctl.design.pid import PIDController
from fwctl.design.pid_design import PIDDesign

__all__ = ["SPAN", "TUNABLE", "Parameter", "settings_of", "tunable_parameters", "build", "docstring_units"]

#: Controllers ``fwctl tune`` tunes.
TUNABLE = ("pid", "lqr", "mpc")
#: Search range of each parameter: [value / SPAN, value SPAN] [-].
SPAN = 5.0


@dataclass(frozen=True)
class Parameter:
    """One tunable parameter.

    Attributes
    ----------
    name : str
        Field of the settings dataclass.
    value : float
        Value in the starting design [unit].
    unit : str
        Its unit.
    lower, upper : float
        Search bounds [unit], ``0 < lower <= value <= upper``.
    """

    name: str
    value: float
    unit: str
    lower: float
    upper: float


def settings_of(ctrl: Any, ac: Any, tp: Any) -> Any:
    """The settings dataclass instance a design was made with (``PIDDesign`` or ``BrysonWeights``).

    Parameters
    ----------
    ctrl : PIDController, LQRController or MPCController
        The design.
    ac : Aircraft
        Its aircraft (the LQR's weights carry the file's ``[design.lqr]``).
    tp : TrimPoint
        The design trim.

    Raises
    ------
    TypeError
        For another controller.
    """
    if isinstance(ctrl, PIDController):
        return ctrl.gains.design
    if isinstance(ctrl, MPCController):
        return ctrl.settings.weights
    if isinstance(ctrl, LQRController):
        from fwctl.design.registry import linear_weights

        return linear_weights(ac, "lqr", float(tp.Va))
    raise TypeError(f"fwctl tune tunes fwctl's PID, LQR and MPC, not a {type(ctrl).__name__}")


def docstring_units(cls: type) -> dict[str, str]:
    """Field -> unit from a numpydoc ``Attributes`` section: the first ``[...]`` of a field's description when the
    entry names one field or the bracket one unit."""
    doc = inspect.cleandoc(cls.__doc__ or "")
    out: dict[str, str] = {}
    for m in re.finditer(r"^([\w, ]+) : [^\n]+\n((?:[ ]{2,}[^\n]*\n?)+)", doc, flags=re.M):
        names = [n.strip() for n in m.group(1).split(",") if n.strip()]
        b = re.search(r"\[([^\]]+)\]", m.group(2))
        if not b:
            continue
        units = [u.strip() for u in b.group(1).split(",")]
        if len(units) == 1:
            out.update({n: units[0] for n in names})
        elif len(units) == len(names):
            out.update(dict(zip(names, units, strict=True)))
    return out


def _valid(settings: Any, name: str, value: float) -> bool:
    try:
        dataclasses.replace(settings, **{name: value})
    except (ValueError, TypeError):
        return False
    return True


def _edge(settings: Any, name: str, inside: float, outside: float) -> float:
    """The valid value closest to ``outside`` on the log-segment from ``inside`` (valid) to ``outside``."""
    if _valid(settings, name, outside):
        return outside
    a, b = math.log(inside), math.log(outside)
    for _ in range(30):
        mid = 0.5 * (a + b)
        a, b = (mid, b) if _valid(settings, name, math.exp(mid)) else (a, mid)
    return math.exp(a)


def tunable_parameters(settings: Any, span: float = SPAN) -> tuple[Parameter, ...]:
    """The candidate parameters of a settings dataclass instance (module docstring).

    Parameters
    ----------
    settings : dataclass instance
        ``PIDDesign`` or ``BrysonWeights`` (any frozen dataclass works).
    span : float
        Search range factor [-] (> 1).
    """
    if not span > 1.0:
        raise ValueError(f"span must be > 1, got {span!r}")
    cls = type(settings)
    known = PID_PARAMETERS if isinstance(settings, PIDDesign) else BRYSON_UNITS if isinstance(
        settings, BrysonWeights) else {}  # fmt: skip
    doc = docstring_units(cls)
    out = []
    for f in dataclasses.fields(settings):
        v = getattr(settings, f.name)
        if f.type not in ("float", float) or isinstance(v, bool) or not isinstance(v, float):
            continue
        if not (math.isfinite(v) and v > 0.0):
            continue
        lo, hi = _edge(settings, f.name, v, v / span), _edge(settings, f.name, v, v * span)
        out.append(Parameter(f.name, float(v), known.get(f.name, doc.get(f.name, "?")), lo, hi))
    return tuple(out)


def build(ctrl: Any, ac: Any, tp: Any, design_lin: Any, values: dict[str, float]) -> Any:
    """The design re-made with some parameters set (the others as in ``ctrl``).

    Parameters
    ----------
    ctrl : PIDController, LQRController or MPCController
        The starting design.
    ac : Aircraft
        Aircraft.
    tp : TrimPoint
        Design trim.
    design_lin : LinearModel
        The linearization the LQR / MPC is designed on.
    values : dict of str to float
        Parameter -> value [its unit].

    Raises
    ------
    ValueError
        A value the design rejects (its settings' validation, or a loop the design cannot close).
    """
    return redesign(ctrl, ac, tp, design_lin, dict(values))
