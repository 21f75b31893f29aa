"""Named state, input and wind layouts with a units table.

Conventions (docs/conventions.md sections 1-3): NED inertial, FRD body, ZYX (yaw-pitch-roll) Euler angles, all angles in
radians, surfaces in radians, throttle a fraction in [0, 1]. Positive elevator is trailing edge down
(nose-down moment, so ``C_m_delta_e < 0``); positive rudder gives a positive side force and a negative
yawing moment. The aileron's sign is the aircraft file's: for the Aerosonde (Beard & McLain,
``C_l_delta_a > 0``) positive aileron rolls right; seed 001's Cessna tabulates ``C_l_delta_a = -0.178``
(and prints dp/d(delta_a) = -50.19), so its positive aileron rolls left. The data are kept as published;
every controller takes the sign from the model (e.g. the sign of a_phi2), never a hard-coded one.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple


class X(IntEnum):
    """Index of each state in the 12-element state vector."""

    PN = 0  #: north position [m]
    PE = 1  #: east position [m]
    PD = 2  #: down position [m] (altitude h = -pd)
    U = 3  #: body-x velocity [m/s]
    V = 4  #: body-y velocity [m/s]
    W = 5  #: body-z velocity [m/s]
    PHI = 6  #: roll angle [rad]
    THETA = 7  #: pitch angle [rad]
    PSI = 8  #: yaw (heading) angle [rad]
    P = 9  #: body roll rate [rad/s]
    Q = 10  #: body pitch rate [rad/s]
    R = 11  #: body yaw rate [rad/s]


class Ctrl(IntEnum):
    """Index of each input in the 4-element input vector."""

    ELEVATOR = 0  #: delta_e [rad], trailing edge down positive
    AILERON = 1  #: delta_a [rad]; rolling moment of the sign of the aircraft's C_l_delta_a
    RUDDER = 2  #: delta_r [rad], positive gives positive side force, negative yaw moment
    THROTTLE = 3  #: delta_t, fraction in [0, 1]


class Wind(IntEnum):
    """Index of each component of the 6-element wind vector fed to the dynamics."""

    WN = 0  #: steady wind, north [m/s] (NED)
    WE = 1  #: steady wind, east [m/s]
    WD = 2  #: steady wind, down [m/s]
    UG = 3  #: gust along body x [m/s]
    VG = 4  #: gust along body y [m/s]
    WG = 5  #: gust along body z [m/s]


class Obs(IntEnum):
    """Index of each element of the observation vector a controller is stepped with.

    The first 12 entries are the (true or estimated) states in the :class:`X` layout; the last four are
    air data and course, which need the wind to compute from the states and are therefore supplied by
    the harness (from the truth and the wind field, or from the estimator).
    """

    PN = 0
    PE = 1
    PD = 2
    U = 3
    V = 4
    W = 5
    PHI = 6
    THETA = 7
    PSI = 8
    P = 9
    Q = 10
    R = 11
    VA = 12  #: true airspeed [m/s]
    ALPHA = 13  #: angle of attack [rad]
    BETA = 14  #: sideslip [rad]
    CHI = 15  #: course over ground [rad], wrapped to (-pi, pi]


NX = len(X)
NOBS = len(Obs)
NU = len(Ctrl)
NW = len(Wind)

STATE_NAMES: tuple[str, ...] = tuple(m.name.lower() for m in X)
INPUT_NAMES: tuple[str, ...] = ("delta_e", "delta_a", "delta_r", "delta_t")
WIND_NAMES: tuple[str, ...] = tuple(m.name.lower() for m in Wind)
OBS_NAMES: tuple[str, ...] = STATE_NAMES + ("va", "alpha", "beta", "chi")


class Signal(NamedTuple):
    """Description of one named signal: its unit, frame and sign convention."""

    name: str
    unit: str
    frame: str
    description: str


STATE_TABLE: tuple[Signal, ...] = (
    Signal("pn", "m", "NED", "north position"),
    Signal("pe", "m", "NED", "east position"),
    Signal("pd", "m", "NED", "down position; altitude h = -pd"),
    Signal("u", "m/s", "body", "forward velocity"),
    Signal("v", "m/s", "body", "rightward velocity"),
    Signal("w", "m/s", "body", "downward velocity"),
    Signal("phi", "rad", "Euler ZYX", "roll, right wing down positive"),
    Signal("theta", "rad", "Euler ZYX", "pitch, nose up positive"),
    Signal("psi", "rad", "Euler ZYX", "yaw from north, clockwise positive"),
    Signal("p", "rad/s", "body", "roll rate"),
    Signal("q", "rad/s", "body", "pitch rate"),
    Signal("r", "rad/s", "body", "yaw rate"),
)

INPUT_TABLE: tuple[Signal, ...] = (
    Signal("delta_e", "rad", "surface", "elevator, trailing edge down positive"),
    Signal("delta_a", "rad", "surface", "aileron, rolling moment of the sign of C_l_delta_a"),
    Signal("delta_r", "rad", "surface", "rudder, positive gives +side force, -yaw moment"),
    Signal("delta_t", "-", "throttle", "throttle fraction in [0, 1]"),
)

#: Names of the seed 001 outputs (docs/conventions.md section 2.5), in the order of :func:`fwctl.model.outputs`.
OUTPUT_NAMES: tuple[str, ...] = STATE_NAMES + ("alpha", "beta", "gamma", "chi", "va", "rho")
