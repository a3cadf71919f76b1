"""Ground contact: spring-damper feet with regularised Coulomb friction on a flat ground plane.

The ground is the plane z_ned = ``ground_z_ned_m`` (NED, z down; 0 by default, the NED origin's
altitude). Foot j sits at ``foot_position_body_m[j]`` relative to the CG (body FRD; the vehicle
file gives it from the reference point, :meth:`GroundParams.from_vehicle` subtracts the CG).
With R the body-to-NED rotation of ``quat_body_to_ned_wxyz`` and the state of the CG:

* foot position p = x_cg + R r, velocity v = v_cg + R (omega x r) (NED);
* penetration d = p_z - ground_z (> 0 below the ground), rate d' = v_z;
* normal force N = max(k d + c d', 0) for d > 0, else 0 (the ground never pulls);
* friction (horizontal, opposing the foot's sliding velocity v_t = (v_x, v_y)):
  F_t = -mu N tanh(|v_t| / v_s) v_t / |v_t|, so |F_t| <= mu N, with the full mu N once the
  foot slides faster than a few v_s. This regularised Coulomb law has no true sticking: below
  v_s it is a viscous damper mu N / v_s, so a foot loaded sideways by F creeps at
  v_s atanh(F / (mu N)). It is also stiff: with an explicit integrator of step dt it needs
  roughly mu g dt (1 + m r^2 / I) <= 2.8 v_s (RK4; r the foot's lever arm, I the tipping
  inertia) - for the demonstrator (m = 29.48 kg, r = 0.614 m, I = 1.84 kg m^2, mu = 0.6)
  that is v_s >= 15 dt m/s^2: the default v_s = 0.02 m/s suits steps up to about 1.3 ms
  (checked: RK4 at 1.3 ms settles; at 2 and 4 ms the feet chatter at mm/s to cm/s, bounded
  by |F_t| <= mu N); raise ``slip_speed_mps`` or sub-step the contact for longer steps
  (:meth:`GroundParams.rk4_stable_step_s`; the Simulator sub-steps a vehicle near the ground);
* force on the vehicle F = (F_t, -N) NED per foot; the kernel returns the total force and the
  moment about the CG, sum r x (R^T F), in body axes, and each foot's NED force.

Static check for the demonstrator on its four feet: deflection m g / (4 k) = 29.48 * 9.80665 /
(4 * 5000) = 14.45 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from aero.kernel_cache import JIT, JIT_INNER
from twing_sim.database.borrow import INNER, NO_NRT
from twing_sim.plant.quaternion import rotation_entries

__all__ = ["BodyMotion", "ContactForces", "GroundKernel", "GroundParams", "contact_row",
           "ground_contact", "ground_contact_kernel", "rotation_body_to_ned"]


class ContactForces(NamedTuple):
    """Ground reaction: total force and moment about the CG in body axes, per-foot NED force."""

    force_body_N: np.ndarray
    moment_body_Nm: np.ndarray
    foot_force_ned_N: np.ndarray


class GroundKernel(NamedTuple):
    """``GroundParams`` as the compiled kernels take it (``GroundParams.kernel_args``)."""

    foot_position_body_m: np.ndarray  # (F, 3) from the CG
    stiffness_Npm: np.ndarray  # (F,)
    damping_Nspm: np.ndarray  # (F,)
    friction_coefficient: np.ndarray  # (F,)
    ground_z_ned_m: float
    slip_speed_mps: float


class BodyMotion(NamedTuple):
    """What the contact of one vehicle depends on, as scalars: CG NED z (m), NED velocity
    (m/s), quaternion body to NED (wxyz), body rates (rad/s)."""

    z_ned_m: float
    vn: float
    ve: float
    vd: float
    qw: float
    qx: float
    qy: float
    qz: float
    p: float
    q: float
    r: float


@dataclass(frozen=True)
class GroundParams:
    """Feet (F of them): positions from the CG (F, 3) body FRD, stiffness, damping and friction
    coefficient (F,); the ground plane's NED z and the friction regularisation speed."""

    foot_position_body_m: np.ndarray
    stiffness_Npm: np.ndarray
    damping_Nspm: np.ndarray
    friction_coefficient: np.ndarray
    ground_z_ned_m: float = 0.0
    slip_speed_mps: float = 0.02

    def __post_init__(self) -> None:
        f = self.foot_position_body_m.shape[0] if self.foot_position_body_m.ndim == 2 else -1
        for name, shape in (("foot_position_body_m", (f, 3)), ("stiffness_Npm", (f,)),
                            ("damping_Nspm", (f,)), ("friction_coefficient", (f,))):
            a = getattr(self, name)
            if a.shape != shape or a.dtype != np.float64 or not np.all(np.isfinite(a)):
                raise ValueError(f"GroundParams.{name}: shape {a.shape} {a.dtype}, expected "
                                 f"finite {shape} float64")
        if np.any(self.stiffness_Npm <= 0) or np.any(self.damping_Nspm < 0) \
                or np.any(self.friction_coefficient < 0):
            raise ValueError("GroundParams: stiffness must be > 0, damping and friction >= 0")
        if not (self.slip_speed_mps > 0.0 and math.isfinite(self.ground_z_ned_m)):
            raise ValueError(f"GroundParams: slip_speed_mps = {self.slip_speed_mps!r} must be "
                             f"> 0, ground_z_ned_m = {self.ground_z_ned_m!r} finite")

    @property
    def n_feet(self) -> int:
        return self.foot_position_body_m.shape[0]

    def kernel_args(self) -> GroundKernel:
        """The ``ground`` record of ``ground_contact_kernel`` and ``contact_row``."""
        return GroundKernel(self.foot_position_body_m, self.stiffness_Npm, self.damping_Nspm,
                            self.friction_coefficient, float(self.ground_z_ned_m),
                            float(self.slip_speed_mps))

    def rk4_stable_step_s(self, mass_kg: float, inertia_kgm2: np.ndarray,
                          gravity_mps2: float) -> float:
        """Longest RK4 step (s) with stable friction standing on the tail (module docstring):
        2.8 v_s / (mu g (1 + m r^2 / I)), r the largest foot offset along body x from the CG
        (the lever arm of the friction forces), I the smallest of the inertias about body y
        and z (the tipping axes). 1.35 ms for the demonstrator at the default v_s."""
        r = float(np.max(np.abs(self.foot_position_body_m[:, 0])))
        inertia = float(min(inertia_kgm2[1, 1], inertia_kgm2[2, 2]))
        mu = float(np.max(self.friction_coefficient))
        if mu == 0.0:
            return math.inf
        return 2.8 * self.slip_speed_mps / (mu * gravity_mps2 * (1.0 + mass_kg * r * r / inertia))

    @classmethod
    def from_vehicle(cls, vehicle, ground_z_ned_m: float = 0.0,
                     slip_speed_mps: float = 0.02) -> GroundParams:
        """The vehicle's ``contact_points`` (positions made relative to its CG)."""
        cps = vehicle.contact_points
        cg = np.asarray(vehicle.mass.cg_m, dtype=float)
        pos = np.array([c.position_m for c in cps], dtype=float).reshape(-1, 3) - cg
        return cls(pos, np.array([c.stiffness_Npm for c in cps], dtype=float),
                   np.array([c.damping_Nspm for c in cps], dtype=float),
                   np.array([c.friction_coefficient for c in cps], dtype=float),
                   float(ground_z_ned_m), float(slip_speed_mps))


@numba.njit(**JIT_INNER)
def rotation_body_to_ned(q: np.ndarray, r: np.ndarray) -> None:
    """Rotation matrix R (3, 3) of a scalar-first quaternion (normalised here): v_ned = R v_b."""
    _rotation(q[0], q[1], q[2], q[3], r)


@numba.njit(**NO_NRT)
def _rotation(qw: float, qx: float, qy: float, qz: float, r: np.ndarray) -> None:
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    r[0, 0], r[0, 1], r[0, 2], r[1, 0], r[1, 1], r[1, 2], r[2, 0], r[2, 1], r[2, 2] = \
        rotation_entries(qw / n, qx / n, qy / n, qz / n)


@numba.njit(**JIT)
def ground_contact_kernel(pos: np.ndarray, vel: np.ndarray, quat: np.ndarray,
                          omega: np.ndarray, ground: GroundKernel, out: ContactForces) -> None:
    """Contact of N vehicles (CG position / velocity (N, 3) NED, quaternion (N, 4), body rates
    (N, 3)) on the feet of ``ground``; writes ``out`` ((N, 3), (N, 3), (N, F, 3))."""
    r = np.empty((3, 3))
    for i in range(pos.shape[0]):
        body = BodyMotion(pos[i, 2], vel[i, 0], vel[i, 1], vel[i, 2], quat[i, 0], quat[i, 1],
                          quat[i, 2], quat[i, 3], omega[i, 0], omega[i, 1], omega[i, 2])
        contact_row(body, ground, r, i, out)


@numba.njit(**INNER)
def contact_row(body: BodyMotion, ground: GroundKernel, r: np.ndarray, i: int,
                out: ContactForces) -> None:
    """``ground_contact_kernel`` for one vehicle (``body``), writing row i of ``out``; ``r``
    (3, 3) is scratch."""
    feet, k, c, mu = ground.foot_position_body_m, ground.stiffness_Npm, ground.damping_Nspm, \
        ground.friction_coefficient
    ground_z, v_slip = ground.ground_z_ned_m, ground.slip_speed_mps
    force_body, moment_body, foot_force_ned = out.force_body_N, out.moment_body_Nm, \
        out.foot_force_ned_N
    pz_cg, vn, ve, vd = body.z_ned_m, body.vn, body.ve, body.vd
    wp, wq, wr = body.p, body.q, body.r
    _rotation(body.qw, body.qx, body.qy, body.qz, r)
    fx = fy = fz = mx = my = mz = 0.0
    for j in range(feet.shape[0]):
        bx, by, bz = feet[j, 0], feet[j, 1], feet[j, 2]
        pz = pz_cg + r[2, 0] * bx + r[2, 1] * by + r[2, 2] * bz
        d = pz - ground_z
        if d <= 0.0:
            foot_force_ned[i, j, 0] = 0.0
            foot_force_ned[i, j, 1] = 0.0
            foot_force_ned[i, j, 2] = 0.0
            continue
        wx = wq * bz - wr * by  # omega x r (body)
        wy = wr * bx - wp * bz
        wz = wp * by - wq * bx
        vx = vn + r[0, 0] * wx + r[0, 1] * wy + r[0, 2] * wz
        vy = ve + r[1, 0] * wx + r[1, 1] * wy + r[1, 2] * wz
        vz = vd + r[2, 0] * wx + r[2, 1] * wy + r[2, 2] * wz
        normal = max(k[j] * d + c[j] * vz, 0.0)
        vt = math.hypot(vx, vy)
        scale = mu[j] * normal * math.tanh(vt / v_slip) / vt if vt > 0.0 else 0.0
        f0, f1, f2 = -scale * vx, -scale * vy, -normal
        foot_force_ned[i, j, 0] = f0
        foot_force_ned[i, j, 1] = f1
        foot_force_ned[i, j, 2] = f2
        gx = r[0, 0] * f0 + r[1, 0] * f1 + r[2, 0] * f2  # R^T F (body)
        gy = r[0, 1] * f0 + r[1, 1] * f1 + r[2, 1] * f2
        gz = r[0, 2] * f0 + r[1, 2] * f1 + r[2, 2] * f2
        fx += gx
        fy += gy
        fz += gz
        mx += by * gz - bz * gy
        my += bz * gx - bx * gz
        mz += bx * gy - by * gx
    force_body[i, 0] = fx
    force_body[i, 1] = fy
    force_body[i, 2] = fz
    moment_body[i, 0] = mx
    moment_body[i, 1] = my
    moment_body[i, 2] = mz


def ground_contact(params: GroundParams, position_ned_m: np.ndarray,
                   velocity_ned_mps: np.ndarray, quat_body_to_ned_wxyz: np.ndarray,
                   omega_body_radps: np.ndarray) -> ContactForces:
    """Ground reaction of one vehicle ((3,), (4,) inputs) or a batch ((N, 3), (N, 4))."""
    single = np.ndim(position_ned_m) == 1
    pos, vel, omega = (np.ascontiguousarray(np.atleast_2d(a), dtype=float)
                       for a in (position_ned_m, velocity_ned_mps, omega_body_radps))
    quat = np.ascontiguousarray(np.atleast_2d(quat_body_to_ned_wxyz), dtype=float)
    n = pos.shape[0]
    if vel.shape != (n, 3) or omega.shape != (n, 3) or quat.shape != (n, 4):
        raise ValueError(f"ground_contact: shapes {pos.shape}, {vel.shape}, {quat.shape}, "
                         f"{omega.shape}; expected (N, 3), (N, 3), (N, 4), (N, 3)")
    force, moment = np.empty((n, 3)), np.empty((n, 3))
    feet = np.empty((n, params.n_feet, 3))
    ground_contact_kernel(pos, vel, quat, omega, params.kernel_args(),
                          ContactForces(force, moment, feet))
    if single:
        return ContactForces(force[0], moment[0], feet[0])
    return ContactForces(force, moment, feet)
