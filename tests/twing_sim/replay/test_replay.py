"""rerun replay (twing_sim.replay, twing_sim.cli.replay): round trips through .rrd files
read back with rerun's own reader (rerun.chunk.RrdReader), the 3-D model against the
vehicle file, the frame conversions against scipy's rotations, aborted runs, the CLI."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy.spatial.transform import Rotation

from tests.helpers.synthetic_database import SmoothField
from twing_sim.replay.model import (
    PropellerThrust,
    euler_zyx_deg,
    ned_to_enu,
    quat_body_to_enu_xyzw,
    rotate_axis_angle,
    vehicle_model,
)
from twing_sim.replay.recording import LiveRecorder, log_to_rrd, read_rrd, vehicle_log
from twing_sim.sim.flight_log import load_log
from twing_sim.sim.simulator import Commands, SimulationDiverged, Simulator
from twing_sim.vehicle.model import load_vehicle

STEPS = 300  # 1.2 s at dt = 4 ms
PLOTS = ("position_ned_m", "velocity_ned_mps", "attitude/quat_body_to_ned_wxyz",
         "attitude/euler_zyx_deg", "omega_body_radps", "controls/throttle",
         "controls/surfaces_deg", "rpm", "forces/aero_force_body_N",
         "forces/aero_moment_body_Nm", "forces/thrust_N", "wind_ned_mps", "airspeed_mps",
         "out_of_table")


@pytest.fixture(scope="module")
def flight(database, tmp_path_factory):
    """A take-off at throttle 0.7 with the elevons and rudders commanded: log, parquet."""
    sim = Simulator.from_vehicle("twing", database=database, seed=3)
    sim.run(STEPS, Commands(throttle=[0.7, 0.7], surfaces_rad=[0.2, -0.1, 0.15, -0.05]))
    path = sim.save_log(tmp_path_factory.mktemp("flight") / "flight.parquet")
    return sim, path


def _expected_entities(vehicle) -> set[str]:
    m = vehicle_model(vehicle)
    props = vehicle.propeller_names
    return ({f"plots/{p}" for p in PLOTS} | {"world", "world/vehicle", "world/ground",
                                              "world/trajectory", "world/wind",
                                              "world/vehicle/aero_force"}
            | {f"world/vehicle/{p.name}" for p in m.parts}
            | {f"world/vehicle/controls/{s}" for s in vehicle.surface_names}
            | {f"world/vehicle/{k}/{p}" for k in ("propellers", "slipstreams", "thrust")
               for p in props})


# --------------------------------------------------------------------------- round trip
def test_round_trip_log_to_rrd_reads_back_equal(flight, database, tmp_path):
    sim, parquet = flight
    log, meta = load_log(parquet)
    out = log_to_rrd(log, sim.vehicle, tmp_path / "flight.rrd", database=database)
    assert out.is_file() and [p.name for p in tmp_path.iterdir()] == ["flight.rrd"]
    rrd = read_rrd(out)
    assert set(rrd) - {"__properties"} == _expected_entities(sim.vehicle)
    v = vehicle_log(log)
    t_ns = np.round(v["t_s"] * 1e9).astype(np.int64)  # rerun's duration timeline is in ns
    temporal = [e for e, cols in rrd.items() if "sim_time" in cols and e != "world/trajectory"]
    assert len(temporal) == len(PLOTS) + 1 + 4 + 1 + 2 + 1  # plots, vehicle, controls, ...
    for ent in temporal:
        assert len(rrd[ent]["sim_time"]) == STEPS, ent
        np.testing.assert_array_equal(rrd[ent]["sim_time"], t_ns)

    def plot(name):
        return rrd[f"plots/{name}"]["Scalars:scalars"].reshape(STEPS, -1)

    # Scalars are float64 in rerun: the values are the log's, bit for bit
    for name, key in (("position_ned_m", "position_ned_m"), ("rpm", "rpm"),
                      ("velocity_ned_mps", "velocity_ned_mps"),
                      ("attitude/quat_body_to_ned_wxyz", "quat_body_to_ned_wxyz"),
                      ("omega_body_radps", "omega_body_radps"),
                      ("forces/aero_force_body_N", "aero_force_body_N"),
                      ("wind_ned_mps", "wind_ned_mps")):
        np.testing.assert_array_equal(plot(name), v[key], err_msg=name)
    np.testing.assert_array_equal(plot("controls/throttle"),
                                  np.hstack([v["cmd_throttle"], v["throttle_effective"]]))
    np.testing.assert_allclose(plot("controls/surfaces_deg")[:, 4:],
                               np.degrees(v["surface_deflection_rad"]), rtol=1e-15)
    assert plot("controls/surfaces_deg")[-1, 4] > 10.0  # the elevon did move (0.2 rad cmd)
    # transforms are float32 in rerun: position ENU and attitude body -> ENU (xyzw)
    tf = rrd["world/vehicle"]
    np.testing.assert_allclose(tf["Transform3D:translation"], ned_to_enu(v["position_ned_m"]),
                               atol=1e-5)
    np.testing.assert_allclose(tf["Transform3D:quaternion"],
                               quat_body_to_enu_xyzw(v["quat_body_to_ned_wxyz"]), atol=1e-6)
    # each control surface turns about its hinge by its logged deflection
    for i, name in enumerate(sim.vehicle.surface_names):
        q = rrd[f"world/vehicle/controls/{name}"]["Transform3D:quaternion"]
        angle = 2.0 * np.arctan2(np.linalg.norm(q[:, :3], axis=1), q[:, 3])
        np.testing.assert_allclose(angle, np.abs(v["surface_deflection_rad"][:, i]), atol=1e-6)
    # the trail ends at the last position; the file carries the default blueprint
    trail = rrd["world/trajectory"]["LineStrips3D:strips"].reshape(-1, 3)
    np.testing.assert_allclose(trail[-1], ned_to_enu(v["position_ned_m"][-1]), atol=1e-5)
    from rerun.chunk import RrdReader

    assert len(RrdReader(str(out)).blueprints()) == 1


def test_live_recorder_equals_conversion(flight, database, tmp_path):
    sim, _ = flight
    live = Simulator.from_vehicle("twing", database=database, seed=3)
    with LiveRecorder(tmp_path / "live.rrd", live.vehicle, database=database) as rec:
        for _ in range(STEPS // 50):
            live.run(50, Commands(throttle=[0.7, 0.7], surfaces_rad=[0.2, -0.1, 0.15, -0.05]))
            assert rec.record(live) == 50
        assert rec.record(live) == 0
        assert not (tmp_path / "live.rrd").exists()  # complete only when closed
    a = read_rrd(tmp_path / "live.rrd")
    b = read_rrd(log_to_rrd(sim.log(), sim.vehicle, tmp_path / "conv.rrd", database=database))
    assert set(a) == set(b)
    for ent in (f"plots/{p}" for p in PLOTS):
        np.testing.assert_array_equal(a[ent]["Scalars:scalars"], b[ent]["Scalars:scalars"])
        np.testing.assert_array_equal(a[ent]["sim_time"], b[ent]["sim_time"])
    assert len(a["world/trajectory"]["sim_time"]) >= STEPS // 50  # a keyframe per append
    with pytest.raises(ValueError, match="reset"):
        rec2 = LiveRecorder(tmp_path / "again.rrd", live.vehicle)
        rec2.record(live)
        live.reset()
        live.run(10)
        rec2.record(live)
    rec2.abort()
    assert not list(tmp_path.glob(".again*")) and not (tmp_path / "again.rrd").exists()


# --------------------------------------------------------------------------- aborted runs
def test_log_of_a_diverged_run_converts(database, tmp_path):
    """A tumble at 500 rad/s about every axis is beyond RK4's stability at dt = 4 ms
    (|lambda| dt > 2.8): the run stops with SimulationDiverged after a few finite steps.
    50 m up: on its feet the vehicle would take 1 ms ground sub-steps."""
    sim = Simulator.from_vehicle("twing", database=database, seed=0)
    up = sim.state().position_ned_m - [0.0, 0.0, 50.0]
    sim.reset(dataclasses.replace(sim.state(), position_ned_m=up,
                                  omega_body_radps=np.full(3, 500.0)))
    with pytest.raises(SimulationDiverged):
        sim.run(100)
    n = len(sim.log()["t_s"])
    assert 1 <= n < 100
    parquet = sim.save_log(tmp_path / "diverged.parquet")
    rrd = read_rrd(log_to_rrd(load_log(parquet)[0], sim.vehicle, tmp_path / "d.rrd"))
    assert len(rrd["plots/position_ned_m"]["sim_time"]) == n
    assert np.all(np.isfinite(rrd["plots/position_ned_m"]["Scalars:scalars"]))


def test_interrupted_live_recording_keeps_what_was_recorded(database, tmp_path):
    sim = Simulator.from_vehicle("twing", database=database, seed=0)
    with pytest.raises(KeyboardInterrupt), LiveRecorder(tmp_path / "cut.rrd", sim.vehicle) as rec:
        for k in range(10):
            sim.run(20, Commands(throttle=[0.6, 0.6]))
            rec.record(sim)
            if k == 2:
                raise KeyboardInterrupt  # Ctrl-C in the middle of a run
    rrd = read_rrd(tmp_path / "cut.rrd")
    np.testing.assert_array_equal(rrd["plots/rpm"]["Scalars:scalars"], sim.log()["rpm"])
    assert len(rrd["plots/rpm"]["sim_time"]) == 60


# --------------------------------------------------------------------------- model, frames
def test_vehicle_model_matches_the_vehicle_file():
    veh = load_vehicle("twing")
    m = vehicle_model(veh)
    parts = {p.name: p for p in m.parts}
    wing = np.concatenate([parts["wing_port"].vertices_m, parts["wing_starboard"].vertices_m]
                          + [c.vertices_m + c.hinge_point_m for c in m.controls
                             if c.name.startswith("elevon")])
    assert np.ptp(wing[:, 1]) == pytest.approx(2.177)  # Table 2: span 2.177 m
    assert np.ptp(wing[:, 0]) == pytest.approx(0.336)  # Table 2: chord 0.336 m
    assert len(m.controls) == len(veh.surface_names) == 4
    for c in m.controls:
        ctrl = next(cs for s in veh.aero.surfaces for cs in s.control_surfaces
                    if cs.name == c.name)
        surf = next(s for s in veh.aero.surfaces if ctrl in s.control_surfaces)
        v = c.vertices_m
        # 30 % chord times its share of the semispan (twing.toml)
        area = 0.5 * np.linalg.norm(np.cross(v[2] - v[0], v[1] - v[3]))
        assert area == pytest.approx(ctrl.chord_fraction * surf.root_chord_m * surf.semispan_m
                                     * (ctrl.span_end - ctrl.span_start))
        # DESIGN.md: positive deflection = elevon trailing edge down (+Z), rudder to port (-Y)
        te = v[np.argmin(v[:, 0])]
        moved = rotate_axis_angle(te, c.hinge_axis, np.radians(20.0)) - te
        if c.name.startswith("elevon"):
            assert moved[2] > 0.02 and abs(moved[1]) < 1e-12
        else:
            assert moved[1] < -0.02 and abs(moved[2]) < 1e-12
    # discs of radius D/2 = 0.3175 m; the slipstream at the wing mid-chord (0.488 m behind the
    # disc) has contracted to ~0.234 m (twing.toml's Eq. 1 estimate: R / sqrt(k_d), k_d 1.84)
    disc = m.discs[0].vertices_m - m.propeller_centre_m[0]
    assert np.max(np.linalg.norm(disc, axis=1)) == pytest.approx(0.3175)
    tube = m.slipstreams[0].vertices_m.reshape(-1, 32, 3) - m.propeller_centre_m[0]
    s = -tube[:, 0] @ m.propeller_axis[0]
    r = np.linalg.norm(tube[:, 0] + s[:, None] * m.propeller_axis[0], axis=1)
    assert r[0] == pytest.approx(0.3175) and np.all(np.diff(r) < 0)
    assert np.interp(0.488, s, r) == pytest.approx(0.234, abs=0.004)


def test_frames_against_scipy():
    rng = np.random.default_rng(7)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v_body = rng.normal(size=(50, 3))
    v_ned = Rotation.from_quat(q[:, [1, 2, 3, 0]]).apply(v_body)  # scipy is scalar last
    q_enu = quat_body_to_enu_xyzw(q)
    np.testing.assert_allclose(Rotation.from_quat(q_enu).apply(v_body), ned_to_enu(v_ned),
                               atol=1e-12)
    up = Rotation.from_quat(quat_body_to_enu_xyzw([np.sqrt(0.5), 0, np.sqrt(0.5), 0]))
    np.testing.assert_allclose(up.apply([1.0, 0, 0]), [0, 0, 1.0], atol=1e-12)  # nose up
    eul = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler("ZYX", degrees=True)  # yaw, pitch, roll
    np.testing.assert_allclose(euler_zyx_deg(q), eul[:, ::-1], atol=1e-9)


def test_thrust_at_rest_is_the_table_node(database, flight):
    """At rest in still air the flight condition is V = 0 (angles irrelevant): each
    propeller's thrust at the table's throttle node equals the database's prop_force there."""
    sim, _ = flight
    with xr.open_dataset(database, engine="h5netcdf") as ds:
        throttle = float(ds.throttle_low.values[1])
        ref = ds.prop_force_low.sel(V_low=0.0, throttle_low=throttle).isel(
            alpha_low=0, beta_low=0).values  # (propeller, axis)
    f = PropellerThrust(database).force_body_N(np.zeros((1, 3)), np.zeros((1, 3)),
                                         [[np.sqrt(0.5), 0, np.sqrt(0.5), 0]],
                                         np.full((1, 2), throttle))
    np.testing.assert_allclose(f[0], ref, rtol=1e-12)
    assert ref[0, 0] > 50.0  # a real thrust along body X


# --------------------------------------------------------------------------- CLI, imports
def test_cli_replay_save(flight, database, tmp_path, capsys):
    from twing_sim.cli import main

    _, parquet = flight
    out = tmp_path / "cli.rrd"
    assert main(["replay", str(parquet), "--save", str(out), "--database", str(database),
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["rrd"] == str(out) and doc["steps"] == STEPS and doc["thrust"] is True
    assert doc["viewer"] is None and doc["sim_seconds"] == pytest.approx(STEPS * 0.004)
    assert doc["entities"] == len(read_rrd(out))
    assert main(["replay", str(out), "--save", str(tmp_path / "x.rrd")]) == 2
    assert main(["replay", str(tmp_path / "missing.parquet"), "--save", str(out)]) == 2
    assert main(["replay", str(parquet), "--save", str(out), "--vehicle-index", "3"]) == 2
    assert "has 1 vehicle" in capsys.readouterr().err


def test_rerun_is_imported_by_replay_only():
    code = ("import sys, twing_sim, twing_sim.sim.simulator, twing_sim.cli, "
            "twing_sim.replay.recording; "
            "print('rerun' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"  # lazily, only when replaying
    root = Path(__file__).resolve().parents[3]
    importers = {p.relative_to(root).as_posix()
                 for d in ("twing_sim", "aero", "controllers", "scenarios")
                 for p in (root / d).rglob("*.py")
                 if "import rerun" in p.read_text() or "from rerun" in p.read_text()}
    assert importers == {"twing_sim/replay/recording.py"}


def test_simulator_log_start_is_the_tail(database):
    """``Simulator.log(start)`` (what LiveRecorder polls) equals ``log()[start:]`` across
    the chunks that run() calls of different lengths leave."""
    sim = Simulator.from_vehicle("twing", database=database, seed=0)
    for k in (5, 1, 7, 13):
        sim.run(k, Commands(throttle=[0.6, 0.6]))
    full = sim.log()
    for start in (0, 3, 5, 6, 12, 25, 26, 40):
        part = sim.log(start=start)
        for key, a in full.items():
            np.testing.assert_array_equal(part[key], a[start:], err_msg=f"{key} from {start}")


class _PropellerField(SmoothField):
    """SmoothField whose propellers carry its nonlinear base force (port 1x, starboard 0.5x):
    the two regimes' grids on the V_top plane differ, so their interpolations there do."""

    def prop_force(self, V, a, b, t):
        f = self.base(V, a, b, t)[..., :3]
        return np.stack([f, 0.5 * f])


def _plant_loads(tables, air, throttle):
    """The plant's lookup (AeroTables.forces) at zero rates and deflections, file density."""
    n = len(air)
    return tables.forces(air, np.zeros((n, 3)), throttle, np.zeros((n, len(tables.controls))),
                         density_kgpm3=tables.density_kgpm3)


def test_thrust_is_the_plant_lookup_at_logged_points(database, flight, tmp_path):
    """At the logged flight conditions of a take-off, the replay's thrust equals the plant's
    lookup of the same table, bit for bit: a copy of the test database whose propeller
    force is (rpm, power, 0) gives, through PropellerThrust, the rpm and power that the
    simulator's AeroTables.forces returns there (equal throttles: the plant reads the
    mean)."""
    sim, parquet = flight
    v = vehicle_log(load_log(parquet)[0])
    with xr.open_dataset(database, engine="h5netcdf") as ds:
        ds = ds.load()
    for reg in ("low", "high"):
        rpm, power = ds[f"prop_rpm_{reg}"], ds[f"prop_power_{reg}"]
        ds[f"prop_force_{reg}"] = xr.concat([rpm, power, xr.zeros_like(rpm)],
                                            dim="axis").transpose(*ds[f"prop_force_{reg}"].dims)
    ds.to_netcdf(tmp_path / "rpm_as_force.nc", engine="h5netcdf")
    thr = v["throttle_effective"]
    assert np.array_equal(thr[:, 0], thr[:, 1]) and np.ptp(thr[:, 0]) > 0.1  # spin-up
    f = PropellerThrust(tmp_path / "rpm_as_force.nc").force_body_N(
        v["velocity_ned_mps"], v["wind_ned_mps"], v["quat_body_to_ned_wxyz"], thr)
    from twing_sim.plant.quaternion import quat_rotate_inverse

    air = quat_rotate_inverse(v["quat_body_to_ned_wxyz"], v["velocity_ned_mps"]
                              - v["wind_ned_mps"])
    ref = _plant_loads(sim.tables, air, thr)
    np.testing.assert_array_equal(f[:, :, 0], ref.rpm)
    np.testing.assert_array_equal(f[:, :, 1], ref.power_W)
    assert np.all(f[:, :, 2] == 0.0) and np.ptp(air[:, 0]) > 0.5  # it did move


def test_thrust_in_the_regime_blend_is_the_plant_lookup(tmp_path):
    """Below, across and above the V_top plane (in the blend over the high table's first
    speed cell), at angles between nodes where the two regimes' grids differ, each
    propeller's thrust at its own throttle equals the plant's lookup there (AeroTables of
    the same field at that throttle on both engines), and it is continuous at V_top; the
    high table alone (the replay's former reading, no blend) is off by more than 1 %."""
    from scipy.interpolate import RegularGridInterpolator

    from tests.helpers.synthetic_database import GRIDS, write_synthetic_db
    from twing_sim.database.lookup import AeroTables, velocity_from_flight_condition

    field = _PropellerField()
    path = write_synthetic_db(tmp_path / "props.nc", field)
    tables = AeroTables.load(path)
    v_top, v1 = GRIDS["high"][0][0], GRIDS["high"][0][1]
    speeds = np.array([0.5 * v_top, v_top - 1e-9, v_top, v_top + 1e-9, v_top + 0.3 * (v1 - v_top),
                       0.5 * (v_top + v1), 0.5 * (v1 + GRIDS["high"][0][2])])
    alpha, beta = np.radians(25.0), np.radians(-4.0)  # low nodes 10, 30; high 20, 30 deg
    air = velocity_from_flight_condition(speeds, np.full(7, alpha), np.full(7, beta))
    q = np.tile([np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0], (7, 1))  # nose up: air NED = R air
    from twing_sim.plant.quaternion import quat_rotate

    vel_ned = quat_rotate(q, air)
    thr = np.tile([0.3, 0.8], (7, 1))
    f = PropellerThrust(path).force_body_N(vel_ned, np.zeros((7, 3)), q, thr)
    for i, scale in enumerate((1.0, 0.5)):
        ref = _plant_loads(tables, air, np.repeat(thr[:, i:i + 1], 2, 1)).force_body_N
        np.testing.assert_allclose(f[:, i], scale * ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f[1, 0], f[3, 0], rtol=1e-9)  # continuous across V_top
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        high = RegularGridInterpolator(GRIDS["high"], ds["prop_force_high"].isel(
            propeller=0).values)([speeds[4], alpha, beta, 0.3])[0]
    assert np.linalg.norm(high - f[4, 0]) > 0.01 * np.linalg.norm(f[4, 0])


def test_thrust_rejects_a_throttle_of_the_wrong_shape(database):
    thrust = PropellerThrust(database)
    with pytest.raises(ValueError, match="throttle_effective must be"):
        thrust.force_body_N(np.zeros((2, 3)), np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)),
                            np.zeros((2, 3)))
