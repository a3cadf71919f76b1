"""Simulator: ground sub-steps at the default dt = 4 ms (standing still for 60 s, lift-off,
against the 1 ms run), divergence of overflowing states, the Commands cache, and the log
kept in blocks (memory ~ the raw data)."""

from __future__ import annotations

import dataclasses
import tracemalloc

import numpy as np
import pytest

from twing_sim.plant.wind import WindParams
from twing_sim.sim.simulator import Commands, SimulationDiverged, Simulator, State


def _rotation(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def test_ground_substeps_equal_the_1ms_run(database):
    """At 4 ms a grounded vehicle takes 4 RK4 sub-steps of 1 ms (GroundParams.rk4_stable_step
    1.35 ms x 0.75 margin); calm and idle (wind, servos, throttle constant) that is the same
    arithmetic as the dt = 1 ms run the ground model is stable at: equal bit for bit."""
    a = Simulator.from_vehicle("twing", database=database, dt=0.004, seed=0)
    b = Simulator.from_vehicle("twing", database=database, dt=0.001, seed=0)
    assert (a.ground_substeps, b.ground_substeps) == (4, 1)
    a.run(250)
    b.run(1000)
    assert np.array_equal(a.log()["state"], b.log()["state"][3::4])


def test_stands_still_at_4ms_for_60s_then_lifts_off(database):
    sim = Simulator.from_vehicle("twing", database=database, dt=0.004, seed=0)
    s0 = sim.reset()
    sim.run(15_000)  # 60 s in one call
    log = sim.log()
    x = log["state"]
    settled = x[250:]  # after 1 s: the idle thrust's sub-mm vertical settling is over
    assert np.abs(settled[:, 0:3] - settled[0, 0:3]).max() < 1e-3  # no drift: < 1 mm in 59 s
    assert np.sqrt(np.mean(settled[:, 3:6] ** 2)) < 1e-5  # no jitter (m/s)
    assert np.abs(settled[:, 10:13]).max() < 1e-5  # rad/s
    assert np.linalg.norm(x[-1, 0:3] - s0.position_ned_m) < 2e-3
    # What creep there is, is the regularised Coulomb law of twing_sim.plant.ground in steady
    # sliding: the idle aero side load F_h on mu N tanh(v / v_s), so v = v_s atanh(F_h/(mu N)).
    r = _rotation(x[-1, 6:10])
    f_ned = r @ log["aero_force_body_N"][-1]
    normal = sim.rigid_body.mass_kg * 9.80665 + f_ned[2]
    mu, v_s = sim.ground.friction_coefficient[0], sim.ground.slip_speed_mps
    creep = v_s * np.arctanh(np.hypot(f_ned[0], f_ned[1]) / (mu * normal))
    assert np.hypot(x[-1, 3], x[-1, 4]) == pytest.approx(creep, rel=0.05)
    s = sim.run(500, Commands(throttle=1.0))  # 2 s at full throttle
    assert s0.position_ned_m[2] - s.position_ned_m[2] > 1.0


def test_a_step_with_every_vehicle_on_the_ground_equals_a_mixed_batchs(database):
    """With every vehicle near the ground the kernel skips the step of all (its values for
    them are thrown away: only the sub-steps count); in a batch where one vehicle flies it is
    taken. A vehicle's values must not depend on which: a standing and a flying vehicle, in a
    batch and each alone (the standing one alone takes the shortcut at every step), bit for
    bit, in turbulence and with a throttle step that lifts the standing one off."""
    wind = WindParams.from_config(speed_mps=5.0, direction_from_deg=270.0,
                                  turbulence="moderate", batch=2)
    batch = Simulator.from_vehicle("twing", database=database, dt=0.004, batch=2,
                                   seed=[3, 4], wind=wind)
    start = batch.state()
    pos = np.array(start.position_ned_m, dtype=float)
    pos[1, 2] -= 20.0  # the second vehicle 20 m up
    start = dataclasses.replace(start, position_ned_m=pos)
    throttle = np.array([[0.3, 0.3], [0.57, 0.57]])
    runs = []
    for sim, first, rows in [(batch, start, slice(None))] + [
            (Simulator.from_vehicle("twing", database=database, dt=0.004, seed=seed,
                                    wind=WindParams.from_config(speed_mps=5.0,
                                                                direction_from_deg=270.0,
                                                                turbulence="moderate")),
             State(*(np.asarray(getattr(start, f.name))[i]
                     for f in dataclasses.fields(State))), i)
            for i, seed in enumerate([3, 4])]:
        sim.reset(first)
        sim.run(250, Commands(throttle=throttle[rows]))
        sim.run(250, Commands(throttle=np.where(throttle[rows] < 0.5, 0.8, 0.57)))
        runs.append(sim.log())
    assert runs[1]["state"][-1, 2] < start.position_ned_m[0, 2] - 0.1  # lifted off
    for i in range(2):
        for key, a in runs[0].items():
            assert np.array_equal(a[:, i], runs[1 + i][key]), (i, key)


def test_without_substeps_the_feet_chatter_at_4ms(database):
    """The failure the sub-steps remove (ground.py docstring): one RK4 step of 4 ms."""
    sim = Simulator.from_vehicle("twing", database=database, dt=0.004, seed=0)
    sim.ground_substeps = 1  # read when the kernel arguments are rebuilt (at a reset)
    sim.reset()
    sim.run(2500)
    v = sim.log()["state"][250:, 3:6]
    assert np.sqrt(np.mean(v ** 2)) > 1e-3


@pytest.mark.parametrize("batch", [None, 3])
def test_overflowing_rates_diverge_by_name(database, batch):
    sim = Simulator.from_vehicle("twing", database=database, batch=batch)
    start = State(0.0, [0.0, 0.0, -50.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0], np.zeros(2), np.zeros(4))
    sim.reset(start)
    x = sim.state_array.copy()
    x[-1, 10:13] = 1e15  # was a ZeroDivisionError in the renormalisation
    sim.reset_vehicles([sim.n - 1], x[-1:])
    with pytest.raises(SimulationDiverged, match="quat_body_to_ned_wxyz") as info:
        sim.run(10)
    assert info.value.step == 1 and info.value.vehicle == sim.n - 1
    assert sim.steps == 0 and np.array_equal(sim.state_array, x)


def test_commands_cache_follows_the_object(database):
    a = Simulator.from_vehicle("twing", database=database, seed=1, record=False)
    b = Simulator.from_vehicle("twing", database=database, seed=1, record=False)
    cmd = Commands(throttle=[0.7, 0.6], surfaces_rad=[0.1, 0.0, -0.1, 0.0])
    a.step(cmd)
    a.step_arrays(0.2, 0.0)  # other commands in the arrays: cmd must be applied again
    a.step(cmd)
    b.step(Commands(throttle=[0.7, 0.6], surfaces_rad=[0.1, 0.0, -0.1, 0.0]))
    b.run(1, Commands(throttle=0.2))
    b.step(Commands(throttle=[0.7, 0.6], surfaces_rad=[0.1, 0.0, -0.1, 0.0]))
    assert np.array_equal(a.state_array, b.state_array)
    with pytest.raises(ValueError, match="throttle"):
        a.step(Commands(throttle=[0.1, 0.2, 0.3]))
    s = a.step(cmd)
    assert s.t_s == pytest.approx(4 * a.dt)
    s.position_ned_m[0] = 99.0  # a State is a snapshot of its own
    assert a.state_array[0, 0] != 99.0


def test_log_blocks_memory_and_equality(database):
    """20,000 step() calls: the log's memory is ~ the raw rows (it was ~1.5 KB a step, one
    small chunk per call) in a handful of blocks, equal to one run() bit for bit."""
    n = 20_000
    a = Simulator.from_vehicle("twing", database=database, seed=2)
    cmd = Commands(throttle=0.3)
    a.step(cmd)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for _ in range(n - 1):
        a.step(cmd)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    raw = n * a._log.row_bytes
    assert a._log.rows == n and len(a._log.blocks) <= 12
    assert grown < 1.6 * raw and a._log.nbytes < 1.6 * raw
    b = Simulator.from_vehicle("twing", database=database, seed=2)
    b.run(n, cmd)
    la, lb = a.log(), b.log()
    assert all(np.array_equal(la[k], lb[k]) for k in la) and la["t_s"].shape == (n,)
    tail = a.log(start=n - 300)
    assert all(np.array_equal(tail[k], la[k][n - 300:]) for k in la)
    assert a.log(start=n)["state"].shape == (0, 13)


def test_a_reset_reuses_the_log_blocks(database):
    """After a reset the log starts empty and grows into the old log's blocks (no new
    memory for the same run again: a fresh block's first rows fault in zeroed pages); the
    log taken before the reset keeps its rows (``log()`` copies), and the new rows equal a
    fresh simulator's bit for bit."""
    a = Simulator.from_vehicle("twing", database=database, seed=4)
    cmd = Commands(throttle=0.7)
    a.run(3000, cmd)
    before = a.log()
    kept = {k: v.copy() for k, v in before.items()}
    blocks = {id(b.t_s) for b in a._log.blocks}
    a.reset()
    assert a._log.rows == 0 and a.log()["t_s"].shape == (0,)
    tracemalloc.start()
    start = tracemalloc.get_traced_memory()[0]
    a.run(3000, cmd)
    grown = tracemalloc.get_traced_memory()[0] - start
    tracemalloc.stop()
    assert {id(b.t_s) for b in a._log.blocks} == blocks  # the same blocks, refilled
    assert grown < 0.05 * a._log.nbytes  # (a new log: 1.0; the rest is the returned State's)
    held = a._log.nbytes
    assert all(np.array_equal(before[k], kept[k]) for k in kept)
    b = Simulator.from_vehicle("twing", database=database, seed=4)
    b.reset()  # the same turbulence draw as a's second run
    b.run(3000, cmd)
    la, lb = a.log(), b.log()
    assert all(np.array_equal(la[k], lb[k]) for k in la) and la["t_s"].shape == (3000,)
    a.reset()
    a.run(100, cmd)  # a shorter run takes the first block, the others stay spare
    assert a._log.rows == 100 and a.log()["t_s"].shape == (100,)
    assert len(a._log.blocks) == 1 and id(a._log.blocks[0].t_s) in blocks
    assert a._log.nbytes == held  # nothing new, the spares counted
