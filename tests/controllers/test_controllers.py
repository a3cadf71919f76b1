"""Controllers: mixer algebra and saturation, the compiled law against the numpy reference
(``twing_sim.sim.trim.error_state``), and the LQR designs' closed loops and margins.

References: an LQR state feedback has, at each input loop of the plant it was designed for,
a phase margin of at least 60 deg and an infinite upward gain margin (Safonov & Athans 1977,
for a diagonal R) — checked here on the design models (actuator lags included, the controller
knows them); closed-loop stability is checked from A - B K directly, not from control.lqr's
own pole list.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controllers.design import (
    _path_rotation,
    design_flight_schedule,
    design_hover_schedule,
)
from controllers.hover import HoverController, HoverReference
from controllers.lqr import path_error
from controllers.mixer import VIRTUAL_INPUTS, Mixer
from twing_sim.database import cache as aero_cache
from twing_sim.database.lookup import AeroTables
from twing_sim.sim.simulator import Simulator, State
from twing_sim.sim.trim import PlantModel, error_state, trim_hover
from twing_sim.vehicle.model import load_vehicle


@pytest.fixture(scope="module")
def model(twing, database):
    return PlantModel.from_parts(twing, AeroTables.load(database))


@pytest.fixture(scope="module")
def hover_schedule(model):
    return design_hover_schedule(model, load_vehicle("twing"))


def test_mixer_round_trip_and_signs(model):
    m = Mixer.from_model(model)
    v = np.array([0.5, 0.1, 0.05, -0.02, 0.03, 0.01])
    u = m.matrix @ v
    np.testing.assert_allclose(m.to_virtual(u), v, atol=1e-12)
    # differential = starboard - port
    assert u[1] - u[0] == pytest.approx(0.1)
    names = model.surface_names
    o = model.n_prop
    assert u[o + names.index("elevon_starboard")] - u[o + names.index("elevon_port")] \
        == pytest.approx(-0.02)


def test_mixer_saturation_keeps_the_throttle_difference(model):
    m = Mixer.from_model(model)
    r = m.mix([0.98, 0.2, 0.0, 0.0, 0.0, 0.0])  # stbd would be 1.08
    assert r.inputs[1] == pytest.approx(1.0) and r.inputs[0] == pytest.approx(0.8)
    assert r.saturated[0] and not r.saturated[1]
    r = m.mix([0.5, 0.0, 2.0, 0.0, 0.0, 0.0])  # elevons past their travel
    assert np.all(r.inputs[2:4] <= model.surface_limits_rad[:2, 1] + 1e-12)
    assert r.saturated[2]
    assert not m.mix([0.5, 0.0, 0.01, 0.0, 0.0, 0.0]).saturated.any()


def test_compiled_path_error_matches_the_reference():
    rng = np.random.default_rng(7)
    for _ in range(20):
        x, xr = rng.normal(size=13), rng.normal(size=13)
        x[6:10] /= np.linalg.norm(x[6:10])
        xr[6:10] /= np.linalg.norm(xr[6:10])
        psi = rng.uniform(-math.pi, math.pi)
        out = np.empty(12)
        path_error(x, xr, psi, out)
        np.testing.assert_allclose(out, _path_rotation(psi) @ error_state(x, xr), atol=1e-12)


def _check_design(point):
    a_cl = point.a - point.b @ point.gain
    assert np.max(np.linalg.eigvals(a_cl).real) < -1e-3
    for name, m in point.margins.items():
        if np.allclose(point.gain[VIRTUAL_INPUTS.index(name)], 0.0, atol=1e-9):
            continue
        assert m["phase_margin_deg"] is None or m["phase_margin_deg"] >= 59.0, (name, m)


def test_lqr_gain_is_python_controls_lqr(hover_schedule):
    """``lqr_gain`` gives python-control's ``lqr`` gain and closed-loop poles bit for bit
    (its scipy method, the one it uses without slycot: the Riccati equation solved by scipy,
    as lqr_gain does), on every hover design's model and the design's own weights."""
    import control

    from controllers.design import HoverWeights, lqr_gain

    w = HoverWeights()
    q = np.diag(1.0 / np.square([w.position_m] * 2 + [w.altitude_m] + [w.velocity_mps] * 2
                                + [w.vertical_velocity_mps] + [w.attitude_rad] * 3
                                + [w.rate_radps] * 3 + [w.integral_m_s] * 3
                                + [w.actuator_state] * 6))
    r = np.diag(1.0 / np.square([w.throttle, w.throttle_diff] + [w.surface_rad] * 4))
    for point in hover_schedule.points:
        gain, poles = lqr_gain(point.a, point.b, q, r)
        want_gain, _, want_poles = control.lqr(point.a, point.b, q, r, method="scipy")
        assert np.array_equal(gain, want_gain) and np.array_equal(poles, want_poles)
        assert np.array_equal(gain, point.gain)  # what the design holds


def test_a_design_does_not_import_python_control(database):
    """Designing and flying a controller never imports python-control (~1 s of a scenario
    start: matplotlib and scipy.signal); only ``linearize`` and the loop margins need it."""
    code = ("import sys\n"
            "from twing_sim.sim.simulator import Simulator\n"
            "from twing_sim.sim.trim import PlantModel\n"
            "from controllers.hover import HoverController\n"
            f"sim = Simulator.from_vehicle('twing', database={str(database)!r})\n"
            "HoverController.design(PlantModel.from_simulator(sim), sim.vehicle, 0.008)\n"
            "print(sorted(m for m in sys.modules if m == 'control' or m.startswith('control.')))\n")
    root = Path(__file__).resolve().parents[2]
    path = os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=600, check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]"


def test_margins_are_computed_when_first_read(model, monkeypatch):
    """A design computes its loop margins only when they are read (flying never does), once,
    and they are ``loop_margins`` of the point."""
    import controllers.design as design

    calls = []
    real = design.loop_margins
    monkeypatch.setattr(design, "loop_margins", lambda point: calls.append(point) or real(point))
    point = design_hover_schedule(model, load_vehicle("twing"), winds_mps=(3.0,)).points[0]
    assert calls == []
    first = point.margins
    assert point.margins is first and calls == [point]
    assert first == real(point) and set(first) == set(VIRTUAL_INPUTS)


def test_hover_designs_stable_with_lqr_margins(hover_schedule):
    assert [p.schedule_value for p in hover_schedule.points] == [0.0, 2.0, 4.0, 6.096, 8.0]
    tilts = [p.trim.tilt_into_wind_rad for p in hover_schedule.points]
    assert np.all(np.diff(tilts) > 0.0)  # more wind, more lean
    for p in hover_schedule.points:
        _check_design(p)


def test_flight_designs_cover_the_corridor(model):
    s = design_flight_schedule(model, load_vehicle("twing"))
    pitch = [math.degrees(p.trim.pitch_from_horizontal_rad) for p in s.points]
    assert pitch[0] == pytest.approx(90.0, abs=1.0) and pitch[-1] < 15.0
    assert np.all(np.diff(pitch) < 0.5)  # the nose comes down as the speed builds
    for p in s.points:
        _check_design(p)


@pytest.mark.slow  # a 27 s closed-loop run; the hover scenarios fly the same law in the default run
def test_hover_controller_holds_the_trim_and_rejects_an_offset(model, hover_schedule):
    """From the still-air trim with a 1 m offset: back within 5 cm after 15 s."""
    db = aero_cache.test_database()
    sim = Simulator.from_vehicle("twing", database=db, seed=0)
    ctl = HoverController(hover_schedule, Mixer.from_model(model), model.n_prop, 0.008)
    h = trim_hover(model)
    st = sim.reset(State(0.0, np.array([1.0, -0.5, -10.0]), np.zeros(3), h.state[6:10],
                         np.zeros(3), np.zeros(2), h.inputs[2:]), throttle=h.inputs[:2])
    ref = HoverReference(np.array([0.0, 0.0, -10.0]), 0.0)
    ctl.match(st, ref, h.inputs)
    for _ in range(int(15.0 / 0.008)):
        st = sim.run(2, ctl.update(st.t_s, st, ref))
    assert np.linalg.norm(st.position_ned_m - ref.position_ned_m) < 0.05
    assert np.linalg.norm(st.velocity_ned_mps) < 0.05


def test_compiled_flight_reference_matches_the_quaternion_algebra():
    """``_reference_kernel`` against twing_sim.plant.quaternion: nlerp of the trims, then yaw(psi)
    (x) q; the track point slides along the heading to the vehicle's along-track position."""
    from controllers.design import Blend
    from controllers.flight import TrackTarget, _reference_kernel
    from twing_sim.plant.quaternion import quat_from_axis_angle, quat_multiply

    rng = np.random.default_rng(0)
    quats = rng.normal(size=(3, 4))
    quats /= np.linalg.norm(quats, axis=1)[:, None]
    for psi, w in ((0.7, 0.3), (-2.5, 0.9)):
        x, tp = rng.normal(size=13), rng.normal(size=3)
        tp0, out = tp.copy(), np.empty(13)
        _reference_kernel(quats, Blend(0, 1, w), TrackTarget(psi, 20.0, -30.0), x, tp, out)
        q1 = quats[1] if quats[0] @ quats[1] >= 0 else -quats[1]
        q = (1 - w) * quats[0] + w * q1
        q /= np.linalg.norm(q)
        np.testing.assert_allclose(out[6:10], quat_multiply(
            quat_from_axis_angle([0, 0, 1], psi), q), atol=1e-12)
        h = np.array([math.cos(psi), math.sin(psi), 0.0])
        p = tp0 + ((x[:3] - tp0) @ h) * h
        p[2] = -30.0
        np.testing.assert_allclose(out[0:3], p, atol=1e-12)
        np.testing.assert_allclose(out[3:6], 20.0 * h, atol=1e-12)
        np.testing.assert_allclose(tp, p, atol=1e-12)
