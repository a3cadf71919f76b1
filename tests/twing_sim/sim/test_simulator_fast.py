"""Simulator fast path (step_arrays, state_array, reset_vehicles) against step() bit for bit,
and the per-vehicle variation (mass, aero scale, CG offset) against the equations it stands
for."""

from __future__ import annotations

import numpy as np
import pytest

from twing_sim.plant.rigid_body import RigidBodyParams
from twing_sim.plant.wind import WindParams
from twing_sim.sim.simulator import Commands, Simulator

HOVER_QUAT = np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])  # body X up


def _sim(database, batch=None, **kw):
    n = 1 if batch is None else batch
    wind = WindParams.from_config(speed_mps=3.0, direction_from_deg=90.0, turbulence="light",
                                  batch=n)
    seed = 7 if batch is None else list(range(7, 7 + n))
    return Simulator.from_vehicle("twing", batch=batch, database=database, seed=seed, wind=wind,
                                  **kw)


def _airborne(n):
    x = np.zeros((n, 13))
    x[:, 2] = -20.0
    x[:, 6:10] = HOVER_QUAT
    return x


@pytest.mark.parametrize("batch, parallel", [(None, False), (3, False), (5, True)])
def test_step_arrays_equals_step(database, batch, parallel):
    a, b = _sim(database, batch, parallel=parallel), _sim(database, batch, parallel=parallel)
    for sim in (a, b):
        sim.reset_vehicles(np.arange(sim.n), _airborne(sim.n), throttle=0.55,
                           seed=list(range(40, 40 + sim.n)))
    rng = np.random.default_rng(0)
    # 700 steps > half the wind block (256 rows for one vehicle): a refill on the way
    for _ in range(700):
        t = rng.uniform(0.4, 0.8, (a.n, 2))
        s = rng.uniform(-0.2, 0.2, (a.n, a.n_surf))
        single = batch is None
        a.step(Commands(throttle=t[0] if single else t, surfaces_rad=s[0] if single else s))
        b.step_arrays(t, s)
    assert np.array_equal(a.state_array, b.state_array)
    la, lb = a.log(), b.log()
    assert all(np.array_equal(la[k], lb[k]) for k in la)
    with pytest.raises(ValueError):
        b.state_array[0, 0] = 1.0  # read-only view


def test_step_arrays_multi_step_and_cache_rebuilt_after_reset(database):
    a, b = _sim(database, record=False), _sim(database, record=False)
    a.step_arrays(0.6, 0.01, n_steps=300)
    for _ in range(300):
        b.step_arrays(0.6, 0.01)
    assert np.array_equal(a.state_array, b.state_array)
    a.reset()
    b.reset()
    a.step_arrays(0.3, 0.0, n_steps=5)
    b.run(5, Commands(throttle=0.3))
    assert np.array_equal(a.state_array, b.state_array)


def test_reset_vehicles_equals_single_runs(database):
    """Resetting vehicle 1 of a batch with seed s restarts it exactly like a single
    simulator reset the same way (the other vehicles go on untouched)."""
    batch, single = _sim(database, 3), _sim(database)
    batch.step_arrays(0.5, 0.0, n_steps=20)
    before = batch.state_array.copy()
    x0 = _airborne(1)
    x0[0, 3] = 1.5
    batch.reset_vehicles([1], x0, throttle=0.6, seed=[123])
    single.reset_vehicles([0], x0, throttle=0.6, seed=[123])
    assert np.array_equal(batch.state_array[[0, 2]], before[[0, 2]])
    for _ in range(50):
        batch.step_arrays(0.6, 0.02)
        single.step_arrays(0.6, 0.02)
    assert np.array_equal(batch.state_array[1], single.state_array[0])


def test_mass_scale_equals_scaled_mass_and_inertia(database):
    """mass_scale s (applied as loads / s) against a simulator whose mass and inertia are
    multiplied by s (the rigid-body equations themselves): equal to rounding."""
    s = 1.3
    a, b = _sim(database, record=False, mass_scale=s), _sim(database, record=False)
    rb = b.rigid_body
    b.rigid_body = RigidBodyParams(rb.mass_kg * s, rb.inertia_kgm2 * s, rb.gravity_ned_mps2)
    for sim in (a, b):
        sim.reset_vehicles([0], _airborne(1), throttle=0.5, seed=[3])
        sim.step_arrays(0.7, [0.05, -0.05, 0.02, 0.0], n_steps=250)
    np.testing.assert_allclose(a.state_array, b.state_array, rtol=1e-9, atol=1e-9)


def _first_step_rates(database, **variation):
    """Velocity and body-rate change over one 0.1 ms step from rest in the air, no wind."""
    sim = Simulator.from_vehicle("twing", database=database, dt=1e-4, **variation)
    sim.reset_vehicles([0], _airborne(1), throttle=0.8)
    sim.step_arrays(0.8, 0.0)
    log = sim.log()
    return (sim.state_array[0].copy(), log["aero_force_body_N"][0],
            log["aero_moment_body_Nm"][0], sim)


def test_aero_scale_and_cg_offset_first_step(database):
    """Over one short step from rest, dv = dt (R a F / m + g) and J dω = dt (a M - d × a F):
    the reference is Newton-Euler with the looked-up loads (logged unscaled)."""
    dt = 1e-4
    x1, f, m, sim = _first_step_rates(database)
    x2, f2, m2, _ = _first_step_rates(database, aero_scale=1.5, cg_offset_m=(0.0, 0.01, 0.0))
    np.testing.assert_array_equal(f, f2)  # the log keeps the raw lookup
    g = sim.rigid_body.gravity_ned_mps2
    # body X (thrust) is up: R maps body x to -NED z
    for x, a in ((x1, 1.0), (x2, 1.5)):
        np.testing.assert_allclose(x[5], dt * (-a * f[0] / sim.rigid_body.mass_kg + g[2]),
                                   rtol=2e-3)
    d = np.array([0.0, 0.01, 0.0])
    expected = sim.rigid_body.inertia_inv_per_kgm2 @ (1.5 * m - np.cross(d, 1.5 * f)) * dt
    np.testing.assert_allclose(x2[10:13], expected, rtol=2e-3, atol=1e-9)


def test_variation_validation(database):
    sim = _sim(database, record=False)
    with pytest.raises(ValueError, match="mass_scale"):
        sim.set_variation(mass_scale=0.0)
    with pytest.raises(ValueError, match="cg_offset_m"):
        sim.set_variation(cg_offset_m=(0.0, np.nan, 0.0))
