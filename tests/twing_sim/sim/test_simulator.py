"""Simulator: public names, the default reset (standing on the tail), standing still at idle,
lift-off at full throttle, batch == single runs bit for bit, divergence detection, speed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twing_sim.plant.wind import Gust, WindParams
from twing_sim.sim.simulator import Commands, SimulationDiverged, Simulator, State


def _sim(database, **kw):
    return Simulator.from_vehicle("twing", database=database, **kw)


def _rotate(q, v):
    w, x, y, z = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return r @ v


def test_public_names():
    assert [f.name for f in dataclasses.fields(Commands)] == ["throttle", "surfaces_rad"]
    assert [f.name for f in dataclasses.fields(State)] == [
        "t_s", "position_ned_m", "velocity_ned_mps", "quat_body_to_ned_wxyz",
        "omega_body_radps", "rpm", "surface_deflection_rad"]
    c = Commands()
    assert np.all(c.throttle == 0.0) and np.all(c.surfaces_rad == 0.0)
    with pytest.raises(ValueError, match="throttle"):
        Commands(throttle=[np.nan, 0.0])
    # every size and kind of non-finite value (a few values are checked through Python's
    # floats, a batch through numpy)
    for bad in (np.inf, [0.0, -np.inf], np.full((64, 2), 0.5) + np.eye(64, 2) * np.nan):
        with pytest.raises(ValueError, match="surfaces_rad"):
            Commands(surfaces_rad=bad)
    assert Commands(surfaces_rad=np.full((64, 4), 0.1)).surfaces_rad.shape == (64, 4)
    import twing_sim
    assert twing_sim.Simulator is Simulator and twing_sim.State is State
    assert twing_sim.Commands is Commands


def test_reset_standing_on_tail(database):
    sim = _sim(database, dt=0.001)
    s = sim.reset()
    assert s.t_s == 0.0
    np.testing.assert_allclose(_rotate(s.quat_body_to_ned_wxyz, [1.0, 0.0, 0.0]),
                               [0.0, 0.0, -1.0], atol=1e-15)
    assert np.all(s.velocity_ned_mps == 0.0) and np.all(s.omega_body_radps == 0.0)
    feet = sim.ground.foot_position_body_m
    z = s.position_ned_m[2] + np.array([_rotate(s.quat_body_to_ned_wxyz, f)[2] for f in feet])
    deflection = sim.rigid_body.mass_kg * 9.80665 / np.sum(sim.ground.stiffness_Npm)
    np.testing.assert_allclose(z, deflection, atol=1e-12)  # every foot at the static deflection
    assert s.rpm.shape == (2,) and s.surface_deflection_rad.shape == (4,)


def test_stands_still_at_idle(database):
    # dt = 1 ms: the ground model's regularised friction is stable with RK4 up to ~1.3 ms.
    sim = _sim(database, dt=0.001, seed=0)
    s0 = sim.reset()
    s = sim.run(10_000)
    assert s.t_s == pytest.approx(10.0)
    assert np.linalg.norm(s.position_ned_m - s0.position_ned_m) < 0.01
    speed = np.linalg.norm(sim.log()["state"][:, 3:6], axis=1)
    assert speed[-1000:].max() < 1e-3  # no jitter growth: quiet over the last second
    assert speed[-1000:].max() <= speed[:1000].max() + 1e-9
    np.testing.assert_allclose(_rotate(s.quat_body_to_ned_wxyz, [1.0, 0.0, 0.0]),
                               [0.0, 0.0, -1.0], atol=1e-4)


def test_full_throttle_lifts_off(database):
    sim = _sim(database, dt=0.001, seed=0)
    s0 = sim.reset()
    s = sim.run(2000, Commands(throttle=1.0))
    assert s0.position_ned_m[2] - s.position_ned_m[2] > 1.0  # climbed more than 1 m in 2 s
    assert np.all(s.rpm > 2.0 * s0.rpm)
    log = sim.log()
    assert log["t_s"].shape == (2000,) and log["state"].shape == (2000, 13)
    assert log["aero_force_body_N"][-1, 0] > sim.rigid_body.mass_kg * 9.80665  # thrust > W


def test_batch_equals_single_runs(database):
    wind = WindParams.from_config(speed_mps=3.0, direction_from_deg=250.0,
                                  turbulence="moderate",
                                  gusts=[Gust(1.0, 2.0, (0.0, 2.0, -1.0))])
    seeds = [11, 12, 13, 14]
    throttle = np.array([[0.6, 0.6], [0.8, 0.7], [0.7, 0.9], [1.0, 1.0]])
    surfaces = np.array([[0.0, 0.0, 0.0, 0.0], [0.1, -0.1, 0.0, 0.0],
                         [0.0, 0.0, 0.2, 0.2], [-0.2, -0.2, 0.1, -0.1]])
    n = 5000  # more steps than one block of pre-drawn normals (4096 rows)
    batch = _sim(database, batch=4, seed=seeds, wind=wind)
    sb = batch.run(n, Commands(throttle, surfaces))
    lb = batch.log()
    for i, s in enumerate(seeds):
        one = _sim(database, seed=s, wind=wind)
        s1 = one.run(n, Commands(throttle[i], surfaces[i]))
        for f in dataclasses.fields(State):
            a, b = np.asarray(getattr(sb, f.name))[i], np.asarray(getattr(s1, f.name))
            assert np.array_equal(a, b), f.name
        l1 = one.log()
        for key, a in lb.items():
            assert np.array_equal(a[:, i], l1[key]), key
    assert np.ptp(lb["wind_ned_mps"][:, 0, 2]) > 0.1  # the turbulence is on
    assert not np.array_equal(lb["state"][:, 0], lb["state"][:, 3])


def test_parallel_equals_serial(database):
    wind = WindParams.from_config(speed_mps=4.0, direction_from_deg=10.0, turbulence="light")
    cmd = Commands(throttle=np.linspace(0.5, 1.0, 16)[:, None] * [1.0, 0.9])
    runs = []
    for parallel in (False, True):
        sim = _sim(database, batch=16, seed=5, wind=wind, parallel=parallel)
        sim.run(500, cmd)
        runs.append((sim.state(), sim.log()))
    for f in dataclasses.fields(State):
        assert np.array_equal(getattr(runs[0][0], f.name), getattr(runs[1][0], f.name))
    for key, a in runs[0][1].items():
        assert np.array_equal(a, runs[1][1][key]), key


def test_new_wind_parameters_update_the_held_step_in_place(database):
    """A vector env sets new wind at every episode reset: with the same shapes the held
    step's wind arrays take the values in place (no rebuild of every group's kernel
    arguments), bit for bit what a rebuilt step flies, and neither the old nor the new
    ``WindParams``' own arrays are written; new shapes (another gust count) rebuild."""
    n = 3
    start = State(0.0, [0.0, 0.0, -50.0], [6.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0], np.zeros(2), np.zeros(4))
    first = WindParams.from_config(speed_mps=4.0, direction_from_deg=90.0,
                                   turbulence="moderate", batch=n)
    second = dataclasses.replace(first, steady_ned_mps=np.tile([-2.0, 3.0, 0.5], (n, 1)),
                                 w20_mps=np.array([0.5, 1.0, 2.0]))
    kept = {k: np.array(v) for k, v in dataclasses.asdict(first).items()
            if isinstance(v, np.ndarray)}
    runs = []
    for rebuild in (False, True):
        sim = _sim(database, batch=n, wind=first, seed=7)
        sim.reset(start)
        sim.run(50, Commands(throttle=0.6))
        held = sim._call[3]
        sim.set_wind_params(second)
        if rebuild:
            sim._call = None  # the next step builds its kernel arguments afresh
        else:
            assert sim._call[1] is second and sim._call[3] is held  # updated in place
        sim.run(150, Commands(throttle=0.6))
        runs.append(sim.log())
    for key, a in runs[0].items():
        assert np.array_equal(a, runs[1][key]), key
    assert not np.array_equal(runs[0]["wind_ned_mps"][60:, 0], runs[0]["wind_ned_mps"][:40, 0])
    assert all(np.array_equal(getattr(first, k), v) for k, v in kept.items())
    assert np.array_equal(second.steady_ned_mps, np.tile([-2.0, 3.0, 0.5], (n, 1)))
    gusty = WindParams.from_config(gusts=[Gust(1.0, 2.0, (0.0, 2.0, 0.0))], batch=n)
    sim.set_wind_params(gusty)  # one gust a vehicle, where there were none: rebuilt
    assert sim._call[1] is not gusty
    sim.run(10)
    assert sim._call[1] is gusty


def test_divergence_names_step_and_quantity(database):
    sim = _sim(database, dt=0.001)
    sim.run(10)
    sim._x[0, 4] = np.nan  # inject a NaN east velocity
    with pytest.raises(SimulationDiverged, match=r"step 11 .*position_ned_m") as info:
        sim.run(5)
    assert info.value.step == 11 and info.value.vehicle == 0 and sim.steps == 10
    assert np.all(np.isfinite(sim._x[0, :4]))  # the state stays at the last finite step


def test_parallel_divergence_and_initial_state(database):
    sim = _sim(database, batch=8, parallel=True)
    sim.run(3)
    sim._x[5, 11] = np.inf  # pitch rate of vehicle 5
    with pytest.raises(SimulationDiverged, match="step 4 .* of vehicle 5") as info:
        sim.run(3)
    assert info.value.vehicle == 5
    with pytest.raises(RuntimeError, match="reset"):
        sim.run(1)
    start = State(2.0, [0.0, 0.0, -50.0], [10.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0], np.zeros(2), np.zeros(4))
    s = sim.reset(start)
    assert np.all(s.t_s == 2.0) and s.position_ned_m.shape == (8, 3)
    s = sim.run(250)  # 1 s at dt = 4 ms: clear of the ground, moving north
    np.testing.assert_allclose(s.t_s, 3.0)
    assert np.all(s.position_ned_m[:, 0] > 5.0) and np.all(s.position_ned_m[:, 2] < -40.0)


def test_parallel_groups_share_the_serial_step(database):
    """The parallel run steps groups of vehicles with the serial kernel's compiled entry:
    every group's held record has the whole batch's type (views of C-contiguous arrays stay
    C-contiguous), also after a vector env's episode reset replaced the wind parameters with
    arrays numba would type apart (Fortran-ordered, read-only): ``WindParams.kernel_args``
    makes them C-contiguous float64. The flight equals a simulator given those parameters
    from the start, and a serial one, bit for bit."""
    import numba as nb

    from twing_sim.sim.kernel import _run_steps

    n = 8
    start = State(0.0, [0.0, 0.0, -50.0], [8.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0], np.zeros(2), np.zeros(4))
    base = WindParams.from_config(batch=n)
    steady = np.asfortranarray(np.tile([-3.0, 1.0, 0.0], (n, 1)))  # (n, 3), Fortran order
    w20 = np.full(n, 2.0)
    w20.flags.writeable = False
    new = dataclasses.replace(base, steady_ned_mps=steady, w20_mps=w20)
    assert not steady.flags.c_contiguous and not w20.flags.writeable
    serial = _sim(database, batch=n, parallel=False, wind=base, seed=3)
    serial.reset(start)
    serial.run(5)
    serial_type = nb.typeof(serial._call[3][0])
    sim = _sim(database, batch=n, parallel=True, wind=base, seed=3)
    sim.reset(start)
    sim.run(5)
    sim.set_wind_params(new)
    sim.run(20)
    held = sim._call[3]
    assert len(held) == min(n, 4 * nb.get_num_threads()) > 1
    assert {nb.typeof(h) for h in held} == {serial_type}
    assert sim._call[2] is _run_steps.overloads[(*(nb.typeof(0),) * 3, serial_type)].entry_point
    ref = _sim(database, batch=n, parallel=True, wind=base, seed=3)
    ref.reset(start)
    ref.run(5)
    ref.set_wind_params(dataclasses.replace(new, steady_ned_mps=np.ascontiguousarray(steady),
                                            w20_mps=w20.copy()))
    ref.run(20)
    serial.set_wind_params(new)
    serial.run(20)
    assert np.array_equal(sim.state_array, ref.state_array)
    assert np.array_equal(sim.state_array, serial.state_array)
