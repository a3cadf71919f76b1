"""Trim and linearisation (twing_sim.sim.trim) on the test database.

References: the still-air hover throttle 0.583 is the propeller issue's power-matched value
for half the weight per engine in still air (tests/aero/test_propeller.py, the blade designed to the
paper's hover point); a crosswind on the belly must be balanced by leaning into it (force
balance: T sin(tilt) = drag); the attitude kinematics rows of A are exact (d position / dt =
velocity, d phi / dt = body rate at zero trim rate), so they test the linearisation's
bookkeeping independently of the aero.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from twing_sim.cli import main
from twing_sim.database import cache as aero_cache
from twing_sim.database.lookup import AeroTables
from twing_sim.sim.trim import (
    ERROR_STATE_LABELS,
    PlantModel,
    compose_state,
    error_state,
    linearize,
    trim_hover,
    trim_level,
)
from twing_sim.vehicle.model import load_vehicle

STILL_AIR_HOVER_THROTTLE = 0.583  # propeller issue: half the weight per engine, still air


@pytest.fixture(scope="module")
def model(database):
    return PlantModel.from_parts(load_vehicle("twing"), AeroTables.load(database))


def _accelerations(model, point):
    d = model.derivative(point.state, point.inputs, point.wind_ned_mps)
    return d[3:6], d[10:13]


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
