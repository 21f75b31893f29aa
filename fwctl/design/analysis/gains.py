"""The gains of every design as labelled tables (rows and columns named), for Python and JSON.

* PID: one row per gain, with its loop and unit.
* LQR: per block, the gain ``K`` of ``du = du_ss - K ([dx; xi] - [dx_ss; 0])``: rows the block's inputs,
  columns its states and the integrators ``int_<tracked>`` (of the tracking error ``y - r``).
* MPC: the unconstrained equivalent ``du_0 = Fz z0 + Fr r + Fp du_prev``: ``Fz`` (columns the states and
  integrators), ``Fr`` (columns the tracked references ``r_<tracked>``) and ``Fp`` (columns ``prev_<input>``).
* A user's :class:`~fwctl.design.protocol.LinearizableController`: per block of its ``linear_blocks``, the direct
  feedthrough ``D`` (rows its outputs, columns its inputs), the static part of its law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fwctl.design.analysis.blocks import AffineLaw, mpc_affine_law
from fwctl.design.linear_common import AugmentedModel
from fwctl.design.lqr import LQRController
from fwctl.design.mpc import MPCController
from fwctl.design.pid import PIDController
from fwctl.model.state import INPUT_NAMES, STATE_NAMES

__all__ = ["GainTable", "gain_tables", "PID_GAINS"]

#: PID gains: (field, loop, unit).
PID_GAINS: tuple[tuple[str, str, str], ...] = (
    ("kp_phi", "roll", "-"), ("kd_phi", "roll", "s"), ("ki_phi", "roll", "1/s"),
    ("k_ari", "aileron-rudder interconnect", "-"),
    ("kp_chi", "course", "-"), ("ki_chi", "course", "1/s"),
    ("k_r", "yaw damper", "s"), ("p_wo", "yaw damper washout", "1/s"),
    ("kp_beta", "sideslip", "-"), ("ki_beta", "sideslip", "1/s"),
    ("kp_theta", "pitch", "-"), ("kd_theta", "pitch", "s"),
    ("kp_h", "altitude", "rad/m"), ("ki_h", "altitude", "rad/(m s)"),
    ("kd_h", "altitude vertical-speed damping", "rad s/m"),
    ("kp_V2", "airspeed with pitch", "rad s/m"), ("ki_V2", "airspeed with pitch", "rad/m"),
    ("kp_V", "airspeed with throttle", "s/m"), ("ki_V", "airspeed with throttle", "1/m"),
    ("w_rolloff", "derivative roll-off corner", "rad/s"), ("w_throttle", "throttle low-pass corner", "rad/s"),
)  # fmt: skip


@dataclass(frozen=True)
class GainTable:
    """A labelled gain matrix.

    Attributes
    ----------
    name : str
        What the table is (e.g. ``"lqr lon K"``).
    rows, columns : tuple of str
        Row and column labels.
    values : ndarray, shape (len(rows), len(columns))
        The gains (SI units and radians; the column's unit per the row's unit).
    units : tuple of str
        Unit of each row when the table has one column of gains (PID), else empty.
    """

    name: str
    rows: tuple[str, ...]
    columns: tuple[str, ...]
    values: np.ndarray
    units: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """JSON layout ``{"name", "rows", "columns", "values", "units"}``."""
        return {"name": self.name, "rows": list(self.rows), "columns": list(self.columns),
                "values": np.asarray(self.values, dtype=float).tolist(), "units": list(self.units)}  # fmt: skip

    def __str__(self) -> str:
        w = max(8, *(len(c) for c in self.columns)) + 1
        rw = max(len(r) for r in self.rows) + 1
        lines = [self.name, " " * rw + "".join(f"{c:>{w}s}" for c in self.columns)
                 + ("  unit" if self.units else "")]  # fmt: skip
        for i, r in enumerate(self.rows):
            vals = "".join(f"{v:>{w}.4g}" for v in self.values[i])
            lines.append(f"{r:<{rw}s}{vals}" + (f"  {self.units[i]}" if self.units else ""))
        return "\n".join(lines)


def _state_columns(aug: AugmentedModel) -> tuple[str, ...]:
    return (tuple(STATE_NAMES[i] for i in aug.sub.states) + tuple(aug.internal)
            + tuple(f"int_{t}" for t in aug.sub.tracked))  # fmt: skip


def _lqr_table(aug: AugmentedModel, name: str) -> GainTable:
    return GainTable(name=name, rows=tuple(INPUT_NAMES[i] for i in aug.sub.inputs), columns=_state_columns(aug),
                     values=np.asarray(aug.K))  # fmt: skip


def gain_tables(ctrl: Any, law: AffineLaw | None = None, blocks: tuple[Any, ...] = ()) -> list[GainTable]:
    """Labelled gain tables of a design.

    Parameters
    ----------
    ctrl : PIDController, LQRController or MPCController
        The design.
    law : AffineLaw, optional
        The MPC's unconstrained law, if already computed.
    blocks : tuple of control.StateSpace
        A user's controller's blocks (:func:`~fwctl.design.analysis.loops.user_blocks`): their feedthrough.

    Raises
    ------
    TypeError
        For another controller type.
    """
    if isinstance(ctrl, PIDController):
        g = ctrl.gains
        rows = [(f, loop, unit) for f, loop, unit in PID_GAINS if not (ctrl.gains.design.rudder == "yaw_damper"
                and f in ("kp_beta", "ki_beta")) and not (ctrl.gains.design.rudder == "sideslip"
                and f in ("k_r", "p_wo"))]  # fmt: skip
        rows = [r for r in rows if math.isfinite(float(getattr(g, r[0])))]  # a filter that is off has no corner
        vals = np.array([[float(getattr(g, f))] for f, _, _ in rows])
        return [GainTable(name=f"pid gains ({g.method} design)", rows=tuple(f"{f} ({loop})" for f, loop, _ in rows),
                          columns=("value",), values=vals, units=tuple(u for _, _, u in rows))]  # fmt: skip
    if isinstance(ctrl, LQRController):
        return [_lqr_table(b, f"lqr {b.sub.name} K") for b in ctrl.gains.blocks]
    if isinstance(ctrl, MPCController):
        a = ctrl.aug
        law = law or mpc_affine_law(ctrl.mpc)
        rows = tuple(INPUT_NAMES[i] for i in a.sub.inputs)
        out = [GainTable(f"mpc {a.sub.name} Fz", rows, _state_columns(a), law.Fz),
               GainTable(f"mpc {a.sub.name} Fr", rows, tuple(f"r_{t}" for t in a.sub.tracked), law.Fr),
               GainTable(f"mpc {a.sub.name} Fp", rows, tuple(f"prev_{r}" for r in rows), law.Fp)]  # fmt: skip
        if ctrl.aux is not None:
            out.append(_lqr_table(ctrl.aux, f"lqr {ctrl.aux.sub.name} K (axis the MPC does not fly)"))
        return out
    if blocks:
        return [GainTable(f"{b.name} feedthrough D", tuple(b.output_labels), tuple(b.input_labels),
                          np.asarray(b.D, dtype=float)) for b in blocks]  # fmt: skip
    raise TypeError(f"no gain tables for a {type(ctrl).__name__}")
