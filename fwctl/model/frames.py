"""Rotations between the NED inertial frame and the FRD body frame (ZYX Euler angles), and angle wrapping.

Functions take an ``ops`` namespace (:data:`NUMPY`, :data:`SCALAR` or :data:`CASADI`) so the same expressions
evaluate on arrays, on Python floats and trace with CasADi symbols. Besides the elementary functions, each
namespace has ``if_else(cond, a, b)``, ``logic_and``, ``logic_or`` and ``remainder`` (IEEE remainder, as
:func:`math.remainder`), so that a law with branches (the PID cascade of :mod:`fwctl.design.pid_law`) is written
once as selections that CasADi can trace and compile.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

_np_remainder = np.frompyfunc(math.remainder, 2, 1)


def _numpy_remainder(a: Any, b: Any) -> Any:
    """IEEE remainder of arrays, element by element (:func:`math.remainder`; ``np.remainder`` is the floored mod)."""
    return np.asarray(_np_remainder(a, b), dtype=float)


NUMPY = SimpleNamespace(
    name="numpy",
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    sqrt=np.sqrt,
    atan2=np.arctan2,
    asin=np.arcsin,
    exp=np.exp,
    sign=np.sign,
    log=np.log,
    fmin=np.minimum,
    fmax=np.maximum,
    stack=lambda v: np.array([float(e) for e in v]),
    if_else=np.where,
    logic_and=np.logical_and,
    logic_or=np.logical_or,
    remainder=_numpy_remainder,
)
#: Python floats through the :mod:`math` module: the scalar laws evaluated per sample (several times cheaper
#: than NumPy's functions on scalars, and the same C library functions as CasADi's compiled code calls).
SCALAR = SimpleNamespace(
    name="scalar",
    sin=math.sin,
    cos=math.cos,
    tan=math.tan,
    sqrt=math.sqrt,
    atan2=math.atan2,
    asin=math.asin,
    exp=math.exp,
    log=math.log,
    stack=lambda v: np.array([float(e) for e in v]),
    if_else=lambda c, a, b: a if c else b,
    logic_and=lambda a, b: bool(a and b),
    logic_or=lambda a, b: bool(a or b),
    remainder=math.remainder,
)
CASADI = SimpleNamespace(
    name="casadi",
    sin=ca.sin,
    cos=ca.cos,
    tan=ca.tan,
    sqrt=ca.sqrt,
    atan2=ca.atan2,
    asin=ca.asin,
    exp=ca.exp,
    sign=ca.sign,
    log=ca.log,
    fmin=ca.fmin,
    fmax=ca.fmax,
    stack=lambda v: ca.vertcat(*v),
    if_else=ca.if_else,
    logic_and=ca.logic_and,
    logic_or=ca.logic_or,
    remainder=ca.remainder,
)


def rotation_body_to_ned(phi: Any, theta: Any, psi: Any, ops: SimpleNamespace = NUMPY) -> list[list[Any]]:
    """Rotation matrix R such that v_ned = R v_body, for ZYX Euler angles [rad].

    Returns a nested list (3x3) so it works for floats and CasADi symbols alike.
    """
    cos, sin = ops.cos, ops.sin
    cf, sf = cos(phi), sin(phi)
    ct, st = cos(theta), sin(theta)
    cp, sp = cos(psi), sin(psi)
    return [
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ]


def mat_vec(R: list[list[Any]], v: tuple[Any, Any, Any]) -> tuple[Any, Any, Any]:
    """R @ v for a nested-list 3x3 matrix (each row summed left to right)."""
    (a, b, c), (d, e, f), (g, h, i) = R
    x, y, z = v
    return a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z


def mat_t_vec(R: list[list[Any]], v: tuple[Any, Any, Any]) -> tuple[Any, Any, Any]:
    """R^T @ v for a nested-list 3x3 matrix (each column summed top to bottom)."""
    (a, b, c), (d, e, f), (g, h, i) = R
    x, y, z = v
    return a * x + d * y + g * z, b * x + e * y + h * z, c * x + f * y + i * z


_TWO_PI = 2.0 * math.pi


def wrap_pi(angle: Any) -> Any:
    """Wrap an angle [rad] (scalar or array) to the interval (-pi, pi]."""
    if isinstance(angle, float):  # scalar fast path (Python's float % is numpy's float mod: the same bits)
        return angle if -math.pi < angle <= math.pi else math.pi - (math.pi - angle) % _TWO_PI
    a = np.asarray(angle, dtype=float)
    inside = (a > -np.pi) & (a <= np.pi)
    w = np.where(inside, a, np.pi - np.mod(np.pi - a, 2.0 * np.pi))  # exact identity inside the interval
    return float(w) if w.ndim == 0 else w


def euler_to_quaternion(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of ZYX Euler angles [rad]."""
    cf, sf = np.cos(phi / 2), np.sin(phi / 2)
    ct, st = np.cos(theta / 2), np.sin(theta / 2)
    cp, sp = np.cos(psi / 2), np.sin(psi / 2)
    return np.array(
        [
            cf * ct * cp + sf * st * sp,
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
        ]
    )


def quaternion_to_euler(q: np.ndarray) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) [rad] of a unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    phi = np.arctan2(2 * (w * x + y * z), w * w - x * x - y * y + z * z)
    theta = np.arcsin(np.clip(2 * (w * y - x * z), -1.0, 1.0))
    psi = np.arctan2(2 * (w * z + x * y), w * w + x * x - y * y - z * z)
    return float(phi), float(theta), float(psi)
