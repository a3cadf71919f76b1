"""Trim and linearisation (twing_sim.sim.trim) on the test database.

References: the still-air hover throttle 0.583 is the propeller issue's power-matched value
for half the weight per engine in still air (tests/aero/test_propeller.py, the blade designed to the
paper's hover point); a crosswind on the belly must be balanced by leaning into it (force
balance: T sin(tilt) = drag); the attitude kinematics rows of A are exact (d position / dt =
velocity, d phi / dt = body rate at zero trim rate), so they test the linearisation's
bookkeeping independently of the aero.

Trim and the Simulator are one model (``PlantModel.derivative`` is the step kernel's stage
evaluation): an RK4 step built in Python from ``derivative`` equals the Simulator's step bit
for bit, with a CG offset and mass / aero scales; the linearisation matches finite differences
of the Simulator's steps; the Simulator holds a trim point to within what its residual allows.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from twing_sim.cli import main
from twing_sim.database import cache as aero_cache
from twing_sim.database.lookup import AeroTables
from twing_sim.plant.rigid_body import I_QUAT, normalize_quaternions, rk4_combine, rk4_stage
from twing_sim.plant.wind import WindParams
from twing_sim.sim.simulator import Simulator
from twing_sim.sim.state import Commands, State
from twing_sim.sim.trim import (
    ERROR_STATE_LABELS,
    NOMINAL_VARIATION,
    PlantModel,
    compose_state,
    error_state,
    linearize,
    trim_hover,
    trim_level,
)
from twing_sim.vehicle.model import load_vehicle

STILL_AIR_HOVER_THROTTLE = 0.583  # propeller issue: half the weight per engine, still air
VARIATION = {"mass_scale": 1.08, "aero_scale": 0.93, "cg_offset_m": (0.012, -0.006, 0.004)}


@pytest.fixture(scope="module")
def model(database):
    return PlantModel.from_parts(load_vehicle("twing"), AeroTables.load(database))


def _accelerations(model, point):
    d = model.derivative(point.state, point.inputs, point.wind_ned_mps)
    return d[3:6], d[10:13]


def test_derivative_hands_the_kernel_writeable_arrays(model, monkeypatch):
    """``stage_derivative`` gets writeable C-contiguous float64 arrays for one state and for
    several, whatever the caller passes (read-only state, broadcast inputs and wind): numba
    compiles a read-only array as another type, so a read-only one would compile the whole
    stage evaluation a second time in a fresh install (issue 17 item 1)."""
    import twing_sim.sim.trim as trim

    seen = []
    real = trim.stage_derivative

    def recording(plant, *arrays):
        seen.append([(a.flags.writeable, a.flags.c_contiguous, a.dtype) for a in arrays])
        return real(plant, *arrays)

    monkeypatch.setattr(trim, "stage_derivative", recording)
    h = trim_hover(model)
    state = h.state.copy()
    state.flags.writeable = False
    one = model.derivative(state, h.inputs, np.array([-3.0, 0.0, 0.0]))
    many = model.derivative(np.stack([h.state] * 3), h.inputs)
    assert one.shape == (13,) and many.shape == (3, 13)
    assert len(seen) > 2  # the trim's own evaluations, then these two
    assert all(flags == (True, True, np.float64) for call in seen for flags in call)


@pytest.mark.parametrize("kind", ["hover in a crosswind", "level flight"])
def test_trim_jacobian_points_are_one_plant_call(model, monkeypatch, kind):
    """The solver's finite-difference Jacobian evaluates its six points in one batched
    ``derivative`` call (``trim._one_call``), not six: the same trim bit for bit as scipy's
    own point-by-point evaluation (``map``), in well under half the plant calls."""
    import twing_sim.sim.trim as trim

    real = trim.stage_derivative

    def solve():
        calls = []

        def counting(plant, xs, *arrays):
            calls.append(len(xs))
            return real(plant, xs, *arrays)

        monkeypatch.setattr(trim, "stage_derivative", counting)
        point = (trim_hover(model, (-4.0, 0.0, 0.0), psi_rad=0.0) if kind.startswith("hover")
                 else trim_level(model, 20.0))
        return point, calls

    batched, batched_calls = solve()
    monkeypatch.setattr(trim, "_one_call", lambda rows: map)  # scipy's point by point
    single, single_calls = solve()
    assert batched.converged and single.converged
    for name in ("state", "inputs"):
        assert np.array_equal(getattr(batched, name), getattr(single, name)), name
    assert batched.residual == single.residual
    assert set(single_calls) == {1} and 6 in batched_calls  # six Jacobian points in a call
    assert sum(batched_calls) == sum(single_calls)  # the same points, fewer calls
    assert len(batched_calls) < 0.5 * len(single_calls)


def test_still_air_hover(model):
    h = trim_hover(model)
    assert h.converged and not h.saturated
    throttle = h.inputs[:2]
    assert throttle[0] == pytest.approx(throttle[1], abs=1e-9)
    assert abs(throttle[0] - STILL_AIR_HOVER_THROTTLE) <= 0.05
    assert math.degrees(h.pitch_from_horizontal_rad) == pytest.approx(90.0, abs=1.0)
    acc, alpha = _accelerations(model, h)  # independent re-evaluation of the balance
    assert np.max(np.abs(acc)) < 1e-6 and np.max(np.abs(alpha)) < 1e-6


def test_crosswind_hover_leans_into_the_wind(model):
    still = trim_hover(model)
    h = trim_hover(model, (-6.096, 0.0, 0.0))  # 20 ft/s from the north, onto the belly
    assert h.converged
    assert 5.0 < math.degrees(h.tilt_into_wind_rad) < 30.0
    body_x = h.state[6:10]
    w, x, y, z = body_x
    lean_north = 2.0 * (x * z + w * y)  # north component of body X
    assert lean_north > 0.05  # toward the wind's source
    acc, alpha = _accelerations(model, h)
    assert np.max(np.abs(acc)) < 1e-6 and np.max(np.abs(alpha)) < 1e-6
    # the wing's lift in the crosswind unloads the propellers a little
    assert h.inputs[0] < still.inputs[0]


def test_hover_trim_rotates_with_the_wind(model):
    north = trim_hover(model, (-6.096, 0.0, 0.0))
    east = trim_hover(model, (0.0, -6.096, 0.0))  # from the east: the belly turns east
    np.testing.assert_allclose(east.inputs, north.inputs, atol=1e-6)
    assert east.tilt_into_wind_rad == pytest.approx(north.tilt_into_wind_rad, abs=1e-6)


@pytest.mark.parametrize("speed", [25.0, 30.0])
def test_level_flight(model, speed):
    t = trim_level(model, speed)
    assert t.converged and not t.saturated
    assert 0.0 < math.degrees(t.pitch_from_horizontal_rad) < 20.0
    np.testing.assert_allclose(t.state[3:6], [speed, 0.0, 0.0])
    acc, alpha = _accelerations(model, t)
    assert np.max(np.abs(acc)) < 1e-6 and np.max(np.abs(alpha)) < 1e-6


@pytest.mark.slow
def test_level_flight_25_to_55_on_the_medium_database():
    path = aero_cache.load_or_build("twing", grid="medium")
    m = PlantModel.from_parts(load_vehicle("twing"), AeroTables.load(path))
    for speed in (25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0):
        t = trim_level(m, speed)
        assert t.converged and not t.saturated, speed


def test_error_state_round_trip():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(size=6), [0.9, 0.1, 0.3, -0.2], rng.normal(size=3)])
    x[6:10] /= np.linalg.norm(x[6:10])
    dx = rng.normal(scale=0.1, size=12)
    np.testing.assert_allclose(error_state(compose_state(x, dx), x), dx, atol=1e-12)


def test_linearisation(model):
    h = trim_hover(model)
    sys_ = linearize(model, h)
    assert list(sys_.state_labels) == list(ERROR_STATE_LABELS)
    assert list(sys_.input_labels) == list(model.input_labels)
    a, b = sys_.A, sys_.B
    np.testing.assert_allclose(a[0:3, 3:6], np.eye(3), atol=1e-9)
    np.testing.assert_allclose(a[6:9, 9:12], np.eye(3), atol=1e-6)
    # a throttle increase accelerates up (-D) and elevon inputs pitch the vehicle
    assert b[5, 0] < 0.0 and b[5, 1] < 0.0
    assert abs(b[10, 2]) > 1.0
    # against a central difference with a 10x larger step, in the crosswind (V = 6 m/s: away
    # from the V = 0 kink of the (V, alpha, beta) table axes)
    c = trim_hover(model, (-6.096, 0.0, 0.0))
    a_c = linearize(model, c).A
    for k in (3, 5, 7):  # vn, vd, phi_y
        dx = np.zeros(12)
        dx[k] = 1e-3
        fp = model.derivative(compose_state(c.state, dx), c.inputs, c.wind_ned_mps)
        fm = model.derivative(compose_state(c.state, -dx), c.inputs, c.wind_ned_mps)
        np.testing.assert_allclose((fp - fm)[3:6] / 2e-3, a_c[3:6, k], rtol=0.05, atol=2e-3)
    eig = np.linalg.eigvals(a)
    assert np.sum(np.abs(eig) < 1e-6) >= 3  # position integrators (and heading)
    assert np.max(eig.real) > 0.05  # an open-loop unstable hover mode: it needs control


def test_cli_trim_and_linearize_json(database, capsys):
    assert main(["trim", "--vehicle", "twing", "--wind", "6.096", "--database",
                 str(database), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    t = doc["trim"]
    assert t["kind"] == "hover" and t["converged"]
    assert set(t["controls"]) == {"throttle_port", "throttle_starboard", "elevon_port_rad",
                                  "elevon_starboard_rad", "rudder_port_rad",
                                  "rudder_starboard_rad"}
    assert t["tilt_into_wind_deg"] > 5.0
    assert main(["linearize", "--vehicle", "twing", "--database", str(database),
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["states"] == list(ERROR_STATE_LABELS)
    assert np.array(doc["A"]).shape == (12, 12) and np.array(doc["B"]).shape == (12, 6)
    assert all(len(e) == 2 for e in doc["eigenvalues"]) and len(doc["eigenvalues"]) == 12
    assert main(["trim", "--vehicle", "twing", "--airspeed", "25", "--wind", "3",
                 "--database", str(database)]) == 2


def _varied_sim(database, batch, dt, wind=(0.0, 0.0, 0.0)):
    """A Simulator with ``VARIATION`` and a steady ``wind`` (no turbulence, no gusts)."""
    return Simulator(load_vehicle("twing"), AeroTables.load(database), batch=batch, dt=dt,
                     wind=WindParams.from_config(steady_ned_mps=wind), record=True, **VARIATION)


def _step_from(sim, rows, inputs):
    """The Simulator's state after one step from ``rows`` (k, 13) with the effective
    throttles and deflections at ``inputs`` (k, n_u) and commanded there (so they hold)."""
    n = sim.n_prop
    sim.reset_vehicles(np.arange(len(rows)), rows, throttle=inputs[:, :n],
                       deflection_rad=inputs[:, n:])
    sim.step_arrays(inputs[:, :n], inputs[:, n:])
    return sim.state_array.copy()


def test_trim_derivative_is_the_simulators_stage_derivative(database):
    """An RK4 step assembled from ``PlantModel.derivative`` (rigid_body's rk4_stage /
    rk4_combine, the kernel's own arithmetic) equals the Simulator's step bit for bit, at
    hover and level-flight states with rates, in a steady wind, with a CG offset and mass /
    aero scales: the two evaluate one f(x, u). The nominal model misses the variation."""
    dt, wind = 0.004, np.array([-3.0, 1.5, 0.2])
    sim = _varied_sim(database, 6, dt, wind)
    truth = PlantModel.from_simulator(sim, nominal=False)
    np.testing.assert_array_equal(truth.variation, sim.variation[0])
    nominal = PlantModel.from_simulator(sim)
    np.testing.assert_array_equal(nominal.variation, NOMINAL_VARIATION)
    hover, level = trim_hover(nominal), trim_level(nominal, 25.0)
    rng = np.random.default_rng(7)
    rows, inputs = [], []
    for point in (hover, hover, hover, level, level, level):
        x = point.state.copy()
        x[2] -= rng.uniform(0.0, 20.0)  # 10 .. 30 m up: airborne
        x[3:6] += rng.normal(scale=2.0, size=3)
        x[6:10] = compose_state(x, np.r_[np.zeros(6), rng.normal(scale=0.2, size=3),
                                         np.zeros(3)])[6:10]
        x[10:13] = rng.normal(scale=0.5, size=3)
        rows.append(x)
        inputs.append(point.inputs + np.r_[rng.uniform(-0.1, 0.1, 2),
                                           rng.uniform(-0.1, 0.1, 4)])
    rows, inputs = np.array(rows), np.array(inputs)
    x1 = _step_from(sim, rows, inputs)
    np.testing.assert_array_equal(sim.log()["wind_ned_mps"][-1], np.tile(wind, (6, 1)))

    def rk4(model):
        x, half = sim.state_array.copy(), 0.5 * dt
        x[:] = rows
        normalize_quaternions(x, I_QUAT)  # as reset_vehicles does
        k1 = model.derivative(x, inputs, wind)
        k2 = model.derivative(rk4_stage(x, k1, half, np.empty_like(x)), inputs, wind)
        k3 = model.derivative(rk4_stage(x, k2, half, np.empty_like(x)), inputs, wind)
        k4 = model.derivative(rk4_stage(x, k3, dt, np.empty_like(x)), inputs, wind)
        return normalize_quaternions(rk4_combine(x, k1, k2, k3, k4, dt, np.empty_like(x)),
                                     I_QUAT)

    np.testing.assert_array_equal(rk4(truth), x1)
    # the variation matters: without it the rates after the step are visibly off
    assert np.max(np.abs(rk4(nominal)[:, 10:13] - x1[:, 10:13])) > 1e-3


def test_linearisation_matches_finite_differences_of_the_simulator(database):
    """Central differences of one Simulator step of dt from the trim (state and inputs
    perturbed) against the linear model's exp(A dt) and int_0^dt exp(A s) ds B (RK4 is exact
    to O(dt^5) for a linear system; the nonlinearity is O(eps^2)): they agree to the rounding
    of the finite differences, about 2e-16 x 10 m / (2 eps dt) = 1e-7 (the position rows), far
    inside 1e-5 max|A|. The nominal model's A differs from the varied plant's by O(1)."""
    from scipy.linalg import expm

    dt, eps, wind = 1e-3, 1e-5, np.array([-6.096, 0.0, 0.0])  # the V = 0 kink avoided
    sim = _varied_sim(database, 2 * 12 + 2 * 6, dt, wind)
    truth = PlantModel.from_simulator(sim, nominal=False)
    trim = trim_hover(truth, wind)
    lin = linearize(truth, trim)
    a, b = lin.A, lin.B
    rows = np.concatenate([compose_state(trim.state, np.eye(12) * eps),
                           compose_state(trim.state, -np.eye(12) * eps),
                           np.tile(trim.state, (12, 1))])
    inputs = np.concatenate([np.tile(trim.inputs, (24, 1)), trim.inputs + np.eye(6) * eps,
                             trim.inputs - np.eye(6) * eps])
    e = error_state(_step_from(sim, rows, inputs), trim.state)
    phi = (e[0:12] - e[12:24]).T / (2.0 * eps)
    gamma_b = (e[24:30] - e[30:36]).T / (2.0 * eps)
    phi_lin = expm(a * dt)
    gamma_lin = sum(np.linalg.matrix_power(a * dt, k) / math.factorial(k + 1)
                    for k in range(6)) @ b * dt
    scale_a = np.max(np.abs(a))
    np.testing.assert_allclose((phi - np.eye(12)) / dt, (phi_lin - np.eye(12)) / dt,
                               rtol=0.0, atol=1e-5 * scale_a)
    np.testing.assert_allclose(gamma_b / dt, gamma_lin / dt, rtol=0.0,
                               atol=1e-5 * np.max(np.abs(b)))
    nominal = PlantModel.from_simulator(sim)
    assert np.max(np.abs(linearize(nominal, trim_hover(nominal, wind)).A - a)) > 0.1


@pytest.mark.parametrize("kind", ["hover", "level"])
def test_the_simulator_holds_a_trim_point(database, kind):
    """The Simulator started at a trim of its own varied model (CG offset, scales), the
    commands held at the trim's, stays there: after T the velocity moves by at most
    residual T and the rates by 2 residual T (the trim's weights count rad/s^2 over a 0.5 m
    arm), plus rounding, grown by at most exp(lambda_max T) through the open-loop unstable
    modes. The nominal model's trim (CG and scales ignored) drifts away at once."""
    dt, steps = 0.004, 50
    t = steps * dt
    wind = np.array([0.0, -4.0, 0.0]) if kind == "hover" else np.zeros(3)
    sim = _varied_sim(database, None, dt, wind)
    n = sim.n_prop

    def trim_and_hold(model):
        point = trim_hover(model, wind) if kind == "hover" else trim_level(model, 25.0)
        assert point.converged
        x, u = point.state, point.inputs
        sim.reset(State(0.0, x[0:3], x[3:6], x[6:10], x[10:13], np.zeros(n), u[n:]),
                  throttle=u[:n])
        sim.run(steps, Commands(throttle=u[:n], surfaces_rad=u[n:]))
        x1 = sim.state_array[0]
        return point, np.max(np.abs(x1[3:6] - x[3:6])), np.max(np.abs(x1[10:13] - x[10:13]))

    truth = PlantModel.from_simulator(sim, nominal=False)
    point, dv, dw = trim_and_hold(truth)
    lam = float(np.max(np.linalg.eigvals(linearize(truth, point).A).real))
    growth = math.exp(max(0.0, lam) * t)
    floor = 1e-12  # rounding over the steps
    assert dv <= (point.residual * t + floor) * growth
    assert dw <= (2.0 * point.residual * t + floor) * growth
    _, dv, dw = trim_and_hold(PlantModel.from_simulator(sim))
    assert dv > 1e-2 and dw > 1e-2
