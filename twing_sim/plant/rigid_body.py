"""6-DOF rigid-body equations of motion (earth NED, body FRD) and a fixed-step RK4, batched.

State of one vehicle: 13 float64, laid out as ``position_ned_m`` [3], ``velocity_ned_mps``
[3], ``quat_body_to_ned_wxyz`` [4] (scalar first, rotates body vectors into NED) and
``omega_body_radps`` [3] (body rates p, q, r); see the layout constants ``POS``, ``VEL``,
``QUAT``, ``OMEGA`` (slices) and ``I_POS``, ``I_VEL``, ``I_QUAT``, ``I_OMEGA`` (offsets, for
compiled code). A batch is an (N, 13) C-contiguous array; N = 1 takes the same code path.

Equations (flat, non-rotating earth; moments about the CG, inertia J about the CG in body
axes, full 3x3, its inverse precomputed)::

    d(position)/dt = velocity
    m d(velocity)/dt = R(q) F_body + m g_ned,          g_ned = (0, 0, 9.80665) m/s^2
    dq/dt = 0.5 q ⊗ (0, ω)
    J dω/dt = M_body - ω × (J ω + h_rotors)

``h_rotors`` (N, 3) is the spinning propellers' angular momentum in body axes (N m s),
h = Σ_p I_p Ω_p s_p a_p (I_p rotating inertia, Ω_p = 2π rpm/60, s_p the rotation sign
``Rotation.sign``, a_p the unit thrust axis), an input: the gyroscopic term. The power units
own the rotating inertia (``twing_sim.plant.engine``: ``estimate_rotor_inertia_kgm2``,
``rotor_momentum_body``). Spin-up reaction: while a rotor accelerates the body feels
-dh/dt = -Σ I_p dΩ_p/dt s_p a_p, an optional moment (``engine.rotor_spinup_moment_body``) the
caller adds to ``moment`` (with quasi-steady rpm from the aero database, dΩ/dt is the rpm
change over the last step). The rotors' mass is part of J (an axisymmetric rotor's inertia
does not change as it turns).

Integration: classical RK4 with force, moment and h held constant over the step
(``rk4_step``); the quaternion is renormalised after each step. RK4 is exact (to rounding)
for states that are polynomials of degree <= 4 in t, e.g. free fall and ballistic arcs.

The simulator pattern (forces that depend on the stage state): inside its own compiled step,
evaluate the four stages itself with the same building blocks::

    derivatives(x, F1, M1, h, p, k1)          # F1, M1 from x (aero lookup at stage 1)
    rk4_stage(x, k1, 0.5 * dt, xs)            # xs = x + dt/2 k1
    derivatives(xs, F2, M2, h, p, k2)         # F2, M2 from xs ...
    rk4_stage(x, k2, 0.5 * dt, xs); derivatives(xs, F3, M3, h, p, k3)
    rk4_stage(x, k3, dt, xs);       derivatives(xs, F4, M4, h, p, k4)
    rk4_combine(x, k1, k2, k3, k4, dt, x_new); normalize_quaternions(x_new, I_QUAT)

or hand a batched compiled derivative ``f(t, x, args, out)`` to ``make_rk4_step`` (numba
dispatchers are first-class in compiled code), which builds exactly that loop. Both give
results identical to ``rk4_step`` bit for bit when the forces are constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba as nb
import numpy as np

from aero.kernel_cache import JIT
from twing_sim.database.borrow import INNER
from twing_sim.plant.quaternion import quat_to_matrix, rotation_entries

__all__ = [
    "G0_MPS2", "I_OMEGA", "I_POS", "I_QUAT", "I_VEL", "OMEGA", "POS", "QUAT", "STATE_SIZE",
    "VEL", "BodyLoads", "RigidBodyKernel", "RigidBodyParams", "angular_momentum_ned",
    "derivatives", "kinetic_energy_J", "make_rk4_step", "normalize_quaternions", "pack_state",
    "rk4_combine", "rk4_stage", "rk4_step", "rk4_step_into", "state_derivative", "step",
]

STATE_SIZE = 13
I_POS, I_VEL, I_QUAT, I_OMEGA = 0, 3, 6, 10
POS = slice(I_POS, I_POS + 3)
VEL = slice(I_VEL, I_VEL + 3)
QUAT = slice(I_QUAT, I_QUAT + 4)
OMEGA = slice(I_OMEGA, I_OMEGA + 3)

G0_MPS2 = 9.80665  # standard gravity (ISO 80000-3)


class RigidBodyKernel(NamedTuple):
    """``RigidBodyParams`` as the compiled kernels take it (``RigidBodyParams.kernel_args``)."""

    mass_kg: float
    inertia_kgm2: np.ndarray  # (3, 3) body, about the CG
    inertia_inv_per_kgm2: np.ndarray  # (3, 3)
    gravity_ned_mps2: np.ndarray  # (3,)


class BodyLoads(NamedTuple):
    """External loads of N vehicles held over an RK4 stage, (N, 3) each, body axes."""

    force_body_N: np.ndarray
    moment_body_Nm: np.ndarray  # about the CG
    rotor_momentum_body_Nms: np.ndarray  # spinning rotors' angular momentum h


def _readonly(a, shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True, order="C")
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ValueError(f"RigidBodyParams.{name}: expected finite values of shape {shape}, "
                         f"got {a.tolist()!r}")
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class RigidBodyParams:
    """Mass, inertia tensor about the CG (body FRD, full 3x3) and gravity (NED), SI.
    ``inertia_inv_per_kgm2`` = J^-1 is derived, not a constructor argument."""

    mass_kg: float
    inertia_kgm2: np.ndarray
    gravity_ned_mps2: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, G0_MPS2]))
    inertia_inv_per_kgm2: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        mass = float(self.mass_kg)
        if not (math.isfinite(mass) and mass > 0.0):
            raise ValueError(f"RigidBodyParams.mass_kg: expected > 0, got {self.mass_kg!r}")
        inertia = _readonly(self.inertia_kgm2, (3, 3), "inertia_kgm2")
        if not np.allclose(inertia, inertia.T, rtol=1e-12, atol=0.0) \
                or np.linalg.eigvalsh(inertia)[0] <= 0.0:
            raise ValueError("RigidBodyParams.inertia_kgm2: expected a symmetric positive "
                             f"definite 3x3 tensor, got {inertia.tolist()}")
        for name, value in (("mass_kg", mass), ("inertia_kgm2", inertia),
                            ("gravity_ned_mps2",
                             _readonly(self.gravity_ned_mps2, (3,), "gravity_ned_mps2")),
                            ("inertia_inv_per_kgm2",
                             _readonly(np.linalg.inv(inertia), (3, 3), "inertia_inv"))):
            object.__setattr__(self, name, value)

    @classmethod
    def from_vehicle(cls, vehicle, *, gravity_mps2: float = G0_MPS2) -> RigidBodyParams:
        """From a loaded ``Vehicle``: mass and inertia tensor about the CG."""
        return cls(mass_kg=vehicle.mass.mass_kg, inertia_kgm2=vehicle.mass.inertia_matrix,
                   gravity_ned_mps2=np.array([0.0, 0.0, gravity_mps2]))

    def kernel_args(self) -> RigidBodyKernel:
        """The ``params`` record of ``derivatives``, ``rk4_step`` and ``rk4_step_into``."""
        return RigidBodyKernel(self.mass_kg, self.inertia_kgm2, self.inertia_inv_per_kgm2,
                               self.gravity_ned_mps2)


# --------------------------------------------------------------------------- kernels
@nb.njit(**INNER)
def _derivative_row(x, i, loads, params, out):
    """out[i] = f(x[i]) for one vehicle (scalar code, no temporaries); ``loads`` a
    ``BodyLoads``, ``params`` a ``RigidBodyKernel``."""
    force, moment, h = loads.force_body_N, loads.moment_body_Nm, loads.rotor_momentum_body_Nms
    jm, ji, g = params.inertia_kgm2, params.inertia_inv_per_kgm2, params.gravity_ned_mps2
    qw, qx, qy, qz = x[i, 6], x[i, 7], x[i, 8], x[i, 9]
    p, q, r = x[i, 10], x[i, 11], x[i, 12]
    fx, fy, fz = force[i, 0], force[i, 1], force[i, 2]
    out[i, 0], out[i, 1], out[i, 2] = x[i, 3], x[i, 4], x[i, 5]
    # R(q) F / m + g (R of the unit quaternion; stage quaternions are unit to O(dt^5))
    inv_m = 1.0 / params.mass_kg
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(qw, qx, qy, qz)
    out[i, 3] = (r00 * fx + r01 * fy + r02 * fz) * inv_m + g[0]
    out[i, 4] = (r10 * fx + r11 * fy + r12 * fz) * inv_m + g[1]
    out[i, 5] = (r20 * fx + r21 * fy + r22 * fz) * inv_m + g[2]
    # dq/dt = 0.5 q ⊗ (0, ω)
    out[i, 6] = -0.5 * (qx * p + qy * q + qz * r)
    out[i, 7] = 0.5 * (qw * p + qy * r - qz * q)
    out[i, 8] = 0.5 * (qw * q + qz * p - qx * r)
    out[i, 9] = 0.5 * (qw * r + qx * q - qy * p)
    # J dω/dt = M - ω × (J ω + h)
    hx = jm[0, 0] * p + jm[0, 1] * q + jm[0, 2] * r + h[i, 0]
    hy = jm[1, 0] * p + jm[1, 1] * q + jm[1, 2] * r + h[i, 1]
    hz = jm[2, 0] * p + jm[2, 1] * q + jm[2, 2] * r + h[i, 2]
    tx = moment[i, 0] - (q * hz - r * hy)
    ty = moment[i, 1] - (r * hx - p * hz)
    tz = moment[i, 2] - (p * hy - q * hx)
    out[i, 10] = ji[0, 0] * tx + ji[0, 1] * ty + ji[0, 2] * tz
    out[i, 11] = ji[1, 0] * tx + ji[1, 1] * ty + ji[1, 2] * tz
    out[i, 12] = ji[2, 0] * tx + ji[2, 1] * ty + ji[2, 2] * tz


@nb.njit(**INNER)
def _stage_row(x, k, a, i, out):
    for j in range(x.shape[1]):
        out[i, j] = x[i, j] + a * k[i, j]


@nb.njit(**INNER)
def _combine_row(x, k1, k2, k3, k4, dt, i, out):
    c = dt / 6.0
    for j in range(x.shape[1]):
        out[i, j] = x[i, j] + c * (k1[i, j] + 2.0 * k2[i, j] + 2.0 * k3[i, j] + k4[i, j])


@nb.njit(**INNER)
def _normalize_row(x, i, offset):
    w, a, b, c = x[i, offset], x[i, offset + 1], x[i, offset + 2], x[i, offset + 3]
    s = 1.0 / math.sqrt(w * w + a * a + b * b + c * c)
    x[i, offset] = w * s
    x[i, offset + 1] = a * s
    x[i, offset + 2] = b * s
    x[i, offset + 3] = c * s


@nb.njit(**JIT)
def normalize_quaternions(x, offset):
    """Renormalise, in place, the quaternion stored at columns offset..offset+3 of each row."""
    for i in range(x.shape[0]):
        _normalize_row(x, i, offset)
    return x


@nb.njit(**JIT)
def derivatives(state, force, moment, rotor_momentum, params, out):
    """d(state)/dt (N, 13) into ``out``; force (N, 3) body N, moment (N, 3) body N m about
    the CG, rotor_momentum (N, 3) body N m s; ``params`` a ``RigidBodyKernel``
    (``RigidBodyParams.kernel_args()``)."""
    loads = BodyLoads(force, moment, rotor_momentum)
    for i in range(state.shape[0]):
        _derivative_row(state, i, loads, params, out)
    return out


@nb.njit(**JIT)
def rk4_stage(x, k, a, out):
    """out = x + a k (all rows): the state at which an RK4 stage is evaluated."""
    for i in range(x.shape[0]):
        _stage_row(x, k, a, i, out)
    return out


@nb.njit(**JIT)
def rk4_combine(x, k1, k2, k3, k4, dt, out):
    """out = x + dt/6 (k1 + 2 k2 + 2 k3 + k4) (all rows; ``out`` may be ``x``)."""
    for i in range(x.shape[0]):
        _combine_row(x, k1, k2, k3, k4, dt, i, out)
    return out


@nb.njit(**JIT)
def rk4_step_into(state, dt, force, moment, rotor_momentum, params, out):
    """One RK4 step of ``dt`` s with force, moment and rotor momentum held constant; the
    result (quaternion renormalised) goes to ``out`` (N, 13), which may be ``state``."""
    loads = BodyLoads(force, moment, rotor_momentum)
    n = state.shape[0]
    k1 = np.empty((n, STATE_SIZE))
    k2 = np.empty((n, STATE_SIZE))
    k3 = np.empty((n, STATE_SIZE))
    k4 = np.empty((n, STATE_SIZE))
    xs = np.empty((n, STATE_SIZE))
    half = 0.5 * dt
    for i in range(n):
        _derivative_row(state, i, loads, params, k1)
        _stage_row(state, k1, half, i, xs)
        _derivative_row(xs, i, loads, params, k2)
        _stage_row(state, k2, half, i, xs)
        _derivative_row(xs, i, loads, params, k3)
        _stage_row(state, k3, dt, i, xs)
        _derivative_row(xs, i, loads, params, k4)
        _combine_row(state, k1, k2, k3, k4, dt, i, out)
        _normalize_row(out, i, np.int64(I_QUAT))  # not a literal: one compile of it
    return out


@nb.njit(**JIT)
def rk4_step(state, dt, force, moment, rotor_momentum, params):
    """``rk4_step_into`` into a new (N, 13) array."""
    return rk4_step_into(state, dt, force, moment, rotor_momentum, params,
                         np.empty((state.shape[0], STATE_SIZE)))


def make_rk4_step(derivative, quat_offset: int = I_QUAT):
    """A compiled RK4 ``step(t, x, dt, args, out) -> out`` for any batched compiled
    derivative ``derivative(t, x (N, n), args, out (N, n))`` (``args``: any tuple, e.g. the
    aero tables, commands and parameters). The quaternion at ``quat_offset`` (-1: none) is
    renormalised after the step; ``out`` may be ``x``. Compiled at first call (not cached on
    disk: it closes over ``derivative``)."""

    @nb.njit
    def step_generic(t, x, dt, args, out):
        shape = x.shape
        k1 = np.empty(shape)
        k2 = np.empty(shape)
        k3 = np.empty(shape)
        k4 = np.empty(shape)
        xs = np.empty(shape)
        half = 0.5 * dt
        derivative(t, x, args, k1)
        rk4_stage(x, k1, half, xs)
        derivative(t + half, xs, args, k2)
        rk4_stage(x, k2, half, xs)
        derivative(t + half, xs, args, k3)
        rk4_stage(x, k3, dt, xs)
        derivative(t + dt, xs, args, k4)
        rk4_combine(x, k1, k2, k3, k4, dt, out)
        if quat_offset >= 0:
            normalize_quaternions(out, quat_offset)
        return out

    return step_generic


# --------------------------------------------------------------------------- Python wrappers
def _rows(a, width: int, n: int, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.shape[-1:] != (width,) or a.ndim > 2:
        raise ValueError(f"{name}: expected shape ({width},) or (N, {width}), got {a.shape}")
    return np.array(np.broadcast_to(a.reshape(-1, width), (n, width)))


def _batch(state) -> tuple[np.ndarray, bool]:
    s = np.asarray(state, dtype=np.float64)
    if s.shape[-1:] != (STATE_SIZE,) or s.ndim > 2:
        raise ValueError(f"state: expected shape (13,) or (N, 13), got {s.shape}")
    return np.array(s.reshape(-1, STATE_SIZE)), s.ndim == 1


def pack_state(position_ned_m, velocity_ned_mps, quat_body_to_ned_wxyz,
               omega_body_radps) -> np.ndarray:
    """(13,) state from 1-D parts, or (N, 13) if any part has a leading axis (broadcast)."""
    parts = [np.asarray(a, dtype=np.float64) for a in (position_ned_m, velocity_ned_mps,
                                                        quat_body_to_ned_wxyz,
                                                        omega_body_radps)]
    n = max(1 if a.ndim == 1 else a.shape[0] for a in parts)
    out = np.empty((n, STATE_SIZE))
    for sl, a in zip((POS, VEL, QUAT, OMEGA), parts, strict=True):
        out[:, sl] = a
    return out[0] if all(a.ndim == 1 for a in parts) else out


def _inputs(state, force, moment, params, rotor_momentum):
    x, single = _batch(state)
    n = len(x)
    f = _rows(force, 3, n, "force_body_N")
    m = _rows(moment, 3, n, "moment_body_Nm")
    h = _rows(np.zeros(3) if rotor_momentum is None else rotor_momentum, 3, n,
              "rotor_momentum_body_Nms")
    return x, single, f, m, h, params.kernel_args()


def state_derivative(state, force_body_N, moment_body_Nm, params: RigidBodyParams,
                     rotor_momentum_body_Nms=None) -> np.ndarray:
    """d(state)/dt, shaped like ``state``."""
    x, single, f, m, h, args = _inputs(state, force_body_N, moment_body_Nm, params,
                                       rotor_momentum_body_Nms)
    out = derivatives(x, f, m, h, args, np.empty_like(x))
    return out[0] if single else out


def step(state, dt: float, force_body_N, moment_body_Nm, params: RigidBodyParams,
         rotor_momentum_body_Nms=None) -> np.ndarray:
    """One RK4 step (``rk4_step``) of a (13,) or (N, 13) state; inputs broadcast over N."""
    x, single, f, m, h, args = _inputs(state, force_body_N, moment_body_Nm, params,
                                       rotor_momentum_body_Nms)
    out = rk4_step(x, float(dt), f, m, h, args)
    return out[0] if single else out


def kinetic_energy_J(state, params: RigidBodyParams) -> np.ndarray:
    """0.5 m |v|^2 + 0.5 ω·J ω (rotors excluded), per vehicle (scalar for a (13,) state)."""
    s = np.asarray(state, dtype=np.float64)
    v, w = s[..., VEL], s[..., OMEGA]
    jw = w @ params.inertia_kgm2.T
    return 0.5 * params.mass_kg * np.sum(v * v, axis=-1) + 0.5 * np.sum(w * jw, axis=-1)


def angular_momentum_ned(state, params: RigidBodyParams,
                         rotor_momentum_body_Nms=None) -> np.ndarray:
    """R(q) (J ω + h) in NED, N m s, about the CG."""
    s = np.asarray(state, dtype=np.float64)
    hb = s[..., OMEGA] @ params.inertia_kgm2.T
    if rotor_momentum_body_Nms is not None:
        hb = hb + np.asarray(rotor_momentum_body_Nms, dtype=np.float64)
    return np.einsum("...ij,...j->...i", quat_to_matrix(s[..., QUAT]), hb)
