"""6-DOF rigid body (twing_sim.plant.rigid_body) and quaternion helpers against closed forms.

Analytic references, all written out here:
* free fall / ballistic arc: x(t) = x0 + v0 t + (R F / m + g) t^2 / 2; RK4 integrates
  polynomials of degree <= 4 exactly, so only rounding remains;
* torque-free rigid body: kinetic energy and the NED angular momentum are invariants; a spin
  near the intermediate principal axis is unstable (tennis-racket flip), growth rate
  ω0 sqrt((I2 - I1)(I3 - I2) / (I1 I3));
* gyroscope: body J = diag(Ix, I, I), rotor momentum h along +X, constant pitch moment M
  from rest: ω_x = 0 and the body-rate equations are linear, I ω_y' = M - h ω_z,
  I ω_z' = h ω_y, so ω_z = (M/h)(1 - cos νt), ω_y = (M/h) sin νt with ν = h / I; the spin
  axis precesses (yaws) at the mean rate M / h;
* spin-up: a rotor spun up inside a free body (J ω + h conserved): J_x ω_x = -h(t).
"""

from __future__ import annotations

import numpy as np
import pytest

from twing_sim.plant import engine as E
from twing_sim.plant import quaternion as Q
from twing_sim.plant import rigid_body as rb
from twing_sim.vehicle.model import load_vehicle

G0 = 9.80665
INERTIA = np.array([[1.0, 0.05, -0.02], [0.05, 2.0, 0.03], [-0.02, 0.03, 3.0]])


def _params(inertia=INERTIA, mass=2.0, **kw) -> rb.RigidBodyParams:
    return rb.RigidBodyParams(mass_kg=mass, inertia_kgm2=inertia, **kw)


def _run(x, dt, n, force, moment, params, h=None):
    """n steps through the compiled kernel, states after each step (n + 1, N, 13)."""
    x = np.ascontiguousarray(np.atleast_2d(x), dtype=float)
    f = np.broadcast_to(np.asarray(force, float), (len(x), 3)).copy()
    m = np.broadcast_to(np.asarray(moment, float), (len(x), 3)).copy()
    hh = np.zeros((len(x), 3)) if h is None else np.broadcast_to(h, (len(x), 3)).copy()
    args = params.kernel_args()
    out = [x]
    for _ in range(n):
        x = rb.rk4_step(x, dt, f, m, hh, args)
        out.append(x)
    return np.array(out)


def test_layout_constants():
    assert rb.STATE_SIZE == 13
    idx = np.arange(13)
    assert list(idx[rb.POS]) == [0, 1, 2] and list(idx[rb.VEL]) == [3, 4, 5]
    assert list(idx[rb.QUAT]) == [6, 7, 8, 9] and list(idx[rb.OMEGA]) == [10, 11, 12]
    assert (rb.I_POS, rb.I_VEL, rb.I_QUAT, rb.I_OMEGA) == (0, 3, 6, 10)
    x = rb.pack_state([1, 2, 3], [4, 5, 6], [1, 0, 0, 0], [7, 8, 9])
    assert x.shape == (13,) and x[rb.OMEGA].tolist() == [7, 8, 9]
    assert rb.pack_state(np.zeros((5, 3)), [0, 0, 0], [1, 0, 0, 0], [0, 0, 0]).shape == (5, 13)


def test_free_fall_from_rest():
    p = _params()
    x0 = rb.pack_state([0, 0, -100.0], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0])
    x = _run(x0, 0.01, 200, [0, 0, 0], [0, 0, 0], p)[-1, 0]
    t = 2.0
    assert x[2] - (-100.0) == pytest.approx(0.5 * G0 * t * t, rel=1e-9)
    assert x[5] == pytest.approx(G0 * t, rel=1e-12)
    assert np.all(x[[0, 1, 3, 4, 10, 11, 12]] == 0.0)


def test_ballistic_arc_with_constant_body_force():
    p = _params(mass=3.0)
    q = Q.quat_from_axis_angle([0.3, -1.0, 0.4], 0.7)
    force = np.array([12.0, -4.0, 7.0])
    x0 = rb.pack_state([5.0, -2.0, -50.0], [10.0, 3.0, -20.0], q, [0, 0, 0])
    dt, n = 0.02, 150
    traj = _run(x0, dt, n, force, [0, 0, 0], p)[:, 0]
    t = dt * np.arange(n + 1)[:, None]
    acc = Q.quat_rotate(q, force) / 3.0 + np.array([0, 0, G0])
    pos = x0[rb.POS] + x0[rb.VEL] * t + 0.5 * acc * t * t
    vel = x0[rb.VEL] + acc * t
    np.testing.assert_allclose(traj[:, rb.POS], pos, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(traj[:, rb.VEL], vel, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(traj[:, rb.QUAT], np.broadcast_to(q, (n + 1, 4)), atol=1e-15)


def test_torque_free_invariants_and_unit_quaternion():
    p = _params(gravity_ned_mps2=[0.0, 0.0, 0.0])  # force free too: |v| is invariant
    x0 = rb.pack_state([0, 0, 0], [1.0, -2.0, 0.5], Q.quat_from_axis_angle([1, 2, 3], 0.4),
                       [0.3, 1.0, -0.5])
    traj = _run(x0, 1e-3, 10_000, [0, 0, 0], [0, 0, 0], p)[:, 0]
    e = rb.kinetic_energy_J(traj, p)
    h = rb.angular_momentum_ned(traj, p)
    assert np.max(np.abs(e / e[0] - 1.0)) < 1e-8
    assert np.max(np.linalg.norm(h - h[0], axis=1)) < 1e-8 * np.linalg.norm(h[0])
    assert np.max(np.abs(np.linalg.norm(traj[:, rb.QUAT], axis=1) - 1.0)) < 1e-12
    # the body really tumbles: ω moves in body axes
    assert np.ptp(traj[:, 10]) > 0.1


def test_intermediate_axis_flip():
    p = _params(gravity_ned_mps2=[0.0, 0.0, 0.0])
    moments, axes = np.linalg.eigh(INERTIA)  # ascending: axes[:, 1] is the intermediate one
    w0 = 3.0 * (axes[:, 1] + 0.01 * axes[:, 0] + 0.01 * axes[:, 2])
    x0 = rb.pack_state([0, 0, 0], [0, 0, 0], [1, 0, 0, 0], w0)
    i1, i2, i3 = moments
    growth = 3.0 * np.sqrt((i2 - i1) * (i3 - i2) / (i1 * i3))
    assert 3.0 / growth < 3.0  # ln(100)/growth ~ 2.7 s: flips well inside 10 s
    traj = _run(x0, 1e-3, 10_000, [0, 0, 0], [0, 0, 0], p)[:, 0]
    spin = traj[:, rb.OMEGA] @ axes[:, 1]
    assert spin[0] > 2.9 and spin.min() < -2.9  # the spin-axis component changes sign
    e = rb.kinetic_energy_J(traj, p)
    h = rb.angular_momentum_ned(traj, p)
    assert np.max(np.abs(e / e[0] - 1.0)) < 1e-8
    assert np.max(np.linalg.norm(h - h[0], axis=1)) < 1e-8 * np.linalg.norm(h[0])


def test_batch_equals_single_runs_bit_for_bit():
    rng = np.random.default_rng(5)
    n = 64
    p = _params()
    q = Q.quat_normalize(rng.normal(size=(n, 4)))
    x0 = rb.pack_state(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), q,
                       rng.normal(size=(n, 3)))
    f, m, h = (rng.normal(size=(n, 3)) for _ in range(3))
    batch = _run(x0, 0.004, 50, f, m, p, h)[-1]
    single = np.array([_run(x0[i], 0.004, 50, f[i], m[i], p, h[i])[-1, 0] for i in range(n)])
    assert np.array_equal(batch, single)
    # the Python wrapper and the in-place kernel are the same computation
    assert np.array_equal(rb.step(x0, 0.004, f, m, p, h), _run(x0, 0.004, 1, f, m, p, h)[-1])
    y = x0.copy()
    rb.rk4_step_into(y, 0.004, f, m, h, p.kernel_args(), y)
    assert np.array_equal(y, rb.step(x0, 0.004, f, m, p, h))


def test_derivative_terms():
    p = _params()
    q = Q.quat_from_axis_angle([0, 1, 0], 0.5)
    w = np.array([0.2, -0.4, 0.7])
    h = np.array([-3.1, 0.2, 0.4])
    x = rb.pack_state([1, 2, 3], [4, 5, 6], q, w)
    f, m = np.array([1.0, 2.0, -3.0]), np.array([0.1, -0.2, 0.3])
    d = rb.state_derivative(x, f, m, p, h)
    np.testing.assert_allclose(d[rb.POS], [4, 5, 6])
    np.testing.assert_allclose(d[rb.VEL], Q.quat_rotate(q, f) / 2.0 + [0, 0, G0], rtol=1e-14)
    np.testing.assert_allclose(d[rb.QUAT], 0.5 * Q.quat_multiply(q, np.r_[0.0, w]), atol=1e-16)
    wdot = np.linalg.solve(INERTIA, m - np.cross(w, INERTIA @ w + h))
    np.testing.assert_allclose(d[rb.OMEGA], wdot, rtol=1e-13)


def test_gyroscopic_precession():
    i_p, rpm, i_t = 0.01, 6000.0, 2.0
    p = _params(np.diag([0.5, i_t, i_t]))
    # one right-handed rotor along +X: h = I_p Ω X (engine module's kernel)
    curve = load_vehicle("twing").engines[0]
    rotor = E.EngineParams.from_curves([curve], rotor_inertia_kgm2=i_p)
    h = E.rotor_momentum([rpm], rotor)
    hmag = i_p * rpm * 2 * np.pi / 60
    np.testing.assert_allclose(h, [hmag, 0.0, 0.0], rtol=1e-15)
    moment = 0.5  # pitch (nose-up) moment, N m
    nu = hmag / i_t
    rate = moment / hmag  # precession rate M / (I_p Ω)
    dt, n = 1e-3, 8000
    x0 = rb.pack_state([0, 0, 0], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0])
    traj = _run(x0, dt, n, [0, 0, 0], [0, moment, 0], p, h)[:, 0]
    t = dt * np.arange(n + 1)
    np.testing.assert_allclose(traj[:, 10], 0.0, atol=1e-15)
    np.testing.assert_allclose(traj[:, 11], rate * np.sin(nu * t), atol=1e-9 * rate)
    np.testing.assert_allclose(traj[:, 12], rate * (1 - np.cos(nu * t)), atol=1e-9 * rate)
    # the spin axis (body X in NED) yaws toward +Y (toward the moment) at the mean rate M/h;
    # compare at whole nutation periods, where the nutation term sin(νt)/ν vanishes
    k = np.arange(1, int(t[-1] * nu / (2 * np.pi)) + 1)
    idx = np.rint(2 * np.pi * k / nu / dt).astype(int)
    x_ned = Q.quat_rotate(traj[idx][:, rb.QUAT], [1.0, 0.0, 0.0])
    heading = np.arctan2(x_ned[:, 1], x_ned[:, 0])
    np.testing.assert_allclose(heading, rate * t[idx], rtol=2e-3)
    # no rotor momentum: the same moment just pitches the body, J ω_y' = M
    flat = _run(x0, dt, 1000, [0, 0, 0], [0, moment, 0], p)[-1, 0]
    assert flat[11] == pytest.approx(moment / i_t * 1.0, rel=1e-12)


def test_spin_up_reaction_conserves_angular_momentum():
    i_p, jx = 0.01, 0.5
    p = _params(np.diag([jx, 2.0, 2.0]))
    rotor = E.EngineParams.from_curves(load_vehicle("twing").engines[:1],
                                       rotor_inertia_kgm2=i_p, rotor_sign=-1.0)
    ramp = 2000.0  # rpm/s
    dt, n = 1e-3, 2000
    x = np.atleast_2d(rb.pack_state([0, 0, 0], [0, 0, 0], [1, 0, 0, 0], [0, 0, 0]))
    spin_up = np.atleast_2d(E.rotor_spinup_moment([ramp], rotor))
    args, zero = p.kernel_args(), np.zeros((1, 3))
    for k in range(n):
        # the body sees the rotor momentum at mid-step (exact for a linear ramp)
        h_mid = E.rotor_momentum(np.array([[ramp * (k + 0.5) * dt]]), rotor)
        x = rb.rk4_step(x, dt, zero, spin_up, h_mid, args)
    h_end = E.rotor_momentum([ramp * n * dt], rotor)
    assert h_end[0] < 0.0  # left-handed rotor about +X: momentum along -X
    assert x[0, 10] * jx == pytest.approx(-h_end[0], rel=1e-12)
    np.testing.assert_allclose(x[0, 11:], 0.0, atol=1e-15)


def test_generic_rk4_matches_rigid_body_step():
    import numba as nb

    @nb.njit
    def deriv(t, x, args, out):
        f, m, h, params = args
        rb.derivatives(x, f, m, h, params, out)

    stepper = rb.make_rk4_step(deriv)
    rng = np.random.default_rng(1)
    n, p = 8, _params()
    x0 = rb.pack_state(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                       Q.quat_normalize(rng.normal(size=(n, 4))), rng.normal(size=(n, 3)))
    f, m, h = (rng.normal(size=(n, 3)) for _ in range(3))
    a = stepper(0.0, x0, 0.01, (f, m, h, p.kernel_args()), np.empty_like(x0))
    assert np.array_equal(a, rb.step(x0, 0.01, f, m, p, h))


def test_params_from_vehicle():
    v = load_vehicle("twing")
    p = rb.RigidBodyParams.from_vehicle(v)
    assert p.mass_kg == 29.48
    np.testing.assert_allclose(p.inertia_kgm2 @ p.inertia_inv_per_kgm2, np.eye(3), atol=1e-14)
    np.testing.assert_array_equal(p.gravity_ned_mps2, [0.0, 0.0, G0])
    with pytest.raises(ValueError, match="mass_kg"):
        _params(mass=0.0)
    with pytest.raises(ValueError, match="positive definite"):
        _params(np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(ValueError):
        p.inertia_kgm2[0, 0] = 3.0  # read-only


def test_quaternion_helpers():
    rng = np.random.default_rng(2)
    q = Q.quat_normalize(rng.normal(size=(200, 4)))
    r = Q.quat_to_matrix(q)
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-14)
    back = Q.quat_from_matrix(r)
    np.testing.assert_allclose(back, q * np.sign(q[:, :1]), atol=1e-14)
    v = rng.normal(size=(200, 3))
    np.testing.assert_allclose(Q.quat_rotate(q, v), np.einsum("nij,nj->ni", r, v), atol=1e-14)
    np.testing.assert_allclose(Q.quat_rotate_inverse(q, Q.quat_rotate(q, v)), v, atol=1e-14)
    p = Q.quat_normalize(rng.normal(size=(200, 4)))
    np.testing.assert_allclose(Q.quat_to_matrix(Q.quat_multiply(p, q)),
                               Q.quat_to_matrix(p) @ r, atol=1e-14)
    np.testing.assert_allclose(Q.quat_multiply(q, Q.quat_conjugate(q)),
                               np.broadcast_to([1.0, 0, 0, 0], q.shape), atol=1e-15)
    # 90 deg nose-up pitch (the hover attitude): body X (thrust) points up, -D in NED
    hover = Q.quat_from_axis_angle([0, 1, 0], np.pi / 2)
    np.testing.assert_allclose(Q.quat_rotate(hover, [1.0, 0, 0]), [0, 0, -1.0], atol=1e-15)
    # rotations by pi (w = 0) go through the other branches of Shepperd's method
    for axis in np.eye(3):
        qa = Q.quat_from_axis_angle(axis, np.pi)
        np.testing.assert_allclose(np.abs(Q.quat_from_matrix(Q.quat_to_matrix(qa))), np.abs(qa),
                                   atol=1e-15)


def test_compiled_rotation_entries_equal_quat_to_matrix():
    """The one compiled R(q) (``rotation_entries``, inlined in the kernels) is the numpy
    ``quat_to_matrix`` bit for bit, and orthonormal."""
    rng = np.random.default_rng(3)
    for q in Q.quat_normalize(rng.normal(size=(20, 4))):
        r = np.array(Q.rotation_entries(*q)).reshape(3, 3)
        assert np.array_equal(r, Q.quat_to_matrix(q))
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
