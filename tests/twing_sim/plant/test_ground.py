"""Ground contact: the demonstrator standing on its four tail feet (static deflection, weight
balance, no moment; a drop integrated with RK4 settles there), no pull, friction bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twing_sim.plant.atmosphere import G0_MPS2
from twing_sim.plant.ground import GroundParams, ground_contact

UPRIGHT = np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])  # body X up


@pytest.fixture(scope="module")
def params(twing):
    return GroundParams.from_vehicle(twing)


def _standing(params, deflection):
    """CG position so that every foot penetrates ``deflection`` when upright."""
    below = -params.foot_position_body_m[0, 0]  # feet lie 0.614 m below the CG (body -X)
    return np.array([0.0, 0.0, params.ground_z_ned_m - below + deflection])


def test_from_vehicle(twing, params):
    assert params.n_feet == 4
    assert np.allclose(params.foot_position_body_m[:, 0], -0.574 - 0.040)
    assert np.allclose(np.abs(params.foot_position_body_m[:, 1:]), [0.607, 0.30])
    assert np.all(params.stiffness_Npm == 5000.0)


def test_static_equilibrium(twing, params):
    m = twing.mass.mass_kg
    d0 = m * G0_MPS2 / (params.n_feet * params.stiffness_Npm[0])
    assert d0 == pytest.approx(0.01445, abs=1e-4)  # ~14.5 mm
    out = ground_contact(params, _standing(params, d0), np.zeros(3), UPRIGHT, np.zeros(3))
    assert np.allclose(out.force_body_N, [m * G0_MPS2, 0.0, 0.0], atol=1e-9)  # up = body +X
    assert np.allclose(out.moment_body_Nm, 0.0, atol=1e-9)
    assert np.allclose(out.foot_force_ned_N[:, 2], -m * G0_MPS2 / 4)


def _derivative(params, mass, inertia, x):
    pos, vel, q, w = x[0:3], x[3:6], x[6:10], x[10:13]
    f = ground_contact(params, pos, vel, q, w)
    qw, qv = q[0], q[1:]
    rot = _rotation(q)
    acc = np.array([0.0, 0.0, G0_MPS2]) + rot @ f.force_body_N / mass
    qdot = 0.5 * np.concatenate([[-qv @ w], qw * w + np.cross(qv, w)])
    wdot = np.linalg.solve(inertia, f.moment_body_Nm - np.cross(w, inertia @ w))
    return np.concatenate([vel, acc, qdot, wdot])


def test_drop_settles_on_the_feet_rk4(twing, params):
    """6-DOF rigid body on its feet (RK4, dt = 1 ms): dropped from 2 cm with a sideways drift,
    it settles at the static deflection, upright, stopped by friction."""
    m, inertia = twing.mass.mass_kg, twing.mass.inertia_matrix
    d0 = m * G0_MPS2 / (4 * 5000.0)
    x = np.concatenate([_standing(params, -0.02), [0.2, 0.1, 0.0], UPRIGHT, np.zeros(3)])
    dt = 1e-3
    for _ in range(2500):
        k1 = _derivative(params, m, inertia, x)
        k2 = _derivative(params, m, inertia, x + 0.5 * dt * k1)
        k3 = _derivative(params, m, inertia, x + 0.5 * dt * k2)
        k4 = _derivative(params, m, inertia, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[6:10] /= np.linalg.norm(x[6:10])
    out = ground_contact(params, x[0:3], x[3:6], x[6:10], x[10:13])
    feet_z = x[2] + 0.614  # upright: the feet lie 0.614 m below the CG
    assert feet_z == pytest.approx(d0, rel=0.01)
    assert np.linalg.norm(x[3:6]) < 1e-3 and np.linalg.norm(x[10:13]) < 1e-3
    assert abs(abs(x[6:10] @ UPRIGHT) - 1.0) < 1e-6  # still upright
    assert out.force_body_N[0] == pytest.approx(m * G0_MPS2, rel=1e-3)
    assert np.allclose(out.moment_body_Nm, 0.0, atol=0.05)


def test_no_pull(params):
    up = ground_contact(params, _standing(params, -0.01), np.zeros(3), UPRIGHT, np.zeros(3))
    assert np.all(up.foot_force_ned_N == 0.0)
    # penetrating but leaving fast: k d + c d' < 0 is clamped to zero, never a pull
    leaving = ground_contact(params, _standing(params, 0.005), np.array([0.3, 0.0, -1.0]),
                             UPRIGHT, np.zeros(3))
    assert np.all(leaving.foot_force_ned_N == 0.0)


def test_friction_opposes_sliding_and_is_bounded(params):
    d0 = 0.0145
    rng = np.random.default_rng(3)
    n = 500
    pos = np.tile(_standing(params, d0), (n, 1)) + rng.normal(0, 0.01, (n, 3))
    vel = rng.normal(0, 0.3, (n, 3)) * rng.choice([1e-3, 1.0], (n, 1))
    quat = UPRIGHT + rng.normal(0, 0.05, (n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    omega = rng.normal(0, 0.5, (n, 3))
    out = ground_contact(params, pos, vel, quat, omega)
    normal = -out.foot_force_ned_N[..., 2]
    tangential = out.foot_force_ned_N[..., :2]
    mu = params.friction_coefficient[0]
    assert np.all(normal >= 0.0) and np.any(normal > 0.0)
    assert np.all(np.linalg.norm(tangential, axis=-1) <= mu * normal * (1 + 1e-12))
    # each foot's friction is antiparallel to that foot's horizontal velocity
    for i in range(0, n, 50):
        single = ground_contact(params, pos[i], vel[i], quat[i], omega[i])
        assert np.array_equal(single.force_body_N, out.force_body_N[i])  # batch == single
        rot = _rotation(quat[i])
        for j in range(4):
            r = params.foot_position_body_m[j]
            v_foot = vel[i] + rot @ np.cross(omega[i], r)
            ft = tangential[i, j]
            if normal[i, j] > 0:
                assert ft @ v_foot[:2] <= 0.0
                assert abs(ft[0] * v_foot[1] - ft[1] * v_foot[0]) < 1e-9
    # sliding fast: the full mu N; the moment is sum r x (R^T F) in body axes
    slide = ground_contact(params, _standing(params, d0), np.array([1.0, 0.0, 0.0]), UPRIGHT,
                           np.zeros(3))
    f = slide.foot_force_ned_N
    assert np.allclose(-f[:, 0], mu * -f[:, 2], rtol=1e-9)
    rot = _rotation(UPRIGHT)
    moment = sum(np.cross(params.foot_position_body_m[j], rot.T @ f[j]) for j in range(4))
    assert np.allclose(slide.moment_body_Nm, moment, atol=1e-9)
    assert slide.force_body_N[2] < 0  # friction points south; upright, body Z points north


def _rotation(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
