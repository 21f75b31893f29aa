"""Lateral guidance and path management (issue 25), at the level of the design package: imports only model.

* :mod:`fwctl.guidance.paths`: line and arc segments, half-planes, the aircraft's position relative to a path;
* :mod:`fwctl.guidance.laws`: the vector field (Beard & McLain), L1 (Park, Deyst & How) and NPFG (Stastny &
  Siegwart) behind one interface, each giving a course command for the inner loops;
* :mod:`fwctl.guidance.manager`: waypoint paths with lines, fillets or Dubins paths, orbits, half-plane
  switching and the minimum turn radius.
"""

from fwctl.guidance.laws import (
    GUIDANCE_LAWS,
    L1,
    NPFG,
    GuidanceCommand,
    L1Settings,
    LateralGuidance,
    NPFGSettings,
    VectorField,
    VectorFieldSettings,
    bank_feedforward,
    bearing_feasibility,
    make_guidance,
)
from fwctl.guidance.manager import PATH_KINDS, Leg, Orbit, PathManager, Waypoint, build_path, dubins, min_turn_radius
from fwctl.guidance.paths import Arc, HalfPlane, Line, PathPoint

__all__ = ["Arc", "GUIDANCE_LAWS", "GuidanceCommand", "HalfPlane", "L1", "L1Settings", "LateralGuidance", "Leg",
           "Line", "NPFG", "NPFGSettings", "Orbit", "PATH_KINDS", "PathManager", "PathPoint", "VectorField",
           "VectorFieldSettings", "Waypoint", "bank_feedforward", "bearing_feasibility", "build_path", "dubins",
           "make_guidance", "min_turn_radius"]  # fmt: skip
