"""Vehicle and propeller files: TOML in, frozen, validated SI dataclasses out.

``load_vehicle("twing")`` reads the shipped demonstrator (``twing_sim/vehicle/data/twing.toml``);
any other argument is a path. ``load_propeller(path)`` reads a stand-alone propeller file: the
same keys as one ``[[propeller]]`` table of a vehicle file, at top level, without ``position_m``,
``axis`` and ``engine``. Every value is validated at load; a bad one raises
:class:`VehicleFileError` naming the file, the key path (``propeller[0].blade.c_R[3]``), the
value and what is allowed. Units are SI, keys carry them (``diameter_m``); angles are degrees
in the file (``*_deg``, ``*_deg_s``) and radians inside. Positions are body FRD (X forward along
the thrust line, Y starboard, Z down) from the vehicle's reference point (the file says where).

Vehicle file schema (``[x]`` a table, ``[[x]]`` an array of tables, ``?`` optional)::

    name?  description?                      (default name: the file stem)
    [reference]?   area_m2 chord_m span_m   (default: the first kind="wing" surface, else 1)
    [mass]         mass_kg  cg_m[3]  inertia_kgm2[3][3]  (tensor about the CG, body axes)
    [body]?        length_m width_m nose_x_m frontal_area_m2 cd_frontal cruciform_width_m?
    [[surface]]    name kind(wing|canard|fin|body) root_le_m[3] semispan_m root_chord_m section
                   tip_chord_m? sweep_le_deg? dihedral_deg? incidence_deg? mirrored?(true)
                   vertical?(kind=="fin") span_sign?(+1)
      [[surface.control_surface]]  name chord_fraction span_start span_end side (+1|-1: the
                   starboard|port copy of a mirrored surface, fin pairs too; 0: not mirrored)
                   min_deg max_deg bandwidth_hz rate_limit_deg_s   (servo of this surface)
    [[engine]]     name max_power_W rpm[] power_full_W[] power_idle_W[]
    [[propeller]]  name diameter_m blades hub_radius_m rotation(right|left) section
                   position_m[3] engine axis?[3]  and the blade: either a [propeller.blade]
                   table or the same keys inline: r_R[] c_R[] beta_deg[]  |  geometry_csv
    [sensors]?     [sensors.accelerometer|gyro|magnetometer|barometer|airspeed|gps]? (fields
                   of the *Config classes of ``twing_sim.vehicle.sensor_spec``, re-exported here;
                   absent keys take the documented defaults)
    [[contact_point]]?  name position_m[3] stiffness_Npm damping_Nspm friction_coefficient
    [bridge]?      [bridge.px4|ardupilot]? airframe? replace? [[...output]] actuator channels[]
                   scale_deg|scale offset_deg|offset  (autopilot output channels -> actuators;
                   ``twing_sim.vehicle.bridge_spec``)

``geometry_csv`` is relative to the TOML file: columns ``r_R,c_R,beta_deg`` (header line),
``#`` comment lines allowed (the UIUC layout). In ``twing_sim/vehicle/data`` a TOML file with a
top-level ``diameter_m`` is a propeller file, any other a vehicle file.

Hashes: ``Vehicle.hash`` is the sha256 of canonical JSON (sorted keys, floats by ``repr`` after
conversion to SI) of everything loaded except the vehicle's own ``name``, its
``description``, ``source_path`` and the ``[bridge]`` table (autopilot wiring, not the
plant): comments, whitespace, key order, int-vs-float spelling and CSV-vs-inline blades do not
change it; any value or component name does (component names
key the aero database). ``Vehicle.aero_hash`` covers ``aero`` only (geometry, sections,
propellers, their engine curves, CG, reference dimensions, control layout and travel): what
an aero database depends on, the vehicle part of the cache key
(``twing_sim.database.cache.cache_key``). Never in it: the names of the vehicle and its file,
mass, inertia, sensors, ``[bridge]``, contact points, servo bandwidth and rate limits.

Vehicle layer: imports only ``aero.geometry`` from the project (and the stdlib-only
validation helpers of ``twing_sim.vehicle.validation`` and the sensor and autopilot-output
configuration of ``twing_sim.vehicle.sensor_spec`` and ``twing_sim.vehicle.bridge_spec``).
"""

from __future__ import annotations

import math
import tomllib
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, cast

import numpy as np

from aero.geometry import (
    KNOWN_SECTIONS,
    AeroGeometry,
    BladeTable,
    Body,
    ControlSurface,
    EngineCurve,
    LiftingSurface,
    Propeller,
    Rotation,
    SurfaceKind,
)
from twing_sim.vehicle.bridge_spec import BridgeConfig, read_bridge
from twing_sim.vehicle.sensor_spec import (
    AccelerometerConfig,
    AirspeedConfig,
    BarometerConfig,
    GpsConfig,
    GyroConfig,
    MagnetometerConfig,
    SensorConfig,
    read_sensors,
)
from twing_sim.vehicle.validation import (
    ConfigError,
    Table,
    content_hash,
    load_toml,
    read_csv_columns,
)

__all__ = [
    "AccelerometerConfig", "Actuator", "AirspeedConfig", "BarometerConfig", "ContactPoint",
    "GpsConfig", "GyroConfig", "MagnetometerConfig", "MassProperties", "SensorConfig",
    "Vehicle", "VehicleFileError", "load_propeller", "load_vehicle", "shipped_propellers",
    "shipped_vehicles",
]

_SCHEMA = 1
_NAME = r"[A-Za-z][A-Za-z0-9_\-]*"
_NAME_WORDS = "(a letter, then letters, digits, '_' or '-')"
#: Derivative case names of the aero database; a control surface may not take one.
_RESERVED = ("V", "alpha", "beta", "p", "q", "r", "throttle", "throttle_diff")


class VehicleFileError(ConfigError):
    """A vehicle or propeller file is missing, malformed or has an invalid value."""


# --------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class MassProperties:
    """Mass, CG (body FRD, m) and inertia tensor about the CG in body axes (kg m^2).

    ``inertia_kgm2`` is the tensor [[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz], [-Ixz, -Iyz, Izz]]
    with the products Ixy = sum(m x y) etc.; symmetric positive definite, its principal
    moments satisfy the triangle inequalities.
    """

    mass_kg: float
    cg_m: tuple[float, float, float]
    inertia_kgm2: tuple[tuple[float, float, float], ...]

    @property
    def inertia_matrix(self) -> np.ndarray:
        """``inertia_kgm2`` as a (3, 3) float array (a fresh copy)."""
        return np.array(self.inertia_kgm2, dtype=float)


@dataclass(frozen=True)
class Actuator:
    """Servo of the control surface ``name``: first-order bandwidth, rate and position limits."""

    name: str
    bandwidth_hz: float
    rate_limit_radps: float
    min_rad: float
    max_rad: float


@dataclass(frozen=True)
class ContactPoint:
    """A ground-contact point (foot): spring-damper normal to the ground plus Coulomb friction."""

    position_m: tuple[float, float, float]
    stiffness_Npm: float
    damping_Nspm: float
    friction_coefficient: float
    name: str = ""


@dataclass(frozen=True)
class Vehicle:
    """A loaded vehicle file. ``aero`` holds the solver's geometry (``aero.geometry``);
    ``engines`` the ``[[engine]]`` curves in file order (each propeller also holds its own
    as ``propeller.engine``); ``actuators`` one servo per control surface, in
    ``surface_names`` order. See the module docstring for ``hash`` and ``aero_hash``."""

    name: str
    source_path: Path
    aero: AeroGeometry
    mass: MassProperties
    engines: tuple[EngineCurve, ...]
    actuators: tuple[Actuator, ...]
    sensors: SensorConfig
    contact_points: tuple[ContactPoint, ...]
    hash: str
    aero_hash: str = ""
    description: str = ""
    bridge: BridgeConfig | None = None

    @property
    def surface_names(self) -> tuple[str, ...]:
        """Control surfaces in vehicle-file order (the order of ``Commands.surfaces_rad``)."""
        return tuple(c.name for s in self.aero.surfaces for c in s.control_surfaces)

    @property
    def propeller_names(self) -> tuple[str, ...]:
        """Propellers in vehicle-file order (the order of ``Commands.throttle``)."""
        return tuple(p.name for p in self.aero.propellers)


# --------------------------------------------------------------------------- resolving files
def _data_dir():
    return resources.files("twing_sim.vehicle").joinpath("data")


def _shipped(kind: str) -> tuple[str, ...]:
    names = []
    for item in _data_dir().iterdir():
        if item.name.endswith(".toml"):
            try:
                data = tomllib.loads(item.read_text(encoding="utf-8"))
            except (tomllib.TOMLDecodeError, UnicodeDecodeError):
                continue
            is_prop = "diameter_m" in data  # a stand-alone propeller file
            if is_prop == (kind == "propeller"):
                names.append(item.name[: -len(".toml")])
    return tuple(sorted(names))


def shipped_vehicles() -> tuple[str, ...]:
    """Names of the vehicle files shipped in ``twing_sim/vehicle/data``."""
    return _shipped("vehicle")


def shipped_propellers() -> tuple[str, ...]:
    """Names of the stand-alone propeller files shipped in ``twing_sim/vehicle/data``."""
    return _shipped("propeller")


def _open(name_or_path: str | Path, kind: str) -> AbstractContextManager[Path]:
    """A shipped name resolves to package data; anything else is a path."""
    if isinstance(name_or_path, str) and name_or_path in _shipped(kind):
        return resources.as_file(_data_dir().joinpath(f"{name_or_path}.toml"))
    path = Path(name_or_path)
    if not path.is_file():
        shipped = ", ".join(_shipped(kind)) or "none"
        raise VehicleFileError(str(path), "", str(name_or_path),
                               f"an existing {kind} TOML file or a shipped {kind} name "
                               f"({shipped})", "no such file or shipped name")
    return nullcontext(path)


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load and validate a vehicle: a shipped name (``"twing"``) or a TOML file path."""
    with _open(name_or_path, "vehicle") as path:
        root = load_toml(path, VehicleFileError)
        return _read_vehicle(root, Path(path))


def load_propeller(name_or_path: str | Path) -> Propeller:
    """Load a stand-alone propeller file (a shipped name such as ``"apce_17x12"`` or a path).
    The propeller sits at the origin with its thrust along +X and has no engine."""
    with _open(name_or_path, "propeller") as path:
        root = load_toml(path, VehicleFileError)
        if root.has("propeller") or root.has("mass"):
            root.fail(None, Path(path).name, "a stand-alone propeller file",
                      "a vehicle file (load it with load_vehicle / --vehicle)")
        return _read_propeller(root, Path(path), engines=None)


# --------------------------------------------------------------------------- readers
def _rad(deg: float) -> float:
    return math.radians(deg) + 0.0


def _name(t: Table) -> str:
    return t.string("name", pattern=_NAME, pattern_words=_NAME_WORDS)


def _unique(tables: list[Table], names: list[str], what: str) -> None:
    seen: dict[str, int] = {}
    for t, n in zip(tables, names, strict=True):
        if n in seen:
            t.fail("name", n, f"a {what} name not used before", f"duplicate {what} name")
        seen[n] = 1


def _read_vehicle(root: Table, path: Path) -> Vehicle:
    if root.has("diameter_m"):
        root.fail(None, path.name, "a vehicle file", "a stand-alone propeller file "
                  "(load it with load_propeller / --prop)")
    root.allow(("mass",), ("name", "description", "reference", "body", "surface", "engine",
                           "propeller", "sensors", "contact_point", "bridge"))
    name = root.string("name", path.stem, pattern=_NAME, pattern_words=_NAME_WORDS)
    description = root.string("description", "")
    mass = _read_mass(root.table("mass"))

    surf_tables = root.tables("surface")
    surfaces, actuators, ctl_tables = [], [], []
    for t in surf_tables:
        s, acts, cts = _read_surface(t)
        surfaces.append(s)
        actuators += acts
        ctl_tables += cts
    _unique(surf_tables, [s.name for s in surfaces], "surface")
    ctl_names = [a.name for a in actuators]
    _unique(ctl_tables, ctl_names, "control surface")

    eng_tables = root.tables("engine")
    engines = [_read_engine(t) for t in eng_tables]
    _unique(eng_tables, [e.name for e in engines], "engine")
    engine_map = {e.name: e for e in engines}

    prop_tables = root.tables("propeller")
    props = [_read_propeller(t, path, engine_map) for t in prop_tables]
    _unique(prop_tables, [p.name for p in props], "propeller")

    body_t = root.table("body", None)
    body = _read_body(body_t) if body_t is not None else None

    ref_t = root.table("reference", None)
    wing = next((s for s in surfaces if s.kind is SurfaceKind.WING), None)
    if ref_t is not None:
        ref_t.allow(("area_m2", "chord_m", "span_m"))
        ref = tuple(ref_t.number(k, gt=0.0) for k in ("area_m2", "chord_m", "span_m"))
    elif wing is not None:
        ref = (wing.area_m2, wing.area_m2 / wing.span_m, wing.span_m)
    else:
        ref = (1.0, 1.0, 1.0)

    sensors = read_sensors(root.table("sensors", None))

    cp_tables = root.tables("contact_point")
    contacts = [_read_contact(t) for t in cp_tables]
    _unique(cp_tables, [c.name for c in contacts], "contact point")

    aero = AeroGeometry(surfaces=tuple(surfaces), body=body, propellers=tuple(props),
                        cg_m=mass.cg_m, reference_area_m2=ref[0], reference_chord_m=ref[1],
                        reference_span_m=ref[2])
    content: dict[str, Any] = dict(aero=aero, mass=mass, engines=tuple(engines),
                                   actuators=tuple(actuators), sensors=sensors,
                                   contact_points=tuple(contacts))
    bridge = read_bridge(root.table("bridge", None), tuple(p.name for p in props),
                         tuple(ctl_names))
    return Vehicle(name=name, source_path=path, **content, hash=_digest(content),
                   aero_hash=_digest({"aero": aero}), description=description, bridge=bridge)


def _read_mass(t: Table) -> MassProperties:
    t.allow(("mass_kg", "cg_m", "inertia_kgm2"))
    mass = t.number("mass_kg", gt=0.0)
    cg = t.vector("cg_m")
    inertia = t.matrix("inertia_kgm2", 3, 3)
    arr = np.array(inertia)
    scale = float(np.max(np.abs(arr)))
    for i in range(3):
        for j in range(i + 1, 3):
            if abs(arr[i, j] - arr[j, i]) > 1e-9 * max(scale, 1e-300):
                t.fail(f"inertia_kgm2[{i}][{j}]", inertia[i][j],
                       f"equal to inertia_kgm2[{j}][{i}] = {inertia[j][i]!r} (symmetric)",
                       "inertia tensor not symmetric")
    eig = np.linalg.eigvalsh(arr)
    if eig[0] <= 0.0:
        t.fail("inertia_kgm2", [list(r) for r in inertia], "a positive-definite tensor",
               f"not positive definite (principal moments {eig.tolist()})")
    tol = 1e-9 * eig[2]
    if eig[0] + eig[1] < eig[2] - tol:
        t.fail("inertia_kgm2", [list(r) for r in inertia],
               "principal moments with I1 + I2 >= I3 (triangle inequalities)",
               f"not a physical rigid body (principal moments {eig.tolist()})")
    return MassProperties(mass, cg, inertia)


_KINDS = tuple(k.value for k in SurfaceKind)


def _read_surface(t: Table) -> tuple[LiftingSurface, list[Actuator], list[Table]]:
    t.allow(("name", "kind", "root_le_m", "semispan_m", "root_chord_m", "section"),
            ("tip_chord_m", "sweep_le_deg", "dihedral_deg", "incidence_deg", "mirrored",
             "vertical", "span_sign", "control_surface"))
    name = _name(t)
    kind = SurfaceKind(t.string("kind", choices=_KINDS))
    root_le = t.vector("root_le_m")
    semispan = t.number("semispan_m", gt=0.0, le=100.0)
    root_chord = t.number("root_chord_m", gt=0.0, le=100.0)
    tip_chord = t.number("tip_chord_m", root_chord, gt=0.0, le=100.0)
    section = t.string("section", choices=KNOWN_SECTIONS)
    sweep = _rad(t.number("sweep_le_deg", 0.0, gt=-80.0, lt=80.0))
    dihedral = _rad(t.number("dihedral_deg", 0.0, ge=-90.0, le=90.0))
    incidence = _rad(t.number("incidence_deg", 0.0, ge=-45.0, le=45.0))
    mirrored = t.boolean("mirrored", True)
    vertical = t.boolean("vertical", kind is SurfaceKind.FIN)
    span_sign = t.integer("span_sign", 1, choices=(-1, 1))
    if mirrored and vertical and root_le[1] == 0.0:
        t.fail("root_le_m", list(root_le), "y != 0 for a mirrored vertical surface (a pair)",
               "the surface and its mirror image coincide")
    if mirrored and not vertical and root_le[1] < 0.0:
        t.fail("root_le_m", list(root_le), "y >= 0 for a mirrored horizontal surface",
               "the surface would overlap its mirror image")
    controls, actuators, tables = [], [], t.tables("control_surface")
    for c in tables:
        cs, act = _read_control(c, mirrored)
        for other, ot in zip(controls, tables, strict=False):
            if other.side == cs.side and cs.span_start < other.span_end \
                    and other.span_start < cs.span_end:
                c.fail("span_start", cs.span_start,
                       f"a span range on side {cs.side} not overlapping {other.name!r} "
                       f"({other.span_start:g}..{other.span_end:g})",
                       f"overlaps control surface {other.name!r} ({ot.key_path()})")
        controls.append(cs)
        actuators.append(act)
    surface = LiftingSurface(
        name=name, kind=kind, root_le_m=root_le, semispan_m=semispan, root_chord_m=root_chord,
        tip_chord_m=tip_chord, section=section, sweep_le_rad=sweep, dihedral_rad=dihedral,
        incidence_rad=incidence, mirrored=mirrored, vertical=vertical, span_sign=span_sign,
        control_surfaces=tuple(controls))
    return surface, actuators, tables


def _read_control(t: Table, mirrored: bool) -> tuple[ControlSurface, Actuator]:
    t.allow(("name", "chord_fraction", "span_start", "span_end", "side", "min_deg", "max_deg",
             "bandwidth_hz", "rate_limit_deg_s"))
    name = _name(t)
    if name in _RESERVED:
        t.fail("name", name, "a name other than " + ", ".join(_RESERVED),
               "reserved for an aero-database derivative case")
    chord_fraction = t.number("chord_fraction", gt=0.0, lt=1.0)
    start = t.number("span_start", ge=0.0, lt=1.0)
    end = t.number("span_end", gt=start, le=1.0)
    side = t.integer("side", choices=(-1, 1) if mirrored else (0,))
    lo = t.number("min_deg", ge=-60.0, le=0.0)
    hi = t.number("max_deg", ge=0.0, le=60.0)
    if hi - lo <= 0.0:
        t.fail("max_deg", hi, "max_deg > min_deg", "empty deflection range")
    bandwidth = t.number("bandwidth_hz", gt=0.0, le=1000.0)
    rate = _rad(t.number("rate_limit_deg_s", gt=0.0, le=1.0e4))
    cs = ControlSurface(name=name, chord_fraction=chord_fraction, span_start=start,
                        span_end=end, side=side, max_deflection_rad=_rad(max(-lo, hi)))
    return cs, Actuator(name, bandwidth, rate, _rad(lo), _rad(hi))


def _read_body(t: Table) -> Body:
    t.allow(("length_m", "width_m", "nose_x_m", "frontal_area_m2", "cd_frontal"),
            ("cruciform_width_m",))
    width = t.number("width_m", gt=0.0, le=100.0)
    return Body(length_m=t.number("length_m", gt=0.0, le=1000.0), width_m=width,
                nose_x_m=t.number("nose_x_m"),
                cruciform_width_m=t.number("cruciform_width_m", width, gt=0.0, le=100.0),
                frontal_area_m2=t.number("frontal_area_m2", gt=0.0, le=1.0e4),
                cd_frontal=t.number("cd_frontal", gt=0.0, le=5.0))


def _read_engine(t: Table) -> EngineCurve:
    t.allow(("name", "max_power_W", "rpm", "power_full_W", "power_idle_W"))
    name = _name(t)
    max_power = t.number("max_power_W", gt=0.0)
    rpm = t.numbers("rpm", min_length=2, ge=0.0, le=1.0e6, increasing=True)
    full = t.numbers("power_full_W", length=len(rpm), ge=0.0, le=max_power * (1 + 1e-9))
    idle = t.numbers("power_idle_W", length=len(rpm), le=max_power)
    return EngineCurve(name=name, rpm=np.array(rpm), power_full_W=np.array(full),
                       power_idle_W=np.array(idle), max_power_W=max_power)


_PROP_KEYS = ("name", "diameter_m", "blades", "hub_radius_m", "rotation", "section")
_BLADE_KEYS = ("r_R", "c_R", "beta_deg", "geometry_csv")


def _read_propeller(t: Table, path: Path, engines: dict[str, EngineCurve] | None) -> Propeller:
    inline_blade = "blade" not in t.data
    blade_keys = _BLADE_KEYS if inline_blade else ("blade",)
    if engines is None:  # stand-alone propeller file
        t.allow(_PROP_KEYS, blade_keys)
    else:
        t.allow(_PROP_KEYS + ("position_m", "engine"), ("axis",) + blade_keys)
    name = _name(t)
    diameter = t.number("diameter_m", gt=0.0, le=100.0)
    blades = t.integer("blades", ge=1, le=20)
    hub = t.number("hub_radius_m", gt=0.0, lt=diameter / 2)
    rotation = Rotation(t.string("rotation", choices=tuple(r.value for r in Rotation)))
    section = t.string("section", choices=KNOWN_SECTIONS)
    if inline_blade:
        blade = _read_blade(t, path)
    else:
        blade_t = t.table("blade")
        blade_t.allow((), _BLADE_KEYS)
        blade = _read_blade(blade_t, path)
    tip = blade.r_R[-1] * diameter / 2
    if tip <= hub:
        t.fail("hub_radius_m", hub, f"< the blade tip r_R[-1] * R = {tip:g}",
               "the blade table lies inside the hub")
    if engines is None:
        return Propeller(name=name, diameter_m=diameter, blades=blades, hub_radius_m=hub,
                         rotation=rotation, section=section, blade=blade)
    position = t.vector("position_m")
    axis = t.vector("axis", (1.0, 0.0, 0.0))
    norm = math.sqrt(sum(a * a for a in axis))
    if norm < 1e-9:
        t.fail("axis", list(axis), "a non-zero direction vector", "zero length")
    axis = cast("tuple[float, float, float]", tuple(a / norm + 0.0 for a in axis))
    engine = t.string("engine", choices=tuple(engines) or ("(no [[engine]] defined)",))
    return Propeller(name=name, diameter_m=diameter, blades=blades, hub_radius_m=hub,
                     rotation=rotation, section=section, blade=blade, position_m=position,
                     axis=axis, engine=engines[engine])


def _read_blade(t: Table, path: Path) -> BladeTable:
    """Blade from ``geometry_csv`` or from inline ``r_R``/``c_R``/``beta_deg`` arrays."""
    arrays = ("r_R", "c_R", "beta_deg")
    if t.has("geometry_csv"):
        for key in arrays:
            if t.has(key):
                t.fail(key, t.data[key], "either geometry_csv or r_R/c_R/beta_deg arrays",
                       "blade given twice")
        csv_path, columns, lines = read_csv_columns(t, "geometry_csv", path.parent, arrays)

        def note(i: int) -> str:
            return f" (from {csv_path.name} line {lines[i]})"
    else:
        if not any(t.has(k) for k in arrays):
            t.fail("r_R", None, "blade arrays r_R, c_R, beta_deg or a geometry_csv file",
                   "missing blade geometry")
        columns = {k: t.numbers(k) for k in arrays}

        def note(i: int) -> str:
            return ""
    n = len(columns["r_R"])
    r = t.check_numbers("r_R", columns["r_R"], min_length=2, gt=0.0, le=1.0, increasing=True,
                        note=note)
    c = t.check_numbers("c_R", columns["c_R"], length=n, gt=0.0, le=1.0, note=note)
    b = t.check_numbers("beta_deg", columns["beta_deg"], length=n, ge=-90.0, le=90.0, note=note)
    return BladeTable(r_R=np.array(r), c_R=np.array(c), beta_rad=np.radians(b) + 0.0)


def _read_contact(t: Table) -> ContactPoint:
    t.allow(("name", "position_m", "stiffness_Npm", "damping_Nspm", "friction_coefficient"))
    return ContactPoint(name=_name(t), position_m=t.vector("position_m"),
                        stiffness_Npm=t.number("stiffness_Npm", gt=0.0),
                        damping_Nspm=t.number("damping_Nspm", ge=0.0),
                        friction_coefficient=t.number("friction_coefficient", ge=0.0, le=10.0))


def _digest(content: dict) -> str:
    return content_hash({"schema": _SCHEMA, **content})
