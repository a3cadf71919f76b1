"""Unit quaternions, scalar first (w, x, y, z), batched over leading axes.

Convention (docs/conventions.md): ``quat_body_to_ned_wxyz`` rotates body (FRD) vectors into NED
axes, v_ned = q ⊗ (0, v_body) ⊗ q*, i.e. v_ned = R(q) v_body with ``R = quat_to_matrix(q)``.
Composition: if q_ab takes b-vectors to a and q_bc takes c-vectors to b, q_ac = q_ab ⊗ q_bc.

Every function takes arrays of shape (..., 4) (and (..., 3) vectors, (..., 3, 3) matrices)
and broadcasts the leading axes. These are numpy functions for users, tests, controllers and
logs; compiled kernels take R(q) from ``rotation_entries`` (inlined, the same formula as
``quat_to_matrix``). (``twing_sim.plant.rigid_body.normalize_quaternions`` is the compiled
kernel for batched states.)
"""

from __future__ import annotations

import numba as nb
import numpy as np

from aero.kernel_cache import JIT

__all__ = [
    "quat_conjugate", "quat_from_axis_angle", "quat_from_matrix", "quat_multiply",
    "quat_normalize", "quat_rotate", "quat_rotate_inverse", "quat_to_matrix",
    "rotation_entries",
]


@nb.njit(**JIT, inline="always")
def rotation_entries(qw, qx, qy, qz):
    """R(q) of a unit quaternion as its 9 entries, row by row (r00, r01, r02, r10, ..., r22),
    v_ned = R v_body: the compiled form of ``quat_to_matrix`` (inlined where it is called, so
    the entries a caller does not use cost nothing)."""
    return (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz),
            2.0 * (qx * qz + qw * qy),
            2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz),
            2.0 * (qy * qz - qw * qx),
            2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx),
            1.0 - 2.0 * (qx * qx + qy * qy))


def _f(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


def quat_multiply(p, q) -> np.ndarray:
    """Hamilton product p ⊗ q (scalar first)."""
    p, q = _f(p), _f(q)
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], axis=-1)


def quat_conjugate(q) -> np.ndarray:
    """q* = (w, -x, -y, -z): the inverse of a unit quaternion."""
    q = _f(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q) -> np.ndarray:
    """q / |q|, sign kept (q and -q are the same rotation; the dynamics keep the continuous
    branch, no w >= 0 flip). Raises on a zero or non-finite quaternion."""
    q = _f(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0.0) or not np.all(np.isfinite(n)):
        raise ValueError("quat_normalize: zero or non-finite quaternion")
    return q / n


def quat_rotate(q, v) -> np.ndarray:
    """R(q) v: a body vector v expressed in the frame q rotates into (NED for the state)."""
    q, v = _f(q), _f(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_rotate_inverse(q, v) -> np.ndarray:
    """R(q)^T v: a NED vector into body axes."""
    return quat_rotate(quat_conjugate(q), v)


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix R(q) (..., 3, 3) of a unit quaternion, v_ned = R @ v_body."""
    q = _f(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[..., 0, 1] = 2.0 * (x * y - w * z)
    r[..., 0, 2] = 2.0 * (x * z + w * y)
    r[..., 1, 0] = 2.0 * (x * y + w * z)
    r[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[..., 1, 2] = 2.0 * (y * z - w * x)
    r[..., 2, 0] = 2.0 * (x * z - w * y)
    r[..., 2, 1] = 2.0 * (y * z + w * x)
    r[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return r


def quat_from_matrix(r) -> np.ndarray:
    """Unit quaternion (w >= 0) of a proper rotation matrix (Shepperd's method: the largest
    of 1 + trace, 1 + 2 R_ii - trace picks the well-conditioned formula)."""
    r = _f(r)
    if r.shape[-2:] != (3, 3):
        raise ValueError(f"quat_from_matrix: expected (..., 3, 3), got {r.shape}")
    m = r.reshape(-1, 3, 3)
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    cand = np.stack([tr, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty((m.shape[0], 4))
    # k == 0: w largest
    s = np.sqrt(np.maximum(1.0 + tr, 0.0)) * 2.0  # 4 w
    q0 = np.stack([0.25 * s, (m[:, 2, 1] - m[:, 1, 2]) / np.where(s == 0, 1, s),
                   (m[:, 0, 2] - m[:, 2, 0]) / np.where(s == 0, 1, s),
                   (m[:, 1, 0] - m[:, 0, 1]) / np.where(s == 0, 1, s)], axis=-1)
    out = [q0]
    for i in range(3):
        j, l = (i + 1) % 3, (i + 2) % 3
        si = np.sqrt(np.maximum(1.0 + m[:, i, i] - m[:, j, j] - m[:, l, l], 0.0)) * 2.0
        si = np.where(si == 0, 1.0, si)
        qi = np.empty((m.shape[0], 4))
        qi[:, 0] = (m[:, l, j] - m[:, j, l]) / si
        qi[:, 1 + i] = 0.25 * si
        qi[:, 1 + j] = (m[:, j, i] + m[:, i, j]) / si
        qi[:, 1 + l] = (m[:, l, i] + m[:, i, l]) / si
        out.append(qi)
    for c in range(4):
        sel = k == c
        q[sel] = out[c][sel]
    q = np.where(q[:, :1] < 0.0, -q, q)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q.reshape(r.shape[:-2] + (4,))


def quat_from_axis_angle(axis, angle_rad) -> np.ndarray:
    """Rotation by ``angle_rad`` (right-handed) about ``axis`` (normalised here)."""
    axis, angle = _f(axis), _f(angle_rad)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError("quat_from_axis_angle: zero axis")
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half) * np.ones_like(n), np.sin(half) * axis / n], axis=-1)
