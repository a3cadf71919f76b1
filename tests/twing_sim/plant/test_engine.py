"""Engine model (twing_sim.plant.engine): throttle lag and power available.

References: a first-order lag x' = (c - x) / tau from x0 has x(t) = c + (x0 - c) e^(-t/tau),
63.2 % (1 - 1/e) of a step at t = tau, whatever the step size; power available is the vehicle
file's engine curve, ``aero.geometry.EngineCurve.power_available_W``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twing_sim.plant import engine as E
from twing_sim.vehicle.model import load_vehicle


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("twing")


def _lag(x0, command, dt, n, params):
    x = np.atleast_2d(np.asarray(x0, float)).copy()
    c = np.broadcast_to(np.asarray(command, float), x.shape).copy()
    args = params.kernel_args()
    for _ in range(n):
        E.throttle_lag_step(x, c, dt, args, x)  # in place
    return x


def test_from_vehicle_maps_propellers_to_engines(vehicle):
    p = E.EngineParams.from_vehicle(vehicle)
    assert p.propeller_names == ("port_propeller", "starboard_propeller")
    assert p.engine_names == ("port_engine", "starboard_engine")
    assert p.engine_index.tolist() == [0, 1]
    np.testing.assert_array_equal(p.time_constant_s, [0.15, 0.15])
    assert E.DEFAULT_THROTTLE_TIME_CONSTANT_S == 0.15
    np.testing.assert_array_equal(p.max_power_W, [5700.0, 5700.0])
    q = E.EngineParams.from_vehicle(vehicle, time_constant_s=[0.1, 0.2])
    np.testing.assert_array_equal(q.time_constant_s, [0.1, 0.2])
    with pytest.raises(ValueError, match="time_constant_s"):
        E.EngineParams.from_vehicle(vehicle, time_constant_s=-0.1)
    with pytest.raises(ValueError):
        p.rpm_table[0, 0] = 1.0  # read-only


def test_lag_reaches_63_percent_at_tau(vehicle):
    p = E.EngineParams.from_vehicle(vehicle, time_constant_s=[0.15, 0.12])
    x = _lag([0.2, 0.2], [0.8, 0.8], 0.0015, 100, p)[0]  # t = 0.15 s
    assert (x[0] - 0.2) / 0.6 == pytest.approx(1.0 - math.exp(-1.0), abs=1e-12)
    assert (x[1] - 0.2) / 0.6 == pytest.approx(1.0 - math.exp(-0.15 / 0.12), abs=1e-12)


def test_lag_exact_discretisation_is_step_size_independent(vehicle):
    p = E.EngineParams.from_vehicle(vehicle)
    a = _lag([0.1, 0.9], [0.7, 0.3], 0.004, 250, p)
    b = _lag([0.1, 0.9], [0.7, 0.3], 0.001, 1000, p)
    exact = np.array([0.7, 0.3]) + (np.array([0.1, 0.9]) - [0.7, 0.3]) * math.exp(-1 / 0.15)
    np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_allclose(a[0], exact, atol=1e-12)


def test_lag_clamps_throttle_and_zero_tau(vehicle):
    p = E.EngineParams.from_vehicle(vehicle)
    x = _lag([0.5, 0.5], [1.7, -0.4], 0.01, 500, p)[0]
    np.testing.assert_allclose(x, [1.0, 0.0], atol=1e-12)
    assert np.all((x >= 0.0) & (x <= 1.0))
    instant = E.EngineParams.from_vehicle(vehicle, time_constant_s=0.0)
    np.testing.assert_array_equal(E.throttle_lag([0.1, 0.9], [0.6, 2.0], 0.01, instant), [0.6, 1])


def test_lag_batch_equals_single(vehicle):
    p = E.EngineParams.from_vehicle(vehicle)
    rng = np.random.default_rng(3)
    x0, c = rng.uniform(size=(32, 2)), rng.uniform(-0.2, 1.2, size=(32, 2))
    batch = _lag(x0, c, 0.004, 37, p)
    single = np.array([_lag(x0[i], c[i], 0.004, 37, p)[0] for i in range(32)])
    assert np.array_equal(batch, single)
    assert np.array_equal(E.throttle_lag(x0, c, 0.004, p), _lag(x0, c, 0.004, 1, p))


def test_power_available_matches_engine_curve(vehicle):
    p = E.EngineParams.from_vehicle(vehicle)
    rng = np.random.default_rng(4)
    rpm = np.concatenate([rng.uniform(-500, 11000, size=(400, 2)),
                          np.array([[0.0, 10000.0], [5325.0, 12000.0]])])
    thr = np.concatenate([rng.uniform(-0.2, 1.2, size=(400, 2)), [[0.57, 1.0], [0.57, 0.0]]])
    got = E.power_available(rpm, thr, p)
    for k, prop in enumerate(vehicle.aero.propellers):
        ref = prop.engine.power_available_W(rpm[:, k], thr[:, k])
        np.testing.assert_allclose(got[:, k], ref, rtol=1e-12, atol=1e-9)
    # the paper's hover point: throttle 0.57 at 5325 rpm -> 0.57 * 4840 + 0.43 * (-320) W
    assert E.power_available([5325.0, 5325.0], [0.57, 0.57], p)[0] == pytest.approx(
        0.57 * 4840 - 0.43 * 320, rel=1e-12)


def test_rotor_inertia_estimate_and_momentum(vehicle):
    p = E.EngineParams.from_vehicle(vehicle)
    # documented estimate: 2 slender-rod blades (0.66 D^3 / 2 kg each, hub to tip) + 5e-4
    r, rh = 0.3175, 0.0476
    blade = 0.66 * 0.635**3 / 2 * (r * r + r * rh + rh * rh) / 3
    np.testing.assert_allclose(p.rotor_inertia_kgm2, 2 * blade + 5e-4, rtol=1e-12)
    assert p.rotor_inertia_kgm2[0] == pytest.approx(7.16e-3, rel=1e-3)
    i_p = p.rotor_inertia_kgm2[0]
    # port left-handed (-X), starboard right-handed (+X), both axes +X
    np.testing.assert_array_equal(p.rotor_momentum_per_radps, [[-i_p, 0, 0], [i_p, 0, 0]])
    # counter-rotating rotors at equal rpm: no net gyroscopic momentum
    np.testing.assert_allclose(E.rotor_momentum([5325.0, 5325.0], p), 0.0, atol=1e-15)
    w = 5325.0 * 2 * np.pi / 60
    np.testing.assert_allclose(E.rotor_momentum([[5325.0, 0.0], [0.0, 5325.0]], p),
                               [[-i_p * w, 0, 0], [i_p * w, 0, 0]], rtol=1e-15)
    np.testing.assert_allclose(E.rotor_spinup_moment([100.0, 300.0], p),
                               [-i_p * 200.0 * 2 * np.pi / 60, 0, 0], rtol=1e-13)
    q = E.EngineParams.from_vehicle(vehicle, rotor_inertia_kgm2=0.0)
    np.testing.assert_array_equal(q.rotor_momentum_per_radps, 0.0)
    with pytest.raises(ValueError, match="rotor_sign"):
        E.EngineParams.from_curves(vehicle.engines, rotor_sign=0.5)


def test_power_available_with_unequal_tables(vehicle):
    short, long_ = vehicle.engines[0], vehicle.engines[1]
    import dataclasses
    short = dataclasses.replace(short, name="short", rpm=short.rpm[:5],
                                power_full_W=short.power_full_W[:5],
                                power_idle_W=short.power_idle_W[:5])
    p = E.EngineParams.from_curves([short, long_])
    assert p.n_points.tolist() == [5, 12]
    rpm = np.linspace(-100, 12000, 97)
    got = E.power_available(np.c_[rpm, rpm], 0.6, p)
    np.testing.assert_allclose(got[:, 0], short.power_available_W(rpm, 0.6), rtol=1e-12)
    np.testing.assert_allclose(got[:, 1], long_.power_available_W(rpm, 0.6), rtol=1e-12)
