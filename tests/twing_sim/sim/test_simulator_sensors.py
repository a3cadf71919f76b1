"""Sensors wired into the Simulator (``sensors=True``): the accelerometer's specific force on the
tail and in free flight, the barometer against the ISA 1976 closed form at the start altitude,
the GPS rate, and a batch equal to single runs bit for bit, sensor noise included."""

from __future__ import annotations

import numpy as np
import pytest

from twing_sim.plant.sensors import SensorParams
from twing_sim.sim.simulator import Commands, Simulator, State
from twing_sim.vehicle import sensor_spec as vs

G0 = 9.80665  # standard gravity, m/s^2 (ISO 80000-3)


def _noise_free(dt: float, home_alt_m: float) -> SensorParams:
    """Every noise, bias and latency zero: readings are the truth models exactly."""
    zero = vs.SensorConfig(
        accelerometer=vs.AccelerometerConfig(0.0, 0.0, 0.0, 300.0, 250.0, 0.0),
        gyro=vs.GyroConfig(0.0, 0.0, 0.0, 1000.0, 250.0, 0.0),
        magnetometer=vs.MagnetometerConfig(0.0, 0.0, 0.0, 600.0, 100.0, 0.0),
        barometer=vs.BarometerConfig(0.0, 0.0, 300.0, 50.0, 0.0),
        airspeed=vs.AirspeedConfig(0.0, 0.0, 50.0, 0.0),
        gps=vs.GpsConfig(horizontal_std_m=0.0, vertical_std_m=0.0, position_white_std_m=0.0,
                         velocity_std_mps=0.0, rate_hz=5.0, latency_s=0.0))
    return SensorParams.from_config(zero, dt, home_alt_m=home_alt_m)


def _sim(database, **kw):
    return Simulator.from_vehicle("twing", database=database, **kw)


def _isa_1976_troposphere(h_geometric_m: float) -> tuple[float, float]:
    """U.S. Standard Atmosphere 1976, troposphere: T = 288.15 - 0.0065 H, p = 101325 (T /
    288.15)^(g0 M / (R* L)) with g0 M / (R* L) = 5.25588, H geopotential (r0 = 6356766 m)."""
    h = 6356766.0 * h_geometric_m / (6356766.0 + h_geometric_m)
    t = 288.15 - 0.0065 * h
    return t, 101325.0 * (t / 288.15) ** 5.255876


def test_at_rest_on_tail_reads_plus_g_along_body_x(database):
    sim = _sim(database, sensors=_noise_free(0.004, 0.0))
    r0 = sim.sensors()  # the reset reading: the initial state taken as unaccelerated
    np.testing.assert_allclose(r0.accel_body_mps2, [G0, 0.0, 0.0], atol=1e-12)
    sim.run(100)
    r = sim.sensors()
    # Standing on the feet: the ground carries the weight, specific force = -g in body axes
    # with body X up: (+g0, 0, 0) (sensors.py docstring; PX4 reads the same as (0, 0, -g0) in
    # its hover frame). The plant creeps by < 1e-3 m/s^2 at idle on its regularised feet.
    np.testing.assert_allclose(r.accel_body_mps2, [G0, 0.0, 0.0], atol=2e-3)
    assert np.all(np.abs(r.gyro_body_radps) < 0.05)
    # the default (noisy) sensors: turn-on bias 0.196 m/s^2 per axis (1 sigma)
    noisy = _sim(database, sensors=True, seed=3)
    noisy.run(100)
    np.testing.assert_allclose(noisy.sensors().accel_body_mps2, [G0, 0.0, 0.0], atol=0.8)


def test_free_flight_specific_force_is_aero_over_mass(database):
    """Off the ground the specific force is the non-gravity force over the mass: the aero load
    the simulator logs (at each step's start) / m, to the change over one step."""
    sim = _sim(database, sensors=_noise_free(0.004, 0.0), dt=0.004)
    sim.reset(State(0.0, [0.0, 0.0, -100.0], [0.0, 0.0, 0.0], [np.sqrt(0.5), 0, np.sqrt(0.5), 0],
                    [0.0, 0.0, 0.0], [0.0, 0.0], [0.0] * 4))
    cmd = Commands(throttle=[0.6, 0.6], surfaces_rad=[0.0] * 4)
    for _ in range(30):
        sim.step(cmd)
    log = sim.log()
    f = log["aero_force_body_N"][-1] / sim.rigid_body.mass_kg
    assert np.linalg.norm(f) > 2.0  # the props push: a real signal, not gravity alone
    np.testing.assert_allclose(sim.sensors().accel_body_mps2, f, rtol=0, atol=0.02)


def test_baro_is_isa_at_start_altitude(database):
    home = 488.0  # PX4 SITL's default home altitude AMSL, m
    sim = _sim(database, sensors=_noise_free(0.004, home), origin_altitude_m=home)
    sim.run(25)  # the baro (50 Hz) has updated
    z = sim.state().position_ned_m[2]
    t_ref, p_ref = _isa_1976_troposphere(home - z)
    r = sim.sensors()
    np.testing.assert_allclose(r.pressure_Pa, p_ref, rtol=2e-6)  # ~95.6 kPa at 488.6 m
    np.testing.assert_allclose(r.temperature_K, t_ref, rtol=1e-8)  # held since its update
    np.testing.assert_allclose(r.gps_alt_m, home - z, atol=1e-3)
    noisy = _sim(database, sensors=True, origin_altitude_m=home, seed=5)
    noisy.run(25)  # bias 10 Pa (1 sigma) + 1.5 Pa noise
    assert abs(noisy.sensors().pressure_Pa - p_ref) < 50.0


def test_rates_follow_the_vehicle_file(database):
    sim = _sim(database, sensors=True, seed=1)
    fresh = []
    for _ in range(250):  # 1 s at 250 Hz
        sim.step()
        fresh.append(sim.sensors().fresh)
    counts = np.sum(fresh, axis=0)
    # twing.toml / defaults: IMU 250 Hz, mag 100, baro 50, airspeed 50, GPS 5 Hz per second
    assert counts.tolist() == [250, 250, 100, 50, 50, 5]


def test_batch_equals_single_runs_bit_for_bit(database):
    seeds = [11, 12, 13]
    cmd = Commands(throttle=[0.3, 0.35], surfaces_rad=[0.05, -0.05, 0.0, 0.02])
    batch = _sim(database, batch=3, seed=seeds, sensors=True)
    hist_b = []
    for k in range(40):
        batch.run(1 + k % 3, cmd)  # chunked differently from the single runs
        hist_b.append(batch.sensors())
    for i, s in enumerate(seeds):
        single = _sim(database, seed=s, sensors=True)
        for k in range(40):
            for _ in range(1 + k % 3):
                single.step(cmd)
            one, many = single.sensors(), hist_b[k]
            for name, a in zip(one._fields, one, strict=True):
                assert np.array_equal(a, getattr(many, name)[i]), (k, name)
    other = _sim(database, seed=99, sensors=True)
    other.run(5, cmd)
    assert not np.array_equal(other.sensors().accel_body_mps2, hist_b[1].accel_body_mps2[0])


def test_sensors_need_the_option(database):
    sim = _sim(database)
    with pytest.raises(RuntimeError, match="sensors=True"):
        sim.sensors()
    with pytest.raises(ValueError, match="dt"):
        _sim(database, sensors=_noise_free(0.002, 0.0))
    p = _noise_free(0.004, 0.0)  # a NamedTuple: the kernels take it as their record
    assert p._fields[0] == "dt_s" and p.dt_s == 0.004
