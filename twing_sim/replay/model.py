"""What a replay shows, without rerun: the vehicle's 3-D model and the quantities derived
from a flight log (pure numpy; :mod:`twing_sim.replay.recording` sends them to rerun).

**Model** (``vehicle_model``): triangle meshes built from the vehicle file's geometry
(``Vehicle.aero``), in body axes FRD with the origin at the CG (``Vehicle.mass.cg_m``, the
point the state's position tracks):

- every lifting surface copy (wing, canard, fins; a mirrored surface twice) as its
  trapezoidal planform, flat (no thickness), leading edge, sweep, dihedral and incidence as
  the panel mesh (:mod:`aero.mesh`) places them; the part behind the hinge (1 - c_f/c) of
  each control surface is cut out and becomes a :class:`ControlPart`;
- a :class:`ControlPart` holds its hinge point and hinge axis, and its vertices relative
  to the hinge point: rotating them by the deflection about the axis is the deflected
  surface. The axis is oriented so that a positive deflection follows docs/conventions.md: elevons
  (horizontal surfaces) trailing edge down (+Z body), rudders (fins) trailing edge to port
  (-Y body): the axis points to +Y on a horizontal surface, to +Z on a fin;
- the body as a diamond-section prism of ``width_m`` with a pointed nose (first 15 % of
  the length), ``nose_x_m`` to ``nose_x_m - length_m``;
- each propeller disc (radius R, normal along its thrust axis);
- each slipstream tube: from the disc downstream (against the thrust axis) to the
  vehicle's rearmost point, radius r'(s) = sqrt(r_hub^2 + (R^2 - r_hub^2) / k_d(s)), the
  outer stream-tube radius of Eq. 2 (``aero.slipstream.contracted_radii``) in hover
  (no axial free stream) with the development factor k_d(s) of Eq. 1. It is drawn at that
  hover contraction whatever the flight condition (a forward speed contracts it less).

**Frames**: the replay's world is ENU (x east, y north, z up; rerun's ``RIGHT_HAND_Z_UP``).
``ned_to_enu`` swaps the first two components and negates the third; the attitude
body -> ENU is q_EN ⊗ q_body->NED with q_EN = (0, 1/sqrt 2, 1/sqrt 2, 0) (a half turn about
the north-east diagonal), and rerun wants it scalar last (``wxyz_to_xyzw``). Body-frame
meshes and vectors (thrust, aero force) are children of the vehicle's transform and stay FRD.

**Euler angles** (for people only; docs/conventions.md: nothing may depend on them): ZYX yaw, pitch,
roll of body -> NED. A tail-sitter hovers at pitch 90 deg, where yaw and roll are singular
(they jump); the quaternion plot is the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aero.geometry import LiftingSurface
from aero.slipstream import contracted_radii, development_factor

__all__ = ["ControlPart", "MeshPart", "PropellerThrust", "VehicleModel", "euler_zyx_deg",
           "ned_to_enu", "propeller_tables", "quat_body_to_enu_xyzw", "vehicle_model",
           "wxyz_to_xyzw"]

Q_ENU_FROM_NED = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])
_NOSE_FRACTION = 0.15
_DISC_SEGMENTS = 32
_TUBE_STATIONS = 9


@dataclass(frozen=True, eq=False)
class MeshPart:
    """A rigid triangle mesh: ``vertices_m`` (V, 3) body FRD about the CG, ``triangles``
    (T, 3) vertex indices, ``color`` RGBA 0..255."""

    name: str
    vertices_m: np.ndarray
    triangles: np.ndarray
    color: tuple[int, int, int, int]


@dataclass(frozen=True, eq=False)
class ControlPart:
    """A control surface: ``vertices_m`` relative to ``hinge_point_m`` (body FRD about the
    CG); the deflected surface is R(hinge_axis, deflection) applied to them, then moved to
    the hinge point. ``index`` is its place in ``Commands.surfaces_rad``."""

    name: str
    index: int
    hinge_point_m: np.ndarray
    hinge_axis: np.ndarray
    vertices_m: np.ndarray
    triangles: np.ndarray
    color: tuple[int, int, int, int]


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """The replay's 3-D vehicle (see the module docstring). ``propeller_centre_m`` and
    ``propeller_axis`` are (n_prop, 3), body FRD about the CG."""

    name: str
    parts: tuple[MeshPart, ...]
    controls: tuple[ControlPart, ...]
    discs: tuple[MeshPart, ...]
    slipstreams: tuple[MeshPart, ...]
    propeller_centre_m: np.ndarray
    propeller_axis: np.ndarray
    reference_length_m: float


# --------------------------------------------------------------------------- frames
def ned_to_enu(v) -> np.ndarray:
    """NED vectors (..., 3) -> ENU (east, north, up)."""
    v = np.asarray(v, dtype=np.float64)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def wxyz_to_xyzw(q) -> np.ndarray:
    """Scalar-first quaternions (..., 4) -> scalar-last (rerun's order)."""
    q = np.asarray(q, dtype=np.float64)
    return q[..., [1, 2, 3, 0]]


def quat_body_to_enu_xyzw(q_body_to_ned_wxyz) -> np.ndarray:
    """Attitude body -> ENU, scalar last, from the state's body -> NED (scalar first)."""
    from twing_sim.plant.quaternion import quat_multiply  # noqa: PLC0415

    return wxyz_to_xyzw(quat_multiply(Q_ENU_FROM_NED, q_body_to_ned_wxyz))


def euler_zyx_deg(q_wxyz) -> np.ndarray:
    """(..., 4) body -> NED quaternions -> (..., 3) roll, pitch, yaw in degrees (ZYX)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.degrees(np.stack([roll, pitch, yaw], axis=-1))


def rotate_axis_angle(v, axis, angle_rad) -> np.ndarray:
    """Rodrigues: vectors (..., 3) rotated by ``angle_rad`` about the unit ``axis``."""
    v, k = np.asarray(v, dtype=np.float64), np.asarray(axis, dtype=np.float64)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return v * c + np.cross(k, v) * s + np.outer(v @ k, k).reshape(v.shape) * (1.0 - c)


# --------------------------------------------------------------------------- surfaces
def _leading_edge(surf: LiftingSurface, side: int, s: np.ndarray):
    """Leading-edge points (n, 3) at span stations s of one copy, and the chord direction
    (aero.mesh._panel_copy's placement, without the quarter-chord shift of the rings)."""
    x0, y0, z0 = surf.root_le_m
    if surf.vertical:
        le = np.stack([np.full_like(s, x0), np.full_like(s, side * y0 if side else y0),
                       z0 + surf.span_sign * s], -1)
        return le, np.array([-1.0, 0.0, 0.0])
    cg, sg = math.cos(surf.dihedral_rad), math.sin(surf.dihedral_rad)
    le = np.stack([x0 - s * math.tan(surf.sweep_le_rad),
                   side * (abs(y0) + s * cg) if side else y0 + s * cg, z0 - s * sg], -1)
    ci, si = math.cos(surf.incidence_rad), math.sin(surf.incidence_rad)
    return le, np.array([-ci, 0.0, si])


def _quads(corners: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Quads (each (4, 3), in order around) -> (vertices, triangles)."""
    if not corners:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint32)
    verts = np.concatenate(corners)
    base = 4 * np.arange(len(corners), dtype=np.uint32)[:, None]
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    return verts, tris


def _surface_parts(surf: LiftingSurface, side: int, cg: np.ndarray, names: tuple[str, ...],
                   color, control_color):
    controls = [c for c in surf.control_surfaces if not surf.mirrored or c.side in (side, 0)]
    fr = sorted({0.0, 1.0, *(f for c in controls for f in (c.span_start, c.span_end))})
    s = np.array(fr) * surf.semispan_m
    le, cdir = _leading_edge(surf, side, s)
    le = le - cg
    chord = surf.root_chord_m + (surf.tip_chord_m - surf.root_chord_m) * np.array(fr)
    fixed, moving = [], {c.name: [] for c in controls}
    for j in range(len(s) - 1):
        mid = 0.5 * (fr[j] + fr[j + 1])
        ctrl = next((c for c in controls if c.span_start <= mid <= c.span_end), None)
        hinge = 1.0 if ctrl is None else 1.0 - ctrl.chord_fraction

        def at(f, k):
            return le[k] + f * chord[k] * cdir

        fixed.append(np.stack([at(0.0, j), at(0.0, j + 1), at(hinge, j + 1), at(hinge, j)]))
        if ctrl is not None:
            moving[ctrl.name].append(np.stack([at(hinge, j), at(hinge, j + 1), at(1.0, j + 1),
                                               at(1.0, j)]))
    tag = {1: "_starboard", -1: "_port", 0: ""}[side if surf.mirrored else 0]
    verts, tris = _quads(fixed)
    part = MeshPart(f"{surf.name}{tag}", verts, tris, color)
    out = []
    for c in controls:
        quads = moving[c.name]
        a, b = quads[0][0], quads[-1][1]  # hinge line ends
        axis = (b - a) / np.linalg.norm(b - a)
        if (axis[2] if surf.vertical else axis[1]) < 0.0:
            axis = -axis
        centre = 0.5 * (a + b)
        verts, tris = _quads(quads)
        out.append(ControlPart(c.name, names.index(c.name), centre, axis, verts - centre, tris,
                               control_color))
    return part, out


def _body_part(body, cg: np.ndarray) -> MeshPart:
    hw = 0.5 * body.width_m
    x_nose, x_tail = body.nose_x_m, body.nose_x_m - body.length_m
    x_full = x_nose - _NOSE_FRACTION * body.length_m
    ring = np.array([[0.0, hw, 0.0], [0.0, 0.0, hw], [0.0, -hw, 0.0], [0.0, 0.0, -hw]])
    verts = np.concatenate([[[x_nose, 0.0, 0.0]], ring + [x_full, 0, 0], ring + [x_tail, 0, 0],
                            [[x_tail, 0.0, 0.0]]]) - cg
    tris = []
    for k in range(4):
        k1 = (k + 1) % 4
        tris += [[0, 1 + k, 1 + k1], [1 + k, 5 + k, 5 + k1], [1 + k, 5 + k1, 1 + k1],
                 [9, 5 + k1, 5 + k]]
    return MeshPart("body", verts, np.array(tris, dtype=np.uint32), (150, 150, 160, 255))


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to ``axis`` and to each other."""
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _tube(centre, axis, s, radius, segments: int):
    """Rings of ``radius`` at distances ``s`` along ``axis`` from ``centre``, stitched."""
    e1, e2 = _frame(axis)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    circle = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    verts = (centre + s[:, None, None] * axis + radius[:, None, None] * circle).reshape(-1, 3)
    tris = []
    for i in range(len(s) - 1):
        for k in range(segments):
            a, b = i * segments + k, i * segments + (k + 1) % segments
            tris += [[a, b, b + segments], [a, b + segments, a + segments]]
    return verts, np.array(tris, dtype=np.uint32)


def vehicle_model(vehicle) -> VehicleModel:
    """The 3-D model of a loaded ``Vehicle`` (see the module docstring)."""
    cg = np.asarray(vehicle.mass.cg_m, dtype=np.float64)
    names = vehicle.surface_names
    parts, controls = [], []
    for surf in vehicle.aero.surfaces:
        color = {"wing": (70, 130, 200, 255), "canard": (90, 170, 110, 255),
                 "fin": (200, 140, 60, 255)}.get(surf.kind.value, (160, 160, 160, 255))
        for side in ((1, -1) if surf.mirrored else (0,)):
            part, ctrls = _surface_parts(surf, side, cg, names, color, (220, 60, 60, 255))
            parts.append(part)
            controls += ctrls
    if vehicle.aero.body is not None:
        parts.append(_body_part(vehicle.aero.body, cg))
    every = np.concatenate([p.vertices_m for p in parts]
                           + [c.vertices_m + c.hinge_point_m for c in controls])
    discs, tubes, centres, axes = [], [], [], []
    for prop in vehicle.aero.propellers:
        centre = np.asarray(prop.position_m, dtype=np.float64) - cg
        axis = np.asarray(prop.axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
        R, r_hub = prop.radius_m, prop.hub_radius_m
        verts, tris = _tube(centre, axis, np.zeros(2), np.array([r_hub, R]), _DISC_SEGMENTS)
        discs.append(MeshPart(f"{prop.name}_disc", verts, tris, (230, 230, 230, 110)))
        length = max(float(centre @ axis - np.min(every @ axis)), R)
        s = np.linspace(0.0, length, _TUBE_STATIONS)
        k_d = development_factor(s, R)
        r_edge = contracted_radii(np.array([r_hub, R]), np.ones(2), np.zeros_like(s),
                                  k_d).r_prime_m[:, -1]
        verts, tris = _tube(centre, -axis, s, r_edge, _DISC_SEGMENTS)
        tubes.append(MeshPart(f"{prop.name}_slipstream", verts, tris, (120, 200, 255, 60)))
        centres.append(centre)
        axes.append(axis)
    extent = float(np.max(np.ptp(every, axis=0))) if len(every) else 1.0
    return VehicleModel(vehicle.name, tuple(parts), tuple(controls), tuple(discs), tuple(tubes),
                        np.array(centres).reshape(-1, 3), np.array(axes).reshape(-1, 3), extent)


# --------------------------------------------------------------------------- thrust
_PROPELLER_TABLE_VARS = ("prop_", "rate_d", "control_d")  # + the coordinates


class PropellerThrust:
    """Each propeller's own force (body FRD, N) along a flight log, from an aero database's
    ``prop_force_R`` tables (``docs/database_schema.md``), read by the plant's lookup.

    One :class:`~twing_sim.database.lookup.AeroTables` per propeller (``propeller_tables``):
    the database with that propeller's force and moment as the base loads, so the lookup
    is the plant's (regimes, the blend across the V_top plane, clamping). Propeller i is
    read at its own effective throttle. The flight condition comes from the logged velocity,
    wind and attitude (body air velocity R^T (v - wind)). Rates, differential-throttle and
    control-surface effects on the propeller loads (the database has none) and the density
    ratio are left out: the replay's thrust arrows are the table's values at the file's
    density, the aero-force arrow is the plant's.
    """

    def __init__(self, database_path) -> None:
        import xarray as xr  # noqa: PLC0415

        try:
            ds = xr.open_dataset(database_path, engine="h5netcdf")
        except Exception as exc:
            raise ValueError(f"{database_path}: not a readable NetCDF aero database "
                             f"({exc})") from exc
        with ds:
            ds = ds.drop_vars([v for v in ds.data_vars if not v.startswith(_PROPELLER_TABLE_VARS)])
            for name in ds.data_vars:  # the tables it reads, once from the file
                if name.startswith("prop_"):
                    ds[name] = ds[name].load()
            self.propellers = tuple(str(p) for p in ds["propeller"].values)
            self.tables = tuple(propeller_tables(ds, p, source=str(database_path))
                                for p in self.propellers)

    def force_body_N(self, velocity_ned_mps, wind_ned_mps, quat_body_to_ned_wxyz,
                     throttle_effective) -> np.ndarray:
        """(steps, 3), (steps, 3), (steps, 4), (steps, n_prop) -> (steps, n_prop, 3)."""
        from twing_sim.plant.quaternion import quat_rotate_inverse  # noqa: PLC0415

        air = quat_rotate_inverse(quat_body_to_ned_wxyz,
                                  np.asarray(velocity_ned_mps) - np.asarray(wind_ned_mps))
        air = np.ascontiguousarray(air, dtype=np.float64).reshape(-1, 3)
        thr = np.asarray(throttle_effective, dtype=np.float64)
        if thr.ndim != 2 or thr.shape != (len(air), len(self.propellers)):
            raise ValueError(f"throttle_effective must be ({len(air)}, {len(self.propellers)}) "
                             f"(steps, the database's propellers {self.propellers}), got "
                             f"{thr.shape}")
        out = np.zeros((len(air), len(self.propellers), 3))
        omega = np.zeros((len(air), 3))
        for i, tables in enumerate(self.tables):
            out[:, i] = tables.forces(air, omega, thr[:, i:i + 1],
                                      np.zeros((len(air), len(tables.controls))),
                                      density_kgpm3=tables.density_kgpm3).force_body_N
        return out


def propeller_tables(ds, propeller: str, source: str = "<dataset>"):
    """An ``AeroTables`` of one propeller's own loads: the database ``ds`` (an
    ``xarray.Dataset`` in the schema) restricted to ``propeller``, its ``prop_force_R`` and
    ``prop_moment_R`` as the base loads, the rate and control terms zero (one control kept,
    as the schema needs one). Its ``forces`` at the propeller's throttle, zero rates and
    deflections, the file's density, is the propeller's force; ``rpm`` and ``power_W``
    are the database's for that propeller."""
    import xarray as xr  # noqa: PLC0415

    from twing_sim.database.lookup import REGIMES, AeroTables  # noqa: PLC0415

    one = ds.sel(propeller=[propeller]).isel(control=[0])
    loads = {}
    for reg in REGIMES:
        loads[f"force_viscous_{reg}"] = one[f"prop_force_{reg}"].isel(propeller=0, drop=True)
        loads[f"moment_viscous_{reg}"] = one[f"prop_moment_{reg}"].isel(propeller=0, drop=True)
        for name in ("rate_dforce", "rate_dmoment", "control_dforce", "control_dmoment"):
            var = one[f"{name}_{reg}"]  # zeros of its shape (its values are never read)
            loads[f"{name}_{reg}"] = xr.Variable(var.dims, np.zeros(var.shape))
    return AeroTables.from_dataset(one.assign(loads), source=f"{source} ({propeller})")
