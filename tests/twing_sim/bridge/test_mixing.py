"""Autopilot output tables: the built-in PX4 13200 / 1041 and ArduPilot defaults, the
[bridge] vehicle-file table (overrides, replace, validation errors naming the key)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from twing_sim.bridge.mixing import OutputMixer
from twing_sim.vehicle.bridge_spec import default_output_map
from twing_sim.vehicle.model import VehicleFileError, load_vehicle

TWING = Path(__file__).resolve().parents[3] / "twing_sim" / "vehicle" / "data"


def _mixer(v, autopilot, airframe=None):
    return OutputMixer(default_output_map(autopilot, airframe), v.propeller_names,
                       v.surface_names)


def test_px4_13200_and_1041_defaults():
    v = load_vehicle("twing")
    u = np.zeros(16)
    u[:4] = 0.2, 0.4, 0.6, 0.8
    u[4:7] = 0.4, -0.4, 0.8
    c = _mixer(v, "px4", 13200).commands(u)  # motor 1 starboard, motor 2 port, servos 1..2
    np.testing.assert_allclose(c.throttle, [0.4, 0.2])
    np.testing.assert_allclose(c.surfaces_rad, np.radians([-10.0, 10.0, 0.0, 0.0]))
    c = _mixer(v, "px4", 1041).commands(u)  # port = motors 2, 3; starboard = motors 1, 4
    np.testing.assert_allclose(c.throttle, [0.5, 0.5])
    np.testing.assert_allclose(c.surfaces_rad, np.radians([-10.0, 20.0, 0.0, 0.0]))
    assert np.all(_mixer(v, "px4").commands(u, armed=False).throttle == 0.0)
    big = _mixer(v, "px4").commands(np.full(16, 3.0))
    assert np.all(big.throttle == 1.0)  # clipped to 0..1
    c = _mixer(v, "px4").commands(np.full(16, np.nan))
    assert np.all(c.throttle == 0.0) and np.all(c.surfaces_rad == 0.0)


def _vehicle_with(tmp_path, table: str):
    for f in ("twing.toml", "twing_blade.csv"):
        shutil.copy(TWING / f, tmp_path / f)
    path = tmp_path / "twing.toml"
    path.write_text(path.read_text() + "\n" + table)
    return path


def test_vehicle_file_table_overrides_and_is_not_hashed(tmp_path):
    path = _vehicle_with(tmp_path, """
[bridge.px4]
airframe = 1041
[[bridge.px4.output]]
actuator = "rudder_port"
channels = [7, 8]
scale_deg = 20.0
[[bridge.px4.output]]
actuator = "port_propeller"
channels = [9]
scale = 0.5
offset = 0.1
""")
    v = load_vehicle(path)
    assert v.hash == load_vehicle("twing").hash  # wiring, not the plant
    m = OutputMixer.for_vehicle(v, "px4")
    assert m.table.airframe == 1041 and len(m.table.outputs) == 5
    u = np.zeros(16)
    u[7], u[8], u[9] = 0.5, 0.0, 1.0
    c = m.commands(u)
    assert c.throttle[0] == pytest.approx(0.6)
    assert c.surfaces_rad[2] == pytest.approx(math.radians(5.0))


@pytest.mark.parametrize("table, key", [
    ('[bridge.px4]\nairframe = 4001\n', "bridge.px4.airframe"),
    ('[[bridge.px4.output]]\nactuator = "flap"\nchannels = [1]\nscale_deg = 1.0\n',
     "bridge.px4.output[0].actuator"),
    ('[[bridge.px4.output]]\nactuator = "elevon_port"\nchannels = [16]\nscale_deg = 1.0\n',
     "bridge.px4.output[0].channels[0]"),
    ('[[bridge.px4.output]]\nactuator = "elevon_port"\nchannels = [1]\nscale = 1.0\n',
     "bridge.px4.output[0].scale"),
    ('[bridge.ardupilot]\nrate = 1\n', "bridge.ardupilot.rate"),
])
def test_bad_tables_name_the_key(tmp_path, table, key):
    with pytest.raises(VehicleFileError) as e:
        load_vehicle(_vehicle_with(tmp_path, table))
    assert e.value.key == key


def test_defaults_need_the_twing_names():
    v = load_vehicle(Path(__file__).resolve().parents[2] / "data" / "vehicle_wing_only.toml")
    with pytest.raises(ValueError, match="replace = true"):
        OutputMixer.for_vehicle(v, "px4")
