"""Autopilot output tables: the built-in PX4 13200 and ArduPilot defaults, the [bridge]
vehicle-file table (overrides, replace, validation errors naming the key; 1041 refused), and
the shipped PX4 airframe file (every value with a reason, checked against the outputs)."""

from __future__ import annotations

import math
import re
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


def test_px4_13200_default():
    v = load_vehicle("twing")
    u = np.zeros(16)
    u[:4] = 0.2, 0.4, 0.6, 0.8
    u[4:7] = 0.4, -0.4, 0.8
    c = _mixer(v, "px4", 13200).commands(u)  # motor 1 starboard, motor 2 port, servos 1..2
    np.testing.assert_allclose(c.throttle, [0.4, 0.2])
    np.testing.assert_allclose(c.surfaces_rad, np.radians([-10.0, 10.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="built-in tables exist for"):
        default_output_map("px4", 1041)
    assert np.all(_mixer(v, "px4").commands(u, armed=False).throttle == 0.0)
    big = _mixer(v, "px4").commands(np.full(16, 3.0))
    assert np.all(big.throttle == 1.0)  # clipped to 0..1
    c = _mixer(v, "px4").commands(np.full(16, np.nan))
    assert np.all(c.throttle == 0.0) and np.all(c.surfaces_rad == 0.0)


def _vehicle_with(tmp_path, table: str, keep_bridge: bool = False):
    """A copy of the shipped twing with ``table`` appended (its own [bridge] table dropped
    unless ``keep_bridge``)."""
    for f in ("twing.toml", "twing_blade.csv"):
        shutil.copy(TWING / f, tmp_path / f)
    shutil.copytree(TWING / "px4", tmp_path / "px4", dirs_exist_ok=True)
    path = tmp_path / "twing.toml"
    text = path.read_text()
    if not keep_bridge:
        text = re.sub(r"\n\[bridge\.px4\]\n(?:[a-z_]+ = [^\n]*\n)*", "\n", text)
    path.write_text(text + "\n" + table)
    return path


def test_vehicle_file_table_overrides_and_is_not_hashed(tmp_path):
    path = _vehicle_with(tmp_path, """
[bridge.px4]
airframe = 13200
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
    assert m.table.airframe == 13200 and len(m.table.outputs) == 5
    u = np.zeros(16)
    u[7], u[8], u[9] = 0.5, 0.0, 1.0
    c = m.commands(u)
    assert c.throttle[0] == pytest.approx(0.6)
    assert c.surfaces_rad[2] == pytest.approx(math.radians(5.0))


@pytest.mark.parametrize("table, key", [
    ('[bridge.px4]\nairframe = 4001\n', "bridge.px4.airframe"),
    ('[bridge.px4]\nairframe = 1041\n', "bridge.px4.airframe"),
    ('[bridge.px4]\nparameters = "../px4/twing.toml"\n', "bridge.px4.parameters"),
    ('[bridge.px4]\nparameters = "px4/missing.toml"\n', ""),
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


def test_1041_is_refused_with_the_reason(tmp_path):
    with pytest.raises(VehicleFileError, match="four-rotor.*cannot fly this plant"):
        load_vehicle(_vehicle_with(tmp_path, "[bridge.px4]\nairframe = 1041\n"))


def test_shipped_px4_airframe():
    """Every parameter has a value and a reason; the issue-14 values that hovered 300 s and
    the two-rotor geometry of the vehicle file are there; the outputs drive the 13200 table."""
    v = load_vehicle("twing")
    af = v.bridge.px4_airframe
    assert af.autostart == 22100 and Path(af.source).name == "twing.toml"
    values = af.values()
    assert len(values) == len(af.parameters)  # no name twice
    assert all(len(p.reason) >= 6 for p in af.parameters)
    assert values["CA_ROTOR_COUNT"] == 2 and values["VT_ELEV_MC_LOCK"] == 0
    props = {p.name: p for p in v.aero.propellers}
    assert values["CA_ROTOR0_PY"] == props["starboard_propeller"].position_m[1]
    assert values["CA_ROTOR1_PY"] == props["port_propeller"].position_m[1]
    assert values["CA_ROTOR0_PX"] == values["CA_ROTOR1_PX"] == 0.0
    # starboard turns right-handed about +X = counter-clockwise from above in hover: KM > 0
    assert values["CA_ROTOR0_KM"] > 0 > values["CA_ROTOR1_KM"]
    assert (values["MC_ROLLRATE_P"], values["MC_ROLLRATE_I"], values["MC_ROLLRATE_D"]) == (
        0.6, 0.3, 0.02)
    assert isinstance(values["MAV_TYPE"], int) and isinstance(values["FW_PR_P"], float)
    m = OutputMixer.for_vehicle(v, "px4")
    for out in m.table.outputs:  # each mapped channel is a PX4 motor or servo output
        f = values[f"PWM_MAIN_FUNC{out.channels[0] + 1}"]
        assert (101 <= f <= 112) if out.actuator in v.propeller_names else (201 <= f <= 208)


@pytest.mark.parametrize("edit, match", [
    (("PWM_MAIN_FUNC5 = { value = 201", "PWM_MAIN_FUNC5 = { value = 0"), "PWM_MAIN_FUNC5"),
    (("CA_ROTOR_COUNT = { value = 2", "CA_ROTOR_COUNT = { value = 4"), "CA_ROTOR_COUNT"),
    (('reason = "two engines"', 'reason = " "'), "CA_ROTOR_COUNT.reason"),
    (("CA_ROTOR_COUNT = {", "ca_rotor_count = {"), "ca_rotor_count"),
    (("value = 0.58", "value = inf"), "MPC_THR_HOVER.value"),
])
def test_bad_px4_airframe_names_file_and_key(tmp_path, edit, match):
    path = _vehicle_with(tmp_path, "", keep_bridge=True)
    af = tmp_path / "px4" / "twing.toml"
    text = af.read_text()
    assert edit[0] in text
    af.write_text(text.replace(edit[0], edit[1]))
    with pytest.raises(VehicleFileError, match=match) as e:
        load_vehicle(path)
    assert "twing.toml" in str(e.value)


def test_a_copied_vehicle_file_keeps_its_px4_airframe(tmp_path):
    """``[bridge.px4] parameters``: the file beside the vehicle file wins; without one, the
    shipped airframe of that name (a copy of twing.toml elsewhere keeps working)."""
    copy = tmp_path / "twing.toml"
    copy.write_text((TWING / "twing.toml").read_text(encoding="utf-8"), encoding="utf-8")
    shutil.copy(TWING / "twing_blade.csv", tmp_path)
    shipped = load_vehicle(copy).bridge.px4_airframe
    assert Path(shipped.source) == TWING / "px4" / "twing.toml"
    (tmp_path / "px4").mkdir()
    text = (TWING / "px4" / "twing.toml").read_text(encoding="utf-8")
    (tmp_path / "px4" / "twing.toml").write_text(
        text.replace('MPC_THR_HOVER = { value = 0.58', 'MPC_THR_HOVER = { value = 0.6', 1),
        encoding="utf-8")
    local = load_vehicle(copy).bridge.px4_airframe
    assert Path(local.source) == tmp_path / "px4" / "twing.toml"
    assert local.values()["MPC_THR_HOVER"] == 0.6 != shipped.values()["MPC_THR_HOVER"]
