"""Sensors: truth models at rest on the tail, noise and bias statistics against the config,
rates and latency in steps, seeds (deterministic, batch == singles, independent streams)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from twing_sim.plant.atmosphere import G0_MPS2, isa
from twing_sim.plant.sensors import SENSOR_NAMES, SensorParams, Sensors, magnetic_field_ned
from twing_sim.vehicle.model import SensorConfig

UPRIGHT = np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])  # body X up
POS = np.array([0.0, 0.0, -0.6])
Z3 = np.zeros(3)


def _quiet(config: SensorConfig, noise: bool = True) -> SensorConfig:
    """No biases, no GPS Gauss-Markov position error (and no white noise unless ``noise``)."""
    c = config
    scale = 1.0 if noise else 0.0
    return dataclasses.replace(
        c,
        accelerometer=dataclasses.replace(
            c.accelerometer, bias_sigma_mps2=0.0, bias_random_walk_mps3_per_rtHz=0.0,
            noise_density_mps2_per_rtHz=scale * c.accelerometer.noise_density_mps2_per_rtHz),
        gyro=dataclasses.replace(
            c.gyro, bias_sigma_radps=0.0, bias_random_walk_radps2_per_rtHz=0.0,
            noise_density_radps_per_rtHz=scale * c.gyro.noise_density_radps_per_rtHz),
        magnetometer=dataclasses.replace(
            c.magnetometer, bias_sigma_T=0.0, bias_random_walk_T_per_rts=0.0,
            noise_density_T_per_rtHz=scale * c.magnetometer.noise_density_T_per_rtHz),
        barometer=dataclasses.replace(c.barometer, bias_sigma_Pa=0.0,
                                      noise_std_Pa=scale * c.barometer.noise_std_Pa),
        airspeed=dataclasses.replace(c.airspeed, bias_sigma_Pa=0.0,
                                     noise_std_Pa=scale * c.airspeed.noise_std_Pa),
        gps=dataclasses.replace(c.gps, horizontal_std_m=0.0, vertical_std_m=0.0,
                                position_white_std_m=scale * c.gps.position_white_std_m,
                                velocity_std_mps=scale * c.gps.velocity_std_mps))


def _record(params, n_steps, batch=1, seed=0, truth=None, rows=128):
    """Readings of ``n_steps`` steps at rest on the tail (or ``truth(k)`` -> step args)."""
    s = Sensors(params, batch=batch, seed=seed, rows=rows)
    s.reset(POS, Z3, Z3, UPRIGHT, Z3)
    out = []
    for k in range(n_steps):
        args = (POS, Z3, Z3, UPRIGHT, Z3) if truth is None else truth(k)
        out.append(s.step(*args))
    return {f: np.array([getattr(r, f) for r in out]) for f in out[0]._fields}


def test_truth_models_noise_free(twing):
    p = SensorParams.from_config(_quiet(twing.sensors, noise=False), 0.004, home_alt_m=500.0)
    omega = np.array([0.1, -0.2, 0.3])
    vel, wind = np.array([1.0, -2.0, -5.0]), np.array([3.0, 0.0, 0.0])
    s = Sensors(p, seed=1)
    s.reset(POS, vel, Z3, UPRIGHT, omega, None, wind)
    r = s.step(POS, vel, Z3, UPRIGHT, omega, None, wind)
    assert r.fresh[0].tolist() == [True] * 4 + [False] * 2  # airspeed, GPS: latency
    assert np.allclose(r.accel_body_mps2[0], [G0_MPS2, 0.0, 0.0], atol=1e-12)  # +9.81 on X
    assert np.allclose(r.gyro_body_radps[0], omega)
    bn, be, bd = magnetic_field_ned(48e-6, 63.5, 3.0)
    # upright: body X = up, Y = east, Z = north
    assert np.allclose(r.mag_body_T[0], [-bd, be, bn], atol=1e-18)
    assert 0.45e-4 < np.linalg.norm(r.mag_body_T[0]) < 0.5e-4  # ~0.48 gauss
    ref = isa(500.0 - POS[2], geometric=True)
    assert r.pressure_Pa[0] == pytest.approx(float(ref.pressure_Pa), abs=1e-9)
    assert r.temperature_K[0] == pytest.approx(float(ref.temperature_K))
    # pitot along body X (up): reads the axial (climb) component of the relative air, 5 m/s
    assert r.diff_pressure_Pa[0] == pytest.approx(0.5 * float(ref.density_kgpm3) * 25.0)
    assert np.allclose(r.gps_velocity_ned_mps[0], vel)
    assert r.gps_alt_m[0] == pytest.approx(500.6)
    lat0, lon0 = math.radians(47.397742), math.radians(8.545594)
    assert r.gps_lat_rad[0] == pytest.approx(lat0) and r.gps_lon_rad[0] == pytest.approx(lon0)
    # 1 km north and east: the WGS-84 radii at 47.4 deg (meridian 6.37006e6, normal 6.38974e6 m)
    r2 = s.reset(np.array([1000.0, 1000.0, -0.6]), vel, Z3, UPRIGHT, omega, None, wind)
    assert (r2.gps_lat_rad[0] - lat0) * (6.37006e6 + 500) == pytest.approx(1000.0, rel=1e-4)
    assert (r2.gps_lon_rad[0] - lon0) * (6.38974e6 + 500) * math.cos(lat0) == pytest.approx(
        1000.0, rel=1e-4)
    lever = SensorParams.from_config(_quiet(twing.sensors, noise=False), 0.004,
                                     imu_lever_m=(0.5, 0.0, 0.0))
    s = Sensors(lever, seed=1)  # IMU 0.5 m ahead of the CG, spinning about body Z at 2 rad/s
    s.reset(POS, Z3, Z3, UPRIGHT, np.array([0.0, 0.0, 2.0]))
    r = s.step(POS, Z3, Z3, UPRIGHT, np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, 1.0]))
    assert np.allclose(r.accel_body_mps2[0], [G0_MPS2 - 0.5 * 4.0, 0.5, 0.0])


def test_at_rest_accel_and_baro_means(twing):
    p = SensorParams.from_vehicle(twing, 0.004)
    rec = _record(p, 2500)
    acc = rec["accel_body_mps2"][:, 0]
    bias = np.hypot(twing.sensors.accelerometer.bias_sigma_mps2, 0.1)
    assert np.all(np.abs(acc.mean(axis=0) - [G0_MPS2, 0.0, 0.0]) < 4 * bias)
    quiet = SensorParams.from_config(_quiet(twing.sensors), 0.004)
    rec = _record(quiet, 2500)
    acc = rec["accel_body_mps2"][:, 0]
    sigma = quiet.white_std[0, 0]
    assert np.all(np.abs(acc.mean(axis=0) - [G0_MPS2, 0.0, 0.0]) < 4 * sigma / math.sqrt(2500))
    baro = rec["pressure_Pa"][rec["fresh"][:, 0, 3], 0]
    ref = float(isa(488.0 + 0.6, geometric=True).pressure_Pa)
    assert abs(baro.mean() - ref) < 4 * 1.5 / math.sqrt(len(baro))


def test_noise_std_matches_config(twing):
    dt, n_steps, batch = 0.004, 10000, 16
    p = SensorParams.from_config(_quiet(twing.sensors), dt)
    rec = _record(p, n_steps, batch=batch, seed=list(range(batch)))
    fresh = rec["fresh"]
    cfg = twing.sensors

    def std(x, sensor):
        return np.std(x[fresh[:, :, SENSOR_NAMES.index(sensor)]], axis=0)
    expected = cfg.accelerometer.noise_density_mps2_per_rtHz * math.sqrt(250.0)
    assert np.allclose(std(rec["accel_body_mps2"], "accelerometer"), expected, rtol=0.05)
    expected = cfg.gyro.noise_density_radps_per_rtHz * math.sqrt(250.0)
    assert np.allclose(std(rec["gyro_body_radps"], "gyro"), expected, rtol=0.05)
    expected = cfg.magnetometer.noise_density_T_per_rtHz * math.sqrt(100.0)
    assert np.allclose(std(rec["mag_body_T"], "magnetometer"), expected, rtol=0.05)
    assert std(rec["pressure_Pa"], "barometer") == pytest.approx(1.5, rel=0.05)
    assert std(rec["diff_pressure_Pa"], "airspeed") == pytest.approx(1.0, rel=0.05)
    north = (rec["gps_lat_rad"] - p.home[0]) / p.gps_scale[0]
    east = (rec["gps_lon_rad"] - p.home[1]) / p.gps_scale[1]
    white = cfg.gps.position_white_std_m
    assert std(north, "gps") == pytest.approx(white, rel=0.05)
    assert std(east, "gps") == pytest.approx(white, rel=0.05)
    assert std(rec["gps_alt_m"], "gps") == pytest.approx(white, rel=0.05)
    assert np.allclose(std(rec["gps_velocity_ned_mps"], "gps"), 0.1, rtol=0.05)


def test_bias_statistics(twing):
    n = 2000
    p = SensorParams.from_vehicle(twing, 0.004)
    s = Sensors(p, batch=n, seed=42, rows=8)
    s.reset(POS, Z3, Z3, UPRIGHT, Z3)
    cfg = twing.sensors
    for sensor, sigma in (("accelerometer", cfg.accelerometer.bias_sigma_mps2),
                          ("gyro", cfg.gyro.bias_sigma_radps),
                          ("magnetometer", cfg.magnetometer.bias_sigma_T),
                          ("airspeed", cfg.airspeed.bias_sigma_Pa)):
        b = s.b_const[:, SENSOR_NAMES.index(sensor), :3 if sensor != "airspeed" else 1]
        assert np.allclose(b.std(axis=0), sigma, rtol=0.05), sensor
    baro = s.b_gm[:, SENSOR_NAMES.index("barometer"), 0]  # stationary Gauss-Markov at reset
    assert baro.std() == pytest.approx(cfg.barometer.bias_sigma_Pa, rel=0.05)
    # the accelerometer's bias instability: a random walk for t << tau (300 s), from zero
    walk = dataclasses.replace(_quiet(cfg, noise=False), accelerometer=dataclasses.replace(
        cfg.accelerometer, bias_sigma_mps2=0.0, noise_density_mps2_per_rtHz=0.0))
    s = Sensors(SensorParams.from_config(walk, 0.04), batch=2000, seed=7, rows=32)  # 25 Hz
    s.reset(POS, Z3, Z3, UPRIGHT, Z3)
    for _ in range(250):  # 10 s
        r = s.step(POS, Z3, Z3, UPRIGHT, Z3)
    rw, tau = cfg.accelerometer.bias_random_walk_mps3_per_rtHz, 300.0
    expected = rw * math.sqrt(tau / 2 * -math.expm1(-2 * (10.0 - 0.04) / tau))
    assert np.std(r.accel_body_mps2 - [G0_MPS2, 0, 0]) == pytest.approx(expected, rel=0.05)


def test_gps_position_error_is_gauss_markov(twing):
    """The GPS position error against the first-order Gauss-Markov process's analytic moments
    (e.g. Maybeck, Stochastic Models, Estimation and Control, vol. 1, sec. 4.11): stationary
    variance sigma^2 at every time (drawn so at reset), autocorrelation exp(-lag / tau), fix-to-fix
    increment std sigma sqrt(2 (1 - exp(-dt / tau))). 2000 vehicles, 5 Hz fixes at dt = 0.2 s."""
    cfg = twing.sensors
    quiet = _quiet(cfg, noise=False)  # no white noise, no velocity noise
    gps = dataclasses.replace(quiet.gps, horizontal_std_m=cfg.gps.horizontal_std_m,
                              vertical_std_m=cfg.gps.vertical_std_m, latency_s=0.0)
    p = SensorParams.from_config(dataclasses.replace(quiet, gps=gps), 0.2)
    n, tau, sig_h, sig_v = 2000, gps.position_correlation_time_s, gps.horizontal_std_m, \
        gps.vertical_std_m
    rec = _record(p, int(tau / 0.2) + 1, batch=n, seed=11, rows=16)
    north = (rec["gps_lat_rad"] - p.home[0]) / p.gps_scale[0]  # (steps, n)
    down = p.home[2] - 0.6 - rec["gps_alt_m"]  # truth altitude 488.6 m
    assert np.all(rec["fresh"][:, :, 5])
    for e, sig in ((north, sig_h), (down, sig_v)):
        for k in (0, e.shape[0] - 1):  # stationary: same variance at the start and after tau
            assert e[k].std() == pytest.approx(sig, rel=0.1)  # 3 sigma of 2000 samples: 4.7 %
        corr = np.corrcoef(e[0], e[-1])[0, 1]  # lag = tau: exp(-1) = 0.368, +-0.02 (1 sigma)
        assert corr == pytest.approx(math.exp(-1.0), abs=0.07)
        inc = np.diff(e, axis=0).std()
        assert inc == pytest.approx(sig * math.sqrt(2 * -math.expm1(-0.2 / tau)), rel=0.05)
    assert (rec["gps_velocity_ned_mps"] == 0.0).all()  # velocity error: white only (here 0)


def test_rates_and_fresh_flags(twing):
    p = SensorParams.from_vehicle(twing, 0.001)
    fresh = _record(p, 1000)["fresh"][:, 0]
    counts = dict(zip(SENSOR_NAMES, fresh.sum(axis=0).tolist(), strict=True))
    # over 1 s: updates at rate_hz; airspeed and GPS arrive after their latency (10, 100 ms)
    assert counts == {"accelerometer": 250, "gyro": 250, "magnetometer": 100,
                      "barometer": 50, "airspeed": 50, "gps": 5}
    assert np.all(np.diff(np.flatnonzero(fresh[:, 0])) == 4)
    assert np.flatnonzero(fresh[:, 5]).tolist() == [100, 300, 500, 700, 900]
    assert np.flatnonzero(fresh[:, 4])[:3].tolist() == [10, 30, 50]
    odd = SensorParams.from_config(twing.sensors, 1 / 300)  # 250 Hz does not divide 300 Hz
    fresh = _record(odd, 300)["fresh"][:, 0, 0]
    assert fresh.sum() == 250 and set(np.diff(np.flatnonzero(fresh))) == {1, 2}


def test_latency_of_a_step_change(twing):
    p = SensorParams.from_config(_quiet(twing.sensors, noise=False), 0.001)
    assert p.latency_steps.tolist() == [0, 0, 0, 0, 10, 100]

    def truth(k):  # at step 400 the vehicle jumps 10 m north and starts climbing at 4 m/s
        if k < 400:
            return POS, Z3, Z3, UPRIGHT, Z3
        return POS + [10.0, 0, 0], np.array([0, 0, -4.0]), np.array([0, 0, -1.0]), UPRIGHT, Z3
    rec = _record(p, 700, truth=truth)
    lat, dp, acc = rec["gps_lat_rad"][:, 0], rec["diff_pressure_Pa"][:, 0], rec["accel_body_mps2"]
    assert np.flatnonzero(np.diff(lat))[0] + 1 == 500  # 100 ms later
    assert rec["fresh"][500, 0, 5] and dp[409] == 0.0 and dp[410] > 0  # 10 ms later
    assert acc[399, 0, 0] == pytest.approx(G0_MPS2) and acc[400, 0, 0] == pytest.approx(
        G0_MPS2 + 1.0)  # no latency: the same step
    rounded = dataclasses.replace(twing.sensors, airspeed=dataclasses.replace(
        twing.sensors.airspeed, latency_s=0.0104))
    assert SensorParams.from_config(rounded, 0.001).latency_steps[4] == 10


def _fields(rec, *names):
    return np.concatenate([rec[n].reshape(len(rec[n]), -1) for n in names], axis=1)


def test_seeds_batch_equals_singles_and_independent_streams(twing):
    p = SensorParams.from_vehicle(twing, 0.002)
    a = _record(p, 300, seed=5, rows=8)  # small blocks: many refills
    assert all(np.array_equal(a[f], _record(p, 300, seed=5)[f]) for f in a)
    other = _record(p, 300, seed=6)
    assert not np.array_equal(a["accel_body_mps2"], other["accel_body_mps2"])
    seeds = [5, np.random.SeedSequence(9), 13]
    batch = _record(p, 300, batch=3, seed=seeds)
    for i, seed in enumerate(seeds):
        single = _record(p, 300, seed=seed, rows=16)
        for f in single:
            assert np.array_equal(batch[f][:, i], single[f][:, 0]), (i, f)
    # changing the GPS and the barometer changes nobody else's numbers
    cfg = twing.sensors
    changed = dataclasses.replace(
        cfg, gps=dataclasses.replace(cfg.gps, horizontal_std_m=3.0, rate_hz=10.0),
        barometer=dataclasses.replace(cfg.barometer, rate_hz=25.0))
    b = _record(SensorParams.from_config(changed, 0.002), 300, seed=5)
    imu = ("accel_body_mps2", "gyro_body_radps", "mag_body_T", "diff_pressure_Pa")
    assert np.array_equal(_fields(a, *imu), _fields(b, *imu))
    assert not np.array_equal(a["gps_lat_rad"], b["gps_lat_rad"])


def test_per_vehicle_reset_and_reseed(twing):
    p = SensorParams.from_vehicle(twing, 0.004)
    s = Sensors(p, batch=2, seed=[1, 2])
    s.reset(POS, Z3, Z3, UPRIGHT, Z3)
    for _ in range(50):
        s.step(POS, Z3, Z3, UPRIGHT, Z3)
    s.reset(POS, Z3, Z3, UPRIGHT, Z3, mask=np.array([False, True]), seed=[3])
    got = [s.step(POS, Z3, Z3, UPRIGHT, Z3).accel_body_mps2 for _ in range(20)]
    fresh = _record(p, 20, seed=3)["accel_body_mps2"]
    assert np.array_equal(np.array(got)[:, 1], fresh[:, 0])
    assert s.step_index.tolist() == [70, 20]
    with pytest.raises(ValueError, match="dt_s"):
        SensorParams.from_vehicle(twing, 0.0)
    with pytest.raises(ValueError, match="seed"):
        Sensors(p, batch=2, seed=[1, 2, 3])
