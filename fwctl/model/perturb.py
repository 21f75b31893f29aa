"""Monte-Carlo perturbations of an aircraft: one draw of factors and shifts, and the aircraft it makes.

:func:`perturbation` returns a ``perturb(rng) -> dict`` that draws one run's perturbation;
:func:`perturbed_aircraft` applies such a draw to an :class:`~fwctl.model.params.Aircraft` (and validates the
result). Campaigns (:mod:`fwctl.studies.montecarlo`) and the robustness study (:mod:`fwctl.studies.robustness`)
draw them with :func:`fwctl.studies.campaign_run.draw_specs`.

What is perturbed (:data:`PERTURBED_GROUPS`, each on by default; ``fwctl montecarlo --perturb``), with the
relative spread ``s`` (default 0.10):

* ``aero``: every aerodynamic derivative, times a uniform factor in [1 - s, 1 + s];
* ``mass``: the mass, times such a factor (payload at the CG: the inertia is the next group's);
* ``inertia``: the mass *distribution*: the second moments ``Sx = int x^2 dm``, ``Sy``, ``Sz`` each times such a
  factor (``Jx = Sy + Sz``, ``Jy = Sx + Sz``, ``Jz = Sx + Sy``; ``Jxz = int x z dm`` times
  ``sqrt(fx fz)``), i.e. the body stretched along each axis, so a rigid body stays one (the triangle
  inequality holds for any draw, which independent factors on Jx, Jy, Jz would break);
* ``cg``: the CG along the chord, ``cg_mac`` plus a uniform shift in [-s/2, +s/2] of the MAC (+-5 % MAC at
  the default spread), which moves the aerodynamic reference point and so the static margin (seed 001
  eqs 116-118, docs/conventions.md section 5.6).

The draws are made in that order, after the gust seed, so the aero and mass factors of a run equal those of
campaigns made before the inertia and CG groups existed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from fwctl.model.params import Aircraft, MassProperties, validate

__all__ = [
    "CG_KEY",
    "INERTIA_KEYS",
    "PERTURBED_GROUPS",
    "Perturb",
    "aero_fields",
    "check_groups",
    "perturbation",
    "perturbed_aircraft",
    "perturbed_inertia",
    "perturbed_names",
]


def aero_fields(ac: Aircraft) -> tuple[str, ...]:
    """Aerodynamic fields perturbed: every numeric derivative (the stall-blend shape, alpha_max and the string
    options such as ``Cm_q_length`` are left alone)."""
    return tuple(f.name for f in dataclasses.fields(ac.aero) if f.name not in ("stall_M", "stall_alpha0", "alpha_max")
                 and isinstance(getattr(ac.aero, f.name), float))  # fmt: skip


#: What a draw can perturb, in the order of the draws (module docstring).
PERTURBED_GROUPS: tuple[str, ...] = ("aero", "mass", "inertia", "cg")
#: Draw keys of the inertia group: factors of the second moments Sx, Sy, Sz of the mass distribution [-].
INERTIA_KEYS: tuple[str, ...] = ("inertia_Sx", "inertia_Sy", "inertia_Sz")
#: Draw key of the CG group: the shift of ``cg_mac`` [fraction of the MAC].
CG_KEY = "cg_mac_shift"


def check_groups(groups: Sequence[str]) -> tuple[str, ...]:
    """``groups`` in the order of :data:`PERTURBED_GROUPS` (duplicates dropped).

    Raises
    ------
    ValueError
        Naming an unknown group.
    """
    bad = [g for g in groups if g not in PERTURBED_GROUPS]
    if bad:
        raise ValueError(f"unknown perturbation group(s) {bad}; valid: {', '.join(PERTURBED_GROUPS)}")
    return tuple(g for g in PERTURBED_GROUPS if g in groups)


def perturbed_names(fields: Sequence[str], groups: Sequence[str] = PERTURBED_GROUPS) -> list[str]:
    """The keys a draw of :func:`perturbation` holds: aero fields, ``mass``, :data:`INERTIA_KEYS`, ``cg_mac_shift``."""
    g = check_groups(groups)
    return ((list(fields) if "aero" in g else []) + (["mass"] if "mass" in g else [])
            + (list(INERTIA_KEYS) if "inertia" in g else []) + ([CG_KEY] if "cg" in g else []))  # fmt: skip


#: A draw of one run's perturbation: ``perturb(rng) -> {key: factor or shift}``.
Perturb = Callable[[np.random.Generator], dict[str, float]]


def perturbation(spread: float = 0.10, fields: Sequence[str] = (), groups: Sequence[str] = PERTURBED_GROUPS) -> Perturb:
    """A ``perturb(rng) -> dict`` drawing one run's perturbation (module docstring).

    Parameters
    ----------
    spread : float
        Relative half-width ``s`` [-] of the factors (in [0, 1)); the CG shift's half-width is ``s / 2`` of the MAC.
    fields : sequence of str
        The aerodynamic fields to perturb (:func:`aero_fields`).
    groups : sequence of str
        Among :data:`PERTURBED_GROUPS`.

    Raises
    ------
    ValueError
        An unknown group or a spread outside [0, 1).
    """
    if not (isinstance(spread, int | float) and 0.0 <= spread < 1.0):
        raise ValueError(f"spread must be within [0, 1), got {spread!r}")
    names = perturbed_names(fields, groups)

    def perturb(rng: np.random.Generator) -> dict[str, float]:
        return {n: float(rng.uniform(-spread / 2, spread / 2) if n == CG_KEY else rng.uniform(1 - spread, 1 + spread))
                for n in names}  # fmt: skip

    return perturb


def perturbed_inertia(mass: MassProperties, fx: float, fy: float, fz: float) -> MassProperties:
    """The inertia of the mass distribution stretched so that its second moments ``Sx, Sy, Sz`` scale by the factors.

    ``Sx = (Jy + Jz - Jx) / 2`` etc. are the second moments of the mass about the body axes' planes; the new
    inertia is ``Jx = fy Sy + fz Sz``, ``Jy = fx Sx + fz Sz``, ``Jz = fx Sx + fy Sy`` and ``Jxz`` times
    ``sqrt(fx fz)`` (coordinates x, z stretched by ``sqrt(fx)``, ``sqrt(fz)``). The mass is unchanged.
    """
    Sx = 0.5 * (mass.Jy + mass.Jz - mass.Jx)
    Sy = 0.5 * (mass.Jx + mass.Jz - mass.Jy)
    Sz = 0.5 * (mass.Jx + mass.Jy - mass.Jz)
    return dataclasses.replace(mass, Jx=fy * Sy + fz * Sz, Jy=fx * Sx + fz * Sz, Jz=fx * Sx + fy * Sy,
                               Jxz=mass.Jxz * math.sqrt(fx * fz))  # fmt: skip


def perturbed_aircraft(ac: Aircraft, factors: dict[str, float]) -> Aircraft:
    """The aircraft with one draw of :func:`perturbation` applied (keys absent are left nominal).

    Raises
    ------
    AircraftFileError
        If the perturbed aircraft is not physically meaningful (e.g. a CG shifted off the chord), naming the field.
    """
    aero_keys = {k: v for k, v in factors.items() if k != "mass" and k != CG_KEY and k not in INERTIA_KEYS}
    aero = dataclasses.replace(ac.aero, **{k: getattr(ac.aero, k) * v for k, v in aero_keys.items()})
    mass = dataclasses.replace(ac.mass, m=ac.mass.m * factors.get("mass", 1.0))
    if any(k in factors for k in INERTIA_KEYS):
        mass = perturbed_inertia(mass, *(factors.get(k, 1.0) for k in INERTIA_KEYS))
    geo = ac.geometry
    if CG_KEY in factors:
        geo = dataclasses.replace(geo, cg_mac=geo.cg_mac + factors[CG_KEY])
    out = dataclasses.replace(ac, aero=aero, mass=mass, geometry=geo)
    validate(out)
    return out
