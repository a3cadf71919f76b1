"""Control-surface servos (twing_sim.plant.actuators): first-order bandwidth, rate and position
limits, faults.

References: first-order lag with pole a = 2π f_b: step response x(t) = c + (x0 - c) e^(-a t)
(63.2 % at t = 1/a); frequency response 1 / (1 + j ω/a): gain 1/√2 and phase -45° at
f = f_b. Rate limited: slope exactly ``rate_limit_radps``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twing_sim.plant import actuators as A
from twing_sim.vehicle.model import load_vehicle


@pytest.fixture(scope="module")
def params():
    return A.ActuatorParams.from_vehicle(load_vehicle("twing"))


def _run(x0, command, dt, n, params, fault=None, record=False):
    x = np.atleast_2d(np.asarray(x0, float)).copy()
    c = np.broadcast_to(np.asarray(command, float), x.shape).copy()
    f = np.zeros(x.shape, np.int64) if fault is None else np.broadcast_to(
        np.asarray(fault, np.int64), x.shape).copy()
    args = params.kernel_args()
    out = [x.copy()]
    for _ in range(n):
        A.actuator_step(x, c, dt, f, args, x)  # in place
        if record:
            out.append(x.copy())
    return np.array(out) if record else x


def test_from_vehicle_order_and_units(params):
    v = load_vehicle("twing")
    assert params.names == v.surface_names == (
        "elevon_port", "elevon_starboard", "rudder_port", "rudder_starboard")
    np.testing.assert_allclose(params.pole_radps, 2 * np.pi * 8.0)
    np.testing.assert_allclose(params.rate_limit_radps, np.radians(350.0))
    np.testing.assert_allclose(params.min_rad, np.radians(-25.0))
    np.testing.assert_allclose(params.max_rad, np.radians(25.0))
    with pytest.raises(ValueError, match="bandwidth_hz"):
        A.ActuatorParams(names=("a",), bandwidth_hz=[0.0], rate_limit_radps=[1.0],
                         min_rad=[-1.0], max_rad=[1.0])


def test_small_step_response_is_first_order(params):
    a = 2 * np.pi * 8.0
    tau = 1.0 / a
    dt = tau / 50
    x = _run(np.zeros(4), 0.05, dt, 50, params)[0]  # t = tau
    np.testing.assert_allclose(x / 0.05, 1.0 - math.exp(-1.0), atol=1e-12)


def test_exact_discretisation_is_step_size_independent(params):
    cmd = np.array([0.05, -0.04, 0.03, 0.0])
    x0 = np.array([0.0, 0.01, -0.02, 0.05])
    a = _run(x0, cmd, 0.004, 250, params)
    b = _run(x0, cmd, 0.001, 1000, params)
    np.testing.assert_allclose(a, b, atol=1e-9)
    t = 0.2
    ar = _run(x0, cmd, 0.004, 50, params)[0]
    br = _run(x0, cmd, 0.001, 200, params)[0]
    exact = cmd + (x0 - cmd) * math.exp(-2 * np.pi * 8.0 * t)
    np.testing.assert_allclose(ar, exact, atol=1e-12)
    np.testing.assert_allclose(br, exact, atol=1e-12)


def test_frequency_response_at_bandwidth(params):
    f, amp, dt = 8.0, 0.01, 1e-4
    n = int(1.0 / dt)
    t = dt * np.arange(n)
    x = np.zeros((1, 4))
    args = params.kernel_args()
    fault = np.zeros((1, 4), np.int64)
    out = np.empty(n)
    for k in range(n):
        # zero-order hold at the step midpoint: removes the half-step ZOH delay
        c = np.full((1, 4), amp * math.sin(2 * np.pi * f * (t[k] + 0.5 * dt)))
        A.actuator_step(x, c, dt, fault, args, x)
        out[k] = x[0, 0]
    tt = t + dt
    keep = tt > 0.5  # transients (e^(-a t)) are gone
    basis = np.c_[np.sin(2 * np.pi * f * tt[keep]), np.cos(2 * np.pi * f * tt[keep])]
    (s, c), *_ = np.linalg.lstsq(basis, out[keep], rcond=None)
    assert math.hypot(s, c) / amp == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    assert math.degrees(math.atan2(c, s)) == pytest.approx(-45.0, abs=0.1)


def test_rate_limit(params):
    dt = 1e-3
    rate = np.radians(350.0)
    traj = _run(np.zeros(4), np.radians(20.0), dt, 500, params, record=True)[:, 0, 0]
    slope = np.diff(traj) / dt
    assert np.max(slope) <= rate * (1 + 1e-12)
    # rate limited at the start: x = rate t exactly until the lag is slower than the limit
    np.testing.assert_allclose(traj[1:21], rate * dt * np.arange(1, 21), rtol=1e-12)
    assert traj[-1] == pytest.approx(np.radians(20.0), abs=1e-9)


def test_position_limits(params):
    traj = _run(np.zeros(4), [1.0, -1.0, 0.2, -2.0], 1e-3, 1000, params, record=True)[:, 0]
    lim = np.radians(25.0)
    assert np.all(traj <= lim) and np.all(traj >= -lim)
    np.testing.assert_allclose(traj[-1], [lim, -lim, 0.2, -lim], atol=1e-9)
    # a state outside the travel (e.g. set by a scenario) is brought back to the limit
    x = _run([0.6, -0.6, 0.0, 0.0], 0.0, 1e-4, 1, params)[0]
    np.testing.assert_allclose(x[:2], [lim, -lim])


def test_faults_hold_the_surface(params):
    x0 = np.array([0.1, -0.1, 0.05, 0.0])
    fault = [A.FAULT_NONE, A.FAULT_STUCK, A.FAULT_FLOATING, A.FAULT_NONE]
    x = _run(x0, 0.2, 1e-3, 500, params, fault=fault)[0]
    assert x[1] == -0.1 and x[2] == 0.05
    np.testing.assert_allclose(x[[0, 3]], 0.2, atol=1e-9)
    # wrapper: fault per vehicle of a batch
    batch = A.servo_step(np.tile(x0, (2, 1)), 0.2, 0.01, params,
                         fault=[[1, 1, 1, 1], [0, 0, 0, 0]])
    assert np.array_equal(batch[0], x0) and not np.any(batch[1] == x0)


def test_batch_equals_single(params):
    rng = np.random.default_rng(6)
    x0 = rng.uniform(-0.5, 0.5, size=(64, 4))
    cmd = rng.uniform(-0.6, 0.6, size=(64, 4))
    fault = rng.integers(0, 3, size=(64, 4))
    batch = _run(x0, cmd, 0.004, 30, params, fault=fault)
    single = np.array([_run(x0[i], cmd[i], 0.004, 30, params, fault=fault[i])[0]
                       for i in range(64)])
    assert np.array_equal(batch, single)
    assert np.array_equal(A.servo_step(x0, cmd, 0.004, params, fault),
                          _run(x0, cmd, 0.004, 1, params, fault=fault))
