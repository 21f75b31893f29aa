"""Aircraft parameter sets: frozen dataclasses loaded from TOML files.

Every field is in SI units with angles in radians unless its name says otherwise. An aircraft file has
the sections ``[aircraft]``, ``[mass]``, ``[geometry]``, ``[atmosphere]``, ``[aero]``, ``[propulsion]``,
``[limits]`` and optionally ``[cruise]`` (the start condition of the standard scenarios and the default
altitude of a trim: ``Va`` [m/s] and ``altitude`` [m]), ``[vertical_tail]``, ``[actuators]`` (elevons,
second-order surface actuators, no rudder), ``[sensors]`` and ``[design.<controller>]`` (design choices of a
built-in controller for this aircraft, see :class:`DesignChoices`). Unknown keys, missing keys
and non-physical values raise :class:`AircraftFileError`, which names the file and the offending field.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.model.actuator_spec import ActuatorSpec, validate_actuators
from fwctl.model.atmosphere import STANDARD_ATMOSPHERE
from fwctl.model.errors import AircraftFileError, read_toml
from fwctl.model.sensor_params import SensorParams
from fwctl.model.tail import TAIL_FILLED, VerticalTail, tail_derivatives

AERO_MODELS = ("beard_mclain", "derivative", "pyfly")
PROPULSION_TYPES = ("motor_prop", "kmotor", "kmotor_vd", "thrust_linear", "thrust_nonlinear")
INERTIA_CHECKS = ("rigid_body", "positive_definite")
CM_Q_LENGTHS = ("chord", "span")
FORCE_AXES = ("stability", "pyfly")
ATMOSPHERE_MODELS = ("constant", "isa")
FQ_CLASSES = ("I", "II", "III", "IV")
FQ_CATEGORIES = ("A", "B", "C")
#: Wing loading m g / S [N/m^2] of a flyable fixed-wing aircraft (a data-entry guard, far outside real designs:
#: hang gliders ~60, the Aerosonde ~200, the Cessna 172 ~630, airliners ~7000).
WING_LOADING = (5.0, 20000.0)
#: Aspect ratio b^2 / S of a fixed wing (the X8 flying wing ~4.3, sailplanes ~30), likewise a guard.
ASPECT_RATIO = (0.5, 60.0)
#: Altitude range [m] of every atmosphere model (the ISA's; a constant-density atmosphere is not meaningful
#: outside it either).
ALTITUDE_RANGE = (STANDARD_ATMOSPHERE.h_min, STANDARD_ATMOSPHERE.h_max)


@dataclass(frozen=True, slots=True)
class MassProperties:
    """Mass and inertia.

    Attributes
    ----------
    m : float
        Mass [kg].
    Jx, Jy, Jz : float
        Principal-ish moments of inertia about body x, y, z [kg m^2].
    Jxz : float
        Product of inertia [kg m^2] (inertia matrix [[Jx, 0, -Jxz], [0, Jy, 0], [-Jxz, 0, Jz]]).
    g : float
        Gravitational acceleration [m/s^2].
    inertia_check : str
        ``"rigid_body"`` (default): the inertia matrix must be positive definite and satisfy the triangle
        inequality of a rigid body. ``"positive_definite"`` only asks for positive definiteness: the
        Skywalker X8's published inertia (Jx = 1.229, Jy = 0.1702, Jz = 0.8808, Jxz = 0.9343 kg m^2) has
        principal moments 0.104, 0.170, 2.005 kg m^2, which no rigid body has; it is kept as published
        because the benchmark it comes from flies it.
    """

    m: float
    Jx: float
    Jy: float
    Jz: float
    Jxz: float
    g: float
    inertia_check: str = "rigid_body"

    @property
    def inertia(self) -> np.ndarray:
        """Inertia matrix, shape (3, 3) [kg m^2]."""
        return np.array([[self.Jx, 0.0, -self.Jxz], [0.0, self.Jy, 0.0], [-self.Jxz, 0.0, self.Jz]])

    @property
    def gammas(self) -> tuple[float, ...]:
        """Beard & McLain inertia combinations (Gamma, Gamma_1, ..., Gamma_8), docs/conventions.md section 4.3."""
        Jx, Jy, Jz, Jxz = self.Jx, self.Jy, self.Jz, self.Jxz
        G = Jx * Jz - Jxz**2
        return (
            G,
            Jxz * (Jx - Jy + Jz) / G,
            (Jz * (Jz - Jy) + Jxz**2) / G,
            Jz / G,
            Jxz / G,
            (Jz - Jx) / Jy,
            Jxz / Jy,
            ((Jx - Jy) * Jx + Jxz**2) / G,
            Jx / G,
        )


@dataclass(frozen=True, slots=True)
class Geometry:
    """Reference geometry.

    Attributes
    ----------
    S : float
        Wing area [m^2].
    b : float
        Span [m].
    c : float
        Mean aerodynamic chord [m].
    e : float
        Oswald efficiency factor [-] (quadratic drag polar).
    cg_mac : float
        CG position along the chord as a fraction of the MAC [-]; 0.25 means no offset moment.
    y_cg, z_cg : float
        CG offsets from the aerodynamic reference point [m] (docs/conventions.md section 5.6).
    """

    S: float
    b: float
    c: float
    e: float
    cg_mac: float
    y_cg: float
    z_cg: float

    @property
    def AR(self) -> float:
        """Aspect ratio b^2 / S [-]."""
        return self.b**2 / self.S


@dataclass(frozen=True, slots=True)
class AtmosphereSpec:
    """Which atmosphere the aircraft flies in: ``"isa"`` or ``"constant"`` density ``rho`` [kg/m^3]."""

    model: str
    rho: float = 1.225


@dataclass(frozen=True, slots=True)
class Aero:
    """Aerodynamic coefficients (non-dimensional; rate derivatives per non-dimensional rate).

    Lift/drag/pitch: ``CL0, CL_alpha [1/rad], CL_q, CL_delta_e [1/rad], CL_alphadot``; ``CD0, CD_alpha``
    (linear drag law), ``CD_p`` (parasitic drag of the quadratic polar), ``CD_q, CD_delta_e``;
    ``Cm0, Cm_alpha, Cm_q, Cm_delta_e, Cm_alphadot``. Lateral: ``CY*, Cl*, Cn*`` for beta, p, r, delta_a,
    delta_r. Stall blending: ``stall_M`` [1/rad] and ``stall_alpha0`` [rad]. ``alpha_max`` [rad] is the
    largest angle of attack a trim may use.

    Optional terms (their defaults leave the standard forms unchanged): ``CD_beta1`` [1/rad] and
    ``CD_beta2`` [1/rad^2] add ``CD_beta1 beta + CD_beta2 beta^2`` to the drag coefficient,
    ``CD_delta_e2`` [1/rad^2] adds ``CD_delta_e2 delta_e^2`` (PyFly's elevator drag), ``Cm_fp`` is the
    flat-plate pitching moment blended in at stall (``aero_model = "pyfly"``). Two options reproduce
    quirks of the PyFly simulator explicitly: ``Cm_q_length = "span"`` non-dimensionalises the pitch rate
    of ``Cm_q`` with ``b / (2 Va)`` instead of the standard ``c / (2 Va)`` (default ``"chord"``), and
    ``force_axes = "pyfly"`` rotates ``(-D, Y, -L)`` to body axes with PyFly's matrix
    ``R(alpha, beta)`` (see :func:`fwctl.model.aero.forces_moments`) instead of the standard
    stability-axis rotation of lift and drag by alpha with a body-axis side force (``"stability"``).
    """

    CL0: float
    CL_alpha: float
    CL_q: float
    CL_delta_e: float
    CL_alphadot: float
    CD0: float
    CD_alpha: float
    CD_p: float
    CD_q: float
    CD_delta_e: float
    Cm0: float
    Cm_alpha: float
    Cm_q: float
    Cm_delta_e: float
    Cm_alphadot: float
    CY0: float
    CY_beta: float
    CY_p: float
    CY_r: float
    CY_delta_a: float
    CY_delta_r: float
    Cl0: float
    Cl_beta: float
    Cl_p: float
    Cl_r: float
    Cl_delta_a: float
    Cl_delta_r: float
    Cn0: float
    Cn_beta: float
    Cn_p: float
    Cn_r: float
    Cn_delta_a: float
    Cn_delta_r: float
    stall_M: float
    stall_alpha0: float
    alpha_max: float
    CD_beta1: float = 0.0
    CD_beta2: float = 0.0
    CD_delta_e2: float = 0.0
    Cm_fp: float = 0.0
    Cm_q_length: str = "chord"
    force_axes: str = "stability"


@dataclass(frozen=True, slots=True)
class Propulsion:
    """Propulsion parameters; which fields are used depends on ``type``.

    ``motor_prop`` (Beard & McLain 2nd ed.): ``D_prop`` [m], ``KV`` [V s/rad], ``KQ`` [N m/A],
    ``R_motor`` [ohm], ``i0`` [A], ``V_max`` [V], ``C_Q0..2``, ``C_T0..2``.
    ``kmotor`` (1st ed.): ``S_prop`` [m^2], ``C_prop``, ``k_motor`` [m/s].
    ``kmotor_vd`` (PyFly's law): ``S_prop``, ``C_prop``, ``k_motor`` as above with the discharge velocity
    ``Vd = Va + delta_t (k_motor - Va)`` and thrust ``0.5 rho S_prop C_prop Vd (Vd - Va)``, plus the
    propeller torque ``k_T_P (k_Omega delta_t)^2`` (``k_T_P`` [N m s^2], ``k_Omega`` [rad/s]).
    ``thrust_linear`` / ``thrust_nonlinear`` (docs/conventions.md section 6.4): ``T_max`` [N], ``v_ref`` [m/s],
    ``rho_ref`` [kg/m^3], ``n_v``, ``n_rho``, ``alpha_F`` [rad], ``X_F``, ``Z_F`` [m].
    """

    type: str
    D_prop: float = 0.0
    KV: float = 0.0
    KQ: float = 0.0
    R_motor: float = 0.0
    i0: float = 0.0
    V_max: float = 0.0
    C_Q2: float = 0.0
    C_Q1: float = 0.0
    C_Q0: float = 0.0
    C_T2: float = 0.0
    C_T1: float = 0.0
    C_T0: float = 0.0
    S_prop: float = 0.0
    C_prop: float = 0.0
    k_motor: float = 0.0
    k_T_P: float = 0.0
    k_Omega: float = 0.0
    T_max: float = 0.0
    v_ref: float = 1.0
    rho_ref: float = 1.225
    n_v: float = 0.0
    n_rho: float = 0.0
    alpha_F: float = 0.0
    X_F: float = 0.0
    Z_F: float = 0.0


_PROP_REQUIRED = {
    "motor_prop": ("D_prop", "KV", "KQ", "R_motor", "i0", "V_max", "C_Q2", "C_Q1", "C_Q0", "C_T2", "C_T1", "C_T0"),
    "kmotor": ("S_prop", "C_prop", "k_motor"),
    "kmotor_vd": ("S_prop", "C_prop", "k_motor", "k_T_P", "k_Omega"),
    "thrust_linear": ("T_max", "alpha_F", "X_F", "Z_F"),
    "thrust_nonlinear": ("T_max", "v_ref", "rho_ref", "n_v", "n_rho", "alpha_F", "X_F", "Z_F"),
}


@dataclass(frozen=True, slots=True)
class Limits:
    """Actuator and envelope limits.

    Surfaces in [rad], throttle fraction in [0, 1], rates in [rad/s] and [1/s], attitude command limits
    ``phi_max``, ``theta_max`` [rad], airspeed envelope ``Va_min``, ``Va_max`` [m/s].
    """

    delta_e_min: float
    delta_e_max: float
    delta_a_min: float
    delta_a_max: float
    delta_r_min: float
    delta_r_max: float
    delta_t_min: float
    delta_t_max: float
    surface_rate_max: float
    throttle_rate_max: float
    phi_max: float
    theta_max: float
    Va_min: float
    Va_max: float

    @property
    def u_min(self) -> np.ndarray:
        """Lower input limits in the Ctrl layout, shape (4,)."""
        return np.array([self.delta_e_min, self.delta_a_min, self.delta_r_min, self.delta_t_min])

    @property
    def u_max(self) -> np.ndarray:
        """Upper input limits in the Ctrl layout, shape (4,)."""
        return np.array([self.delta_e_max, self.delta_a_max, self.delta_r_max, self.delta_t_max])

    @property
    def rate_max(self) -> np.ndarray:
        """Input rate limits in the Ctrl layout, shape (4,) [rad/s, 1/s]."""
        s = self.surface_rate_max
        return np.array([s, s, s, self.throttle_rate_max])


@dataclass(frozen=True, slots=True)
class CruiseCondition:
    """The aircraft's stated cruise condition: where its standard scenarios start and its trims default to.

    Attributes
    ----------
    Va : float
        Airspeed [m/s], within the file's ``[limits] Va_min .. Va_max``.
    altitude : float
        Altitude [m], within the atmosphere model's range.
    stated : bool
        ``True`` when the aircraft file gives a ``[cruise]`` section; ``False`` when the values are the
        fallback of a file without one (the middle of the airspeed envelope, and 100 m for a constant-density
        atmosphere or 1000 m for the ISA).
    """

    Va: float
    altitude: float
    stated: bool = True


#: Controllers whose design choices an aircraft file may set in ``[design.<name>]``.
DESIGN_SECTIONS = ("pid", "tecs", "lqr", "mpc", "schedule")


@dataclass(frozen=True, slots=True)
class DesignChoices:
    """Design choices of built-in controllers for one aircraft: the file's ``[design.<controller>]`` tables.

    Attributes
    ----------
    pid : tuple of (str, value) pairs
        Fields of :class:`fwctl.design.pid_design.PIDDesign` that differ from its defaults for this aircraft (SI
        units, radians), e.g. ``zeta_phi = 2.0``; the field names are checked when the controller is designed
        (the model package does not know the design packages).
    tecs : tuple of (str, value) pairs
        Fields of :class:`fwctl.design.tecs.TECSSettings` for this aircraft (``[design.tecs]``; checked by name
        when TECS is built).
    lqr : tuple of (str, value) pairs
        Fields of :class:`fwctl.design.linear_settings.BrysonWeights` (maximum deviations [SI units, rad]) and
        ``course_separation`` of the LQR (``[design.lqr]``; checked by name when the LQR is designed).
    mpc : tuple of (str, value) pairs
        Fields of ``BrysonWeights`` of the linear MPC, which the NMPC shares (``[design.mpc]``).

        A controller's table may hold a ``derivation`` sub-table (``[design.<controller>.derivation]``: how
        ``fwctl tune --rederive`` re-derives the design); it is no design choice and is left to
        :mod:`fwctl.design.tuning.derivation`.
    schedule : tuple of (str, value) pairs
        The design grid of the scheduled designs (``[design.schedule]``: lists of numbers such as
        ``va = [18, 25, 30]``; checked by name when a scheduled design is made, :mod:`fwctl.design.schedule`).
    """

    pid: tuple[tuple[str, Any], ...] = ()
    tecs: tuple[tuple[str, Any], ...] = ()
    lqr: tuple[tuple[str, Any], ...] = ()
    mpc: tuple[tuple[str, Any], ...] = ()
    schedule: tuple[tuple[str, Any], ...] = ()

    def for_controller(self, name: str) -> dict[str, Any]:
        """The choices of controller ``name`` as keyword arguments (empty when the file sets none)."""
        return dict(getattr(self, name, ()) or ())

    @classmethod
    def from_dict(cls, raw: Any, source: str = "<dict>") -> DesignChoices:
        """Parse the ``[design]`` table: one sub-table per controller of :data:`DESIGN_SECTIONS`, scalar values.

        Raises
        ------
        AircraftFileError
            An unknown controller table, a value that is not a number, string or boolean, or a non-finite number.
        """
        if not isinstance(raw, dict):
            raise AircraftFileError(source, "design", "must be a table of [design.<controller>] tables")
        out: dict[str, tuple[tuple[str, Any], ...]] = {}
        for ctrl, table in raw.items():
            if ctrl not in DESIGN_SECTIONS:
                raise AircraftFileError(source, f"design.{ctrl}", f"unknown controller (valid: "
                                        f"{', '.join(DESIGN_SECTIONS)})")  # fmt: skip
            if not isinstance(table, dict):
                raise AircraftFileError(source, f"design.{ctrl}", "must be a table")
            items = []
            for k, v in table.items():
                if k == "derivation" and ctrl != "schedule" and isinstance(v, dict):
                    continue  # how the design was derived (fwctl tune --rederive), read by fwctl.design.tuning
                if isinstance(v, bool) or isinstance(v, str):
                    items.append((k, v))
                elif isinstance(v, int | float) and math.isfinite(v):
                    items.append((k, float(v)))
                elif ctrl == "schedule" and isinstance(v, list) and all(
                        isinstance(e, int | float) and not isinstance(e, bool) and math.isfinite(e) for e in v):
                    items.append((k, tuple(float(e) for e in v)))  # a grid: a list of finite numbers
                else:
                    raise AircraftFileError(source, f"design.{ctrl}.{k}", f"must be a finite number, a string or "
                                            f"true/false{' or a list of finite numbers' if ctrl == 'schedule' else ''}"
                                            f", got {v!r}")  # fmt: skip
            out[ctrl] = tuple(items)
        return cls(**out)


@dataclass(frozen=True, slots=True)
class Aircraft:
    """A complete aircraft parameter set (immutable; make variants with :func:`dataclasses.replace`)."""

    name: str
    description: str
    aero_model: str
    flying_qualities_class: str
    flight_phase_category: str
    mass: MassProperties
    geometry: Geometry
    atmosphere: AtmosphereSpec
    aero: Aero
    propulsion: Propulsion
    limits: Limits
    vertical_tail: VerticalTail | None = None
    cruise: CruiseCondition | None = None  #: the file's [cruise]; None: :func:`default_cruise` (filled in)
    sensors: SensorParams | None = None  #: sensor hardware from the optional [sensors] section
    actuators: ActuatorSpec | None = None  #: the optional [actuators] section (None: default actuators)
    design: DesignChoices = field(default_factory=DesignChoices)  #: the optional [design.<controller>] tables
    source: str = field(default="<dict>", compare=False)

    def __post_init__(self) -> None:
        if self.cruise is None:
            object.__setattr__(self, "cruise", default_cruise(self.limits, self.atmosphere))


_SECTIONS: dict[str, type] = {
    "mass": MassProperties,
    "geometry": Geometry,
    "atmosphere": AtmosphereSpec,
    "aero": Aero,
    "propulsion": Propulsion,
    "limits": Limits,
    "vertical_tail": VerticalTail,
    "cruise": CruiseCondition,
    "actuators": ActuatorSpec,
}
_OPTIONAL = ("vertical_tail", "cruise", "actuators")
_HEADER = ("name", "description", "aero_model", "flying_qualities_class", "flight_phase_category")


def _has_default(cls: type, fname: str) -> bool:
    f = next(f for f in fields(cls) if f.name == fname)
    return f.default is not MISSING or f.default_factory is not MISSING


def _section(src: str, name: str, cls: type, raw: Any) -> Any:
    """Validate one table against its dataclass: unknown keys first (typos), then missing keys, then types."""
    if not isinstance(raw, dict):
        raise AircraftFileError(src, name, "must be a table")
    names = {f.name for f in fields(cls)}
    if extra := sorted(raw.keys() - names):
        raise AircraftFileError(src, f"{name}.{extra[0]}", f"unknown key (valid keys: {', '.join(sorted(names))})")
    for f in fields(cls):
        if f.name not in raw and not _has_default(cls, f.name):
            raise AircraftFileError(src, f"{name}.{f.name}", "missing key")
    values: dict[str, Any] = {}
    for f in fields(cls):
        if f.name not in raw:
            continue
        v = raw[f.name]
        if f.type in ("float", float):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise AircraftFileError(src, f"{name}.{f.name}", f"must be a number, got {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise AircraftFileError(src, f"{name}.{f.name}", f"must be finite, got {v!r}")
        elif f.type in ("str", str) and not isinstance(v, str):
            raise AircraftFileError(src, f"{name}.{f.name}", f"must be a string, got {v!r}")
        elif f.type in ("bool", bool) and not isinstance(v, bool):
            raise AircraftFileError(src, f"{name}.{f.name}", f"must be true or false, got {v!r}")
        values[f.name] = v
    return cls(**values)


def aircraft_from_dict(raw: dict[str, Any], source: str = "<dict>") -> Aircraft:
    """Build and validate an :class:`Aircraft` from a parsed TOML document.

    Raises
    ------
    AircraftFileError
        On an unknown or missing section or key, a wrong type, or a non-physical value.
    """
    src = source
    # [requirements]: the aircraft's overrides of fwctl tune's requirements, read by fwctl.design.tuning
    if extra := sorted(raw.keys() - set(_SECTIONS) - {"aircraft", "sensors", "design", "requirements"}):
        raise AircraftFileError(src, extra[0], f"unknown section (valid: aircraft, {', '.join(_SECTIONS)}, sensors, "
                                "design, requirements)")  # fmt: skip
    head = raw.get("aircraft")
    if not isinstance(head, dict):
        raise AircraftFileError(src, "aircraft", "missing section")
    if extra := sorted(head.keys() - set(_HEADER)):
        raise AircraftFileError(src, f"aircraft.{extra[0]}", f"unknown key (valid keys: {', '.join(_HEADER)})")
    for k in _HEADER:
        if k not in head:
            raise AircraftFileError(src, f"aircraft.{k}", "missing key")
        if not isinstance(head[k], str):
            raise AircraftFileError(src, f"aircraft.{k}", f"must be a string, got {head[k]!r}")
    raw = _fill_from_tail(src, raw)
    parts: dict[str, Any] = {}
    for name, cls in _SECTIONS.items():
        if name not in raw:
            if name in _OPTIONAL:
                continue
            raise AircraftFileError(src, name, "missing section")
        if name == "cruise" and isinstance(raw[name], dict) and "stated" in raw[name]:
            raise AircraftFileError(src, "cruise.stated", "unknown key (valid keys: Va, altitude)")
        parts[name] = _section(src, name, cls, raw[name])
    if "sensors" in raw:

        if not isinstance(raw["sensors"], dict):
            raise AircraftFileError(src, "sensors", "must be a table")
        parts["sensors"] = SensorParams.from_dict(raw["sensors"], src)
    if "design" in raw:
        parts["design"] = DesignChoices.from_dict(raw["design"], src)
    ac = Aircraft(**{k: head[k] for k in _HEADER}, **parts, source=src)
    validate(ac)
    return ac


def _fill_from_tail(src: str, raw: dict[str, Any]) -> dict[str, Any]:
    """Fill C_Y_beta, C_n_beta, C_l_beta missing from [aero] from [vertical_tail] (docs/conventions.md section 5.8).

    Keys given in [aero] are kept (the tail-derived values are reported beside them by
    :func:`fwctl.model.tail.tail_report`).
    """

    if "vertical_tail" not in raw or not isinstance(raw.get("aero"), dict):
        return raw
    missing = [k for k in TAIL_FILLED if k not in raw["aero"]]
    if not missing:
        return raw
    vt = _section(src, "vertical_tail", VerticalTail, raw["vertical_tail"])
    geo = _section(src, "geometry", Geometry, raw.get("geometry"))
    d = tail_derivatives(vt, geo.S, geo.b)
    aero = dict(raw["aero"])
    for k in missing:
        aero[k] = getattr(d, k)
    return {**raw, "aero": aero}


def default_cruise(limits: Limits, atmosphere: AtmosphereSpec) -> CruiseCondition:
    """The cruise condition of a file without ``[cruise]``: mid-envelope airspeed, 100 m (constant density) or
    1000 m (ISA)."""
    alt = 100.0 if atmosphere.model == "constant" else 1000.0
    return CruiseCondition(0.5 * (limits.Va_min + limits.Va_max), alt, stated=False)


def validate(ac: Aircraft) -> None:
    """Check that an aircraft is physically meaningful.

    Raises
    ------
    AircraftFileError
        Naming the first offending field.
    """
    src = ac.source

    def bad(fname: str, msg: str) -> AircraftFileError:
        return AircraftFileError(src, fname, msg)

    if ac.aero_model not in AERO_MODELS:
        raise bad("aircraft.aero_model", f"{ac.aero_model!r} is not one of {AERO_MODELS}")
    if ac.flying_qualities_class not in FQ_CLASSES:
        raise bad("aircraft.flying_qualities_class", f"{ac.flying_qualities_class!r} is not one of {FQ_CLASSES}")
    if ac.flight_phase_category not in FQ_CATEGORIES:
        raise bad("aircraft.flight_phase_category", f"{ac.flight_phase_category!r} is not one of {FQ_CATEGORIES}")
    m = ac.mass
    for k in ("m", "Jx", "Jy", "Jz", "g"):
        if getattr(m, k) <= 0:
            raise bad(f"mass.{k}", f"must be > 0, got {getattr(m, k)}")
    if m.inertia_check not in INERTIA_CHECKS:
        raise bad("mass.inertia_check", f"{m.inertia_check!r} is not one of {INERTIA_CHECKS}")
    if np.any(np.linalg.eigvalsh(m.inertia) <= 0) or m.Jx * m.Jz - m.Jxz**2 <= 0:
        raise bad("mass.Jxz", "inertia matrix is not positive definite")
    # Triangle inequalities of a physical rigid body's principal-axis inertia.
    ev = np.linalg.eigvalsh(m.inertia)
    if m.inertia_check == "rigid_body" and ev[0] + ev[1] < ev[2] * (1 - 1e-9):
        raise bad("mass.Jz", "inertia violates the triangle inequality of a rigid body")
    geo = ac.geometry
    for k in ("S", "b", "c", "e"):
        if getattr(geo, k) <= 0:
            raise bad(f"geometry.{k}", f"must be > 0, got {getattr(geo, k)}")
    if not 0.0 <= geo.cg_mac <= 1.0:
        raise bad("geometry.cg_mac", f"must be within [0, 1], got {geo.cg_mac}")
    loading = m.m * m.g / geo.S  # [N/m^2]
    if not WING_LOADING[0] <= loading <= WING_LOADING[1]:
        raise bad("geometry.S", f"wing area {geo.S:g} m^2 with mass {m.m:g} kg is a wing loading of {loading:.3g} "
                  f"N/m^2, outside [{WING_LOADING[0]:g}, {WING_LOADING[1]:g}] N/m^2 (hang glider ~60, Aerosonde ~200, "
                  "airliner ~7000)")  # fmt: skip
    if not ASPECT_RATIO[0] <= geo.b**2 / geo.S <= ASPECT_RATIO[1]:
        raise bad("geometry.b", f"span {geo.b:g} m and wing area {geo.S:g} m^2 give an aspect ratio of "
                  f"{geo.b**2 / geo.S:.3g}, outside [{ASPECT_RATIO[0]:g}, {ASPECT_RATIO[1]:g}]")  # fmt: skip
    atm = ac.atmosphere
    if atm.model not in ATMOSPHERE_MODELS:
        raise bad("atmosphere.model", f"{atm.model!r} is not one of {ATMOSPHERE_MODELS}")
    if atm.rho <= 0:
        raise bad("atmosphere.rho", f"must be > 0, got {atm.rho}")
    a = ac.aero
    if a.CL_alpha <= 0:
        raise bad("aero.CL_alpha", f"lift slope must be > 0, got {a.CL_alpha}")
    if a.stall_M <= 0 or a.stall_alpha0 <= 0:
        raise bad("aero.stall_alpha0", "stall blending parameters must be > 0")
    if not 0 < a.alpha_max < math.pi / 2:
        raise bad("aero.alpha_max", f"must be within (0, pi/2) rad, got {a.alpha_max}")
    if a.Cm_q_length not in CM_Q_LENGTHS:
        raise bad("aero.Cm_q_length", f"{a.Cm_q_length!r} is not one of {CM_Q_LENGTHS}")
    if a.force_axes not in FORCE_AXES:
        raise bad("aero.force_axes", f"{a.force_axes!r} is not one of {FORCE_AXES}")
    p = ac.propulsion
    if p.type not in PROPULSION_TYPES:
        raise bad("propulsion.type", f"{p.type!r} is not one of {PROPULSION_TYPES}")
    for k in _PROP_REQUIRED[p.type]:
        if k in ("D_prop", "KV", "KQ", "R_motor", "V_max", "S_prop", "k_motor", "T_max", "v_ref", "rho_ref",
                 "k_Omega") and (
            getattr(p, k) <= 0
        ):
            raise bad(f"propulsion.{k}", f"must be > 0 for type {p.type!r}, got {getattr(p, k)}")
    if p.type == "motor_prop" and p.C_Q0 <= 0:
        raise bad("propulsion.C_Q0", "must be > 0 (propeller torque at zero advance ratio)")
    lim = ac.limits
    for pre in ("delta_e", "delta_a", "delta_r", "delta_t"):
        lo, hi = getattr(lim, f"{pre}_min"), getattr(lim, f"{pre}_max")
        if lo >= hi:
            raise bad(f"limits.{pre}_max", f"inverted limits: min {lo} >= max {hi}")
    if lim.delta_t_min < 0 or lim.delta_t_max > 1:
        raise bad("limits.delta_t_max", "throttle limits must lie within [0, 1]")
    for k in ("surface_rate_max", "throttle_rate_max", "phi_max", "theta_max", "Va_min"):
        if getattr(lim, k) <= 0:
            raise bad(f"limits.{k}", f"must be > 0, got {getattr(lim, k)}")
    if lim.Va_min >= lim.Va_max:
        raise bad("limits.Va_max", f"inverted limits: Va_min {lim.Va_min} >= Va_max {lim.Va_max}")
    cr = ac.cruise
    if not lim.Va_min <= cr.Va <= lim.Va_max:
        raise bad("cruise.Va", f"must be within [limits] Va_min .. Va_max = [{lim.Va_min:g}, {lim.Va_max:g}] m/s, "
                  f"got {cr.Va:g}")  # fmt: skip
    h_lo, h_hi = ALTITUDE_RANGE
    if not h_lo <= cr.altitude <= h_hi:
        raise bad("cruise.altitude", f"must be within the atmosphere range [{h_lo:g}, {h_hi:g}] m, got {cr.altitude:g}")
    if ac.actuators is not None:
        validate_actuators(ac.actuators, bad)
    if ac.vertical_tail is not None:
        vt = ac.vertical_tail
        for k in ("S_vt", "l_vt", "eta_vt", "q_ratio"):
            if getattr(vt, k) <= 0:
                raise bad(f"vertical_tail.{k}", f"must be > 0, got {getattr(vt, k)}")
        if vt.CY_beta_vt >= 0:
            raise bad("vertical_tail.CY_beta_vt", f"must be < 0, got {vt.CY_beta_vt}")


BUILTIN = ("aerosonde", "cessna172", "x8")


def load_aircraft(name_or_path: str | Path) -> Aircraft:
    """Load a shipped aircraft by name (``"aerosonde"``, ``"cessna172"``, ``"x8"``) or any TOML file by path.

    Raises
    ------
    AircraftFileError
        If the file is missing, is not valid TOML, or fails validation.
    """
    s = str(name_or_path)
    if s in BUILTIN:
        ref = resources.files("fwctl") / "data" / f"{s}.toml"
        raw = read_toml(ref, f"{s}.toml", AircraftFileError)
        src = f"{s}.toml"
    else:
        path = Path(s)
        if not path.is_file():
            raise AircraftFileError(
                s, "file", f"no such aircraft file (built-in names: {', '.join(BUILTIN)})"
            )
        src = str(path)
        raw = read_toml(path, src, AircraftFileError)
    return aircraft_from_dict(raw, source=src)
