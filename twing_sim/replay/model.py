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

import numba
import numpy as np

from aero.geometry import LiftingSurface
from aero.slipstream import contracted_radii, development_factor

__all__ = ["ControlPart", "MeshPart", "VehicleModel", "euler_zyx_deg", "ned_to_enu",
           "quat_body_to_enu_xyzw", "vehicle_model", "wxyz_to_xyzw"]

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
class PropellerThrust:
    """Each propeller's own force (body FRD, N) along a flight log, from an aero database's
    ``prop_force_R`` tables (``docs/database_schema.md``).

    Multilinear in (V, alpha, beta, throttle) of the regime the signed airspeed falls in
    (the low one up to its top speed), each axis clamped to the table; propeller i is read
    at its own effective throttle. The flight condition comes from the logged velocity,
    wind and attitude (body air velocity R^T (v - wind)). Rates, differential-throttle and
    control-surface effects on the propeller loads and the density ratio are left out: the
    replay's thrust arrows are sea-level table values, the aero-force arrow is the plant's.
    """

    def __init__(self, database_path) -> None:
        import xarray as xr  # noqa: PLC0415

        with xr.open_dataset(database_path, engine="h5netcdf") as ds:
            self.propellers = tuple(str(p) for p in ds["propeller"].values)
            self._regimes = []
            for reg in ("low", "high"):
                axes = tuple(np.asarray(ds[f"{a}_{reg}"].values, dtype=np.float64)
                             for a in ("V", "alpha", "beta", "throttle"))
                force = np.asarray(ds[f"prop_force_{reg}"].transpose(
                    "propeller", f"V_{reg}", f"alpha_{reg}", f"beta_{reg}", f"throttle_{reg}",
                    "axis").values, dtype=np.float64)
                self._regimes.append((axes, [np.ascontiguousarray(f) for f in force]))
        self.V_top_mps = float(self._regimes[0][0][0][-1])

    def force_body_N(self, velocity_ned_mps, wind_ned_mps, quat_body_to_ned_wxyz,
                     throttle_effective) -> np.ndarray:
        """(steps, 3), (steps, 3), (steps, 4), (steps, n_prop) -> (steps, n_prop, 3)."""
        from twing_sim.database.lookup import flight_condition  # noqa: PLC0415
        from twing_sim.plant.quaternion import quat_rotate_inverse  # noqa: PLC0415

        air = quat_rotate_inverse(quat_body_to_ned_wxyz,
                                  np.asarray(velocity_ned_mps) - np.asarray(wind_ned_mps))
        V, alpha, beta = flight_condition(np.ascontiguousarray(air))
        thr = np.asarray(throttle_effective, dtype=np.float64)
        if thr.shape[1] != len(self.propellers):
            raise ValueError(f"throttle_effective has {thr.shape[1]} propellers, the database "
                             f"{len(self.propellers)} ({self.propellers})")
        out = np.zeros((len(V), len(self.propellers), 3))
        for k, (axes, interps) in enumerate(self._regimes):
            rows = V <= self.V_top_mps if k == 0 else V > self.V_top_mps
            if not np.any(rows):
                continue
            pts = [np.clip(x[rows], a[0], a[-1]) for x, a in zip((V, alpha, beta), axes[:3],
                                                                  strict=True)]
            for i, table in enumerate(interps):
                t = np.clip(thr[rows, i], axes[3][0], axes[3][-1])
                out[rows, i] = multilinear4(axes, table, np.stack([*pts, t], axis=-1))
        return out


def multilinear4(axes, table: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Multilinear interpolation of ``table`` (n0, n1, n2, n3, k) on the four increasing
    ``axes`` at ``points`` (m, 4) inside them (scipy's RegularGridInterpolator "linear",
    compiled): (m, k)."""
    out = np.empty((len(points), table.shape[-1]))
    _multilinear4_kernel(*(np.ascontiguousarray(a, dtype=np.float64) for a in axes),
                         table, np.ascontiguousarray(points, dtype=np.float64), out)
    return out


@numba.njit(cache=True)
def _multilinear4_kernel(a0, a1, a2, a3, table, points, out):
    axes = (a0, a1, a2, a3)
    idx = np.empty(4, np.int64)
    frac = np.empty(4)
    for m in range(points.shape[0]):
        for d in range(4):
            ax = axes[d]
            n = ax.shape[0]
            if n == 1:
                idx[d], frac[d] = 0, 0.0
                continue
            j = min(max(np.searchsorted(ax, points[m, d], side="right") - 1, 0), n - 2)
            idx[d] = j
            frac[d] = (points[m, d] - ax[j]) / (ax[j + 1] - ax[j])
        for c in range(out.shape[1]):
            out[m, c] = 0.0
        for corner in range(16):
            w = 1.0
            i0, i1, i2, i3 = idx[0], idx[1], idx[2], idx[3]
            for d in range(4):
                bit = (corner >> d) & 1
                if axes[d].shape[0] == 1:
                    if bit:
                        w = 0.0
                    continue
                w *= frac[d] if bit else 1.0 - frac[d]
                if d == 0:
                    i0 += bit
                elif d == 1:
                    i1 += bit
                elif d == 2:
                    i2 += bit
                else:
                    i3 += bit
            if w != 0.0:
                for c in range(out.shape[1]):
                    out[m, c] += w * table[i0, i1, i2, i3, c]
