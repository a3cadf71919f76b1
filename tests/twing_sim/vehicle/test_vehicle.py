"""Vehicle and propeller files: the demonstrator against Table 2, physics sanity, the content
hash, zero-surface / zero-propeller vehicles and the error messages for bad input."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from aero.geometry import KNOWN_SECTIONS, Propeller, Rotation, SurfaceKind
from twing_sim.vehicle.model import (
    SensorConfig,
    Vehicle,
    VehicleFileError,
    load_propeller,
    load_vehicle,
    shipped_propellers,
    shipped_vehicles,
)
from twing_sim.vehicle.validation import content_hash

PKG_DIR = Path(__file__).resolve().parents[3] / "twing_sim" / "vehicle" / "data"
DATA = Path(__file__).resolve().parents[2] / "data"  # tests/data
FT = 0.3048


def _surface(v: Vehicle, name: str):
    return next(s for s in v.aero.surfaces if s.name == name)


# --------------------------------------------------------------------------- Table 2
def test_twing_matches_table2(twing):
    wing, canard = _surface(twing, "wing"), _surface(twing, "canard")
    assert wing.kind is SurfaceKind.WING and canard.kind is SurfaceKind.CANARD
    # Table 2 of the paper, SI column (imperial column in the comment).
    assert wing.span_m == pytest.approx(2.177)  # wing span 7.142 ft
    assert wing.root_chord_m == pytest.approx(0.336)  # wing chord 1.103 ft
    assert wing.tip_chord_m == pytest.approx(0.336)  # rectangular
    assert canard.span_m == pytest.approx(0.749)  # canard span 2.458 ft
    assert canard.root_chord_m == pytest.approx(0.144)  # canard chord 0.472 ft
    ys = sorted(p.position_m[1] for p in twing.aero.propellers)
    assert ys == pytest.approx([-0.607, 0.607])  # propeller y position 1.993 ft
    for p in twing.aero.propellers:
        assert p.diameter_m == pytest.approx(0.635)  # propeller diameter 2.083 ft (25 in)
        assert p.blades == 2  # Sec. IIB: two-bladed fixed-pitch
        assert p.engine.max_power_W == pytest.approx(5700.0)  # 5.70 kW (7.64 hp) per engine
    assert twing.mass.mass_kg == pytest.approx(29.48)  # take-off weight 65.00 lb
    assert twing.mass.mass_kg == pytest.approx(65.0 * 0.45359237, abs=5e-3)
    # Height standing on ground 1.524 m (5.000 ft): nose to the feet.
    feet_x = min(c.position_m[0] for c in twing.contact_points)
    assert twing.aero.body.nose_x_m - feet_x == pytest.approx(1.524)
    # Sec. IIB: the wing lies 1.05-2.15 ft behind the propeller face.
    for p in twing.aero.propellers:
        assert p.position_m[0] - wing.root_le_m[0] == pytest.approx(1.05 * FT, abs=2e-3)
        te = wing.root_le_m[0] - wing.root_chord_m
        assert p.position_m[0] - te == pytest.approx(2.15 * FT, abs=2e-3)
    # Sec. IV: NACA 0015 wing with 30 %-chord flaps; Sec. III: cruciform as wide as the body.
    assert wing.section == "naca0015"
    assert all(c.chord_fraction == pytest.approx(0.30) for c in wing.control_surfaces)
    assert twing.aero.body.cruciform_width_m == twing.aero.body.width_m


def test_twing_engine_curve_is_the_calibrated_design(twing):
    assert len(twing.engines) == 2
    port, stbd = twing.engines
    assert port.name == "port_engine" and stbd.name == "starboard_engine"
    assert dataclasses.replace(port, name=stbd.name) == stbd  # identical curves
    assert float(np.max(port.power_full_W)) == pytest.approx(5700.0)
    assert port.power_available_W(5325.0, 1.0) == pytest.approx(4840.0)
    assert port.power_available_W(5325.0, 0.0) == pytest.approx(-320.0)
    by_name = {e.name: e for e in twing.engines}
    for p in twing.aero.propellers:
        assert p.engine is by_name[p.engine.name]


def test_twing_layout(twing):
    assert "twing" in shipped_vehicles()
    assert "apce_17x12" not in shipped_vehicles()
    assert twing.surface_names == ("elevon_port", "elevon_starboard", "rudder_port",
                                   "rudder_starboard")
    assert twing.propeller_names == ("port_propeller", "starboard_propeller")
    assert tuple(a.name for a in twing.actuators) == twing.surface_names
    for a in twing.actuators:
        assert 8.0 <= a.bandwidth_hz <= 10.0
        assert math.radians(300) <= a.rate_limit_radps <= math.radians(400)
        assert math.radians(-30) <= a.min_rad <= math.radians(-25)
        assert math.radians(25) <= a.max_rad <= math.radians(30)
    for s in twing.aero.surfaces:
        assert s.section in KNOWN_SECTIONS
        for c in s.control_surfaces:
            assert c.max_deflection_rad == pytest.approx(math.radians(25.0))
    # Elevons cover the contracted slipstream at the wing mid-chord, y = 0.607 -+ 0.234 m.
    wing = _surface(twing, "wing")
    for c in wing.control_surfaces:
        y0, y1 = c.span_start * wing.semispan_m, c.span_end * wing.semispan_m
        assert y0 == pytest.approx(0.607 - 0.234, abs=0.01)
        assert y1 == pytest.approx(0.607 + 0.234, abs=0.01)
    assert {c.side for c in wing.control_surfaces} == {-1, 1}
    fin = _surface(twing, "fin")
    assert fin.vertical and fin.mirrored and fin.root_le_m[1] == pytest.approx(0.607)
    assert twing.aero.cg_m == twing.mass.cg_m
    assert twing.aero.reference_area_m2 == pytest.approx(2.177 * 0.336)


def test_propellers_turn_inboard_up(twing):
    for p in twing.aero.propellers:
        omega = p.rotation.sign * np.asarray(p.axis)  # right-handed about the thrust axis
        inboard = np.array([0.0, -math.copysign(1.0, p.position_m[1]), 0.0])  # toward y = 0
        v_blade = np.cross(omega, inboard)
        assert v_blade[2] < 0.0, p.name  # -Z is up in FRD
        assert v_blade == pytest.approx([0.0, 0.0, -1.0])
    rot = {p.name: p.rotation for p in twing.aero.propellers}
    assert rot == {"port_propeller": Rotation.LEFT, "starboard_propeller": Rotation.RIGHT}


def test_inertia_is_physical(twing):
    inertia = np.array(twing.mass.inertia_kgm2)
    assert inertia.shape == (3, 3)
    np.testing.assert_array_equal(inertia, inertia.T)
    moments = np.linalg.eigvalsh(inertia)
    assert np.all(moments > 0.0)
    i1, i2, i3 = moments
    assert i1 + i2 >= i3 and i1 + i3 >= i2 and i2 + i3 >= i1
    # A flat vehicle: Izz close to Ixx + Iyy; roll about the thrust axis dominated by the
    # power units at +-0.607 m (2 x 4 kg x 0.607^2 = 2.95 kg m^2).
    assert inertia[2, 2] <= inertia[0, 0] + inertia[1, 1]
    assert inertia[0, 0] > 2 * 4.0 * 0.607**2
    # The CG lies between the canard and the wing, near the wing leading edge.
    assert -0.084 <= twing.mass.cg_m[0] <= 0.1


def test_ground_contact_static_deflection(twing):
    feet = twing.contact_points
    assert len(feet) == 4
    assert len({c.position_m[0] for c in feet}) == 1  # all on the ground plane when standing
    k = sum(c.stiffness_Npm for c in feet)
    deflection = twing.mass.mass_kg * 9.80665 / k
    assert 0.01 <= deflection <= 0.02
    zeta = sum(c.damping_Nspm for c in feet) / (2.0 * math.sqrt(k * twing.mass.mass_kg))
    assert 0.3 <= zeta <= 1.0
    # The CG projects inside the support polygon (y and z ranges of the feet).
    ys, zs = [c.position_m[1] for c in feet], [c.position_m[2] for c in feet]
    assert min(ys) < twing.mass.cg_m[1] < max(ys) and min(zs) < twing.mass.cg_m[2] < max(zs)


def test_sensor_defaults(twing):
    s = twing.sensors
    assert s == SensorConfig()  # twing.toml restates some defaults only
    assert s.accelerometer.rate_hz == s.gyro.rate_hz == 250.0
    assert 5.0 <= s.gps.rate_hz <= 10.0
    assert 0.0 < s.gyro.noise_density_radps_per_rtHz < 1e-3
    for part in dataclasses.fields(s):
        cfg = getattr(s, part.name)
        assert cfg.rate_hz > 0 and cfg.latency_s >= 0


def test_vehicle_is_frozen(twing):
    with pytest.raises(dataclasses.FrozenInstanceError):
        twing.name = "x"
    with pytest.raises(ValueError):
        twing.aero.propellers[0].blade.c_R[0] = 1.0


def test_load_by_path_equals_load_by_name(twing):
    by_path = load_vehicle(PKG_DIR / "twing.toml")
    assert by_path.hash == twing.hash and by_path == twing
    assert twing.source_path.name == "twing.toml"


# --------------------------------------------------------------------------- hash
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    return "[ " + " ,  ".join(_toml_value(x) for x in v) + " ]"


def _dump_toml(data: dict, prefix: str = "") -> str:
    """A tiny TOML writer that emits keys in REVERSED order, different spacing, no comments."""
    lines, tables = [], []
    for key in reversed(list(data)):
        v = data[key]
        if isinstance(v, dict) or (isinstance(v, list) and v and isinstance(v[0], dict)):
            tables.append(key)
        else:
            lines.append(f"{key}   =   {_toml_value(v)}")
    out = "\n".join(lines) + "\n\n"
    for key in tables:
        path = f"{prefix}.{key}" if prefix else key
        items = data[key] if isinstance(data[key], list) else [data[key]]
        header = f"[[{path}]]" if isinstance(data[key], list) else f"[{path}]"
        for item in items:
            out += f"\n{header}\n" + _dump_toml(item, path)
    return out


def _copy_twing(tmp_path: Path, text: str | None = None, name: str = "twing_copy.toml") -> Path:
    shutil.copy(PKG_DIR / "twing_blade.csv", tmp_path / "twing_blade.csv")
    path = tmp_path / name
    path.write_text(text if text is not None else (PKG_DIR / "twing.toml").read_text())
    return path


def test_hash_stable_across_reformatting(twing, tmp_path):
    data = tomllib.loads((PKG_DIR / "twing.toml").read_text())
    data["name"] = "renamed"  # the vehicle's own name is not part of the hash
    data["description"] = "another description"
    data["mass"]["mass_kg"] = 29.480  # same float
    data["engine"][0]["max_power_W"] = 5700  # int spelling of the same value
    path = _copy_twing(tmp_path, "# reformatted copy\n\n" + _dump_toml(data))
    copy = load_vehicle(path)
    assert copy.name == "renamed"
    assert copy.hash == twing.hash and copy.aero_hash == twing.aero_hash
    assert len(twing.hash) == 64 and int(twing.hash, 16) >= 0


def test_hash_same_for_inline_blade_and_csv(twing, tmp_path):
    data = tomllib.loads((PKG_DIR / "twing.toml").read_text())
    rows = [line.split(",") for line in (PKG_DIR / "twing_blade.csv").read_text().splitlines()
            if line and not line.startswith("#")][1:]
    blade = {k: [float(r[i]) for r in rows] for i, k in enumerate(("r_R", "c_R", "beta_deg"))}
    for prop in data["propeller"]:
        prop["blade"] = blade
    path = tmp_path / "inline.toml"
    path.write_text(_dump_toml(data))
    assert load_vehicle(path).hash == twing.hash


def test_hash_same_without_default_sensor_keys(twing, tmp_path):
    data = tomllib.loads((PKG_DIR / "twing.toml").read_text())
    del data["sensors"]
    assert load_vehicle(_copy_twing(tmp_path, _dump_toml(data))).hash == twing.hash


@pytest.mark.parametrize(
    "old,new",
    [
        ("mass_kg = 29.48", "mass_kg = 29.49"),
        ('rotation = "left"', 'rotation = "right"'),
        ("bandwidth_hz = 8.0", "bandwidth_hz = 9.0"),
        ("friction_coefficient = 0.6", "friction_coefficient = 0.7"),
        ('name = "rudder_port"', 'name = "rudder_left"'),
    ],
)
def test_hash_changes_with_a_value(twing, tmp_path, old, new):
    text = (PKG_DIR / "twing.toml").read_text()
    assert old in text
    changed = load_vehicle(_copy_twing(tmp_path, text.replace(old, new, 1)))
    assert changed.hash != twing.hash


def test_aero_hash_ignores_non_aero_content(twing, tmp_path):
    text = (PKG_DIR / "twing.toml").read_text()
    changed = load_vehicle(_copy_twing(tmp_path, text.replace("stiffness_Npm = 5000.0",
                                                               "stiffness_Npm = 6000.0")))
    assert changed.hash != twing.hash and changed.aero_hash == twing.aero_hash
    changed = load_vehicle(_copy_twing(tmp_path, text.replace("cg_m = [0.040,", "cg_m = [0.05,")))
    assert changed.aero_hash != twing.aero_hash


def test_hash_follows_the_blade_csv(twing, tmp_path):
    path = _copy_twing(tmp_path)
    csv = tmp_path / "twing_blade.csv"
    lines = csv.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("0.7000,"))
    r_R, c_R, beta = lines[i].split(",")
    lines[i] = f"{r_R},{float(c_R) + 1e-4:.4f},{beta}"  # one chord changed by 1e-4 R
    csv.write_text("\n".join(lines) + "\n")
    assert load_vehicle(path).hash != twing.hash


# --------------------------------------------------------------------------- twing-nofins
@pytest.fixture(scope="module")
def nofins() -> Vehicle:
    return load_vehicle("twing-nofins")


def test_shipped_vehicles_lists_both():
    assert shipped_vehicles() == ("twing", "twing-nofins")
    assert "twing-nofins" not in shipped_propellers()


def test_nofins_is_twing_without_fins(twing, nofins):
    """Fig. 19's generic T-wing: the demonstrator less its fins and rudders."""
    assert nofins.name == "twing-nofins" and nofins.source_path.name == "twing-nofins.toml"
    assert load_vehicle(PKG_DIR / "twing-nofins.toml") == nofins
    assert not any(s.kind is SurfaceKind.FIN or s.vertical for s in nofins.aero.surfaces)
    assert tuple(s.name for s in nofins.aero.surfaces) == ("wing", "canard")
    assert nofins.surface_names == ("elevon_port", "elevon_starboard")
    assert not any("rudder" in n for n in nofins.surface_names)
    assert tuple(a.name for a in nofins.actuators) == nofins.surface_names
    # Wing, canard, body, propellers (blade, engines), references and mass are twing's.
    for name in ("wing", "canard"):
        assert content_hash(_surface(nofins, name)) == content_hash(_surface(twing, name))
    assert content_hash(nofins.aero.propellers) == content_hash(twing.aero.propellers)
    assert nofins.propeller_names == twing.propeller_names
    assert content_hash(nofins.engines) == content_hash(twing.engines)
    assert content_hash(nofins.aero.body) == content_hash(twing.aero.body)
    for key in ("reference_area_m2", "reference_chord_m", "reference_span_m", "cg_m"):
        assert getattr(nofins.aero, key) == getattr(twing.aero, key)
    assert nofins.mass == twing.mass and nofins.mass.mass_kg == pytest.approx(29.48)
    assert nofins.sensors == twing.sensors
    assert nofins.actuators == twing.actuators[:2]
    assert nofins.hash != twing.hash and nofins.aero_hash != twing.aero_hash


def test_nofins_stands_on_its_tail(nofins):
    feet = nofins.contact_points
    assert len(feet) == 4
    # No fin-tip feet: all four on one ground plane at the fuselage tail (x = -0.35).
    xs = {c.position_m[0] for c in feet}
    body = nofins.aero.body
    assert len(xs) == 1 and xs.pop() == pytest.approx(body.nose_x_m - body.length_m)
    wing = _surface(nofins, "wing")
    assert max(c.position_m[1] for c in feet) == pytest.approx(wing.semispan_m)
    k = sum(c.stiffness_Npm for c in feet)
    assert 0.01 <= nofins.mass.mass_kg * 9.80665 / k <= 0.02
    ys, zs = [c.position_m[1] for c in feet], [c.position_m[2] for c in feet]
    cg = nofins.mass.cg_m
    assert min(ys) < cg[1] < max(ys) and min(zs) < cg[2] < max(zs)


# --------------------------------------------------------------------------- other files
def test_apc_propeller_file():
    assert "apce_17x12" in shipped_propellers()
    prop = load_propeller(PKG_DIR / "apce_17x12.toml")
    assert isinstance(prop, Propeller)
    assert prop.diameter_m == pytest.approx(17 * 0.0254)
    assert prop.blades == 2 and prop.rotation is Rotation.RIGHT and prop.section == "naca4406"
    assert prop.hub_radius_m == pytest.approx(0.15 * prop.radius_m, rel=1e-3)
    assert prop.engine is None and prop.position_m == (0.0, 0.0, 0.0)
    assert prop.blade.r_R[0] == pytest.approx(0.15) and prop.blade.r_R[-1] == 1.0
    assert len(prop.blade.r_R) == 18
    assert prop.blade.c_R[5] == pytest.approx(0.159)
    assert prop.blade.beta_rad[-1] == pytest.approx(math.radians(14.25))
    assert load_propeller("apce_17x12") == prop
    csv_text = (PKG_DIR / "apce_17x12_geom.csv").read_text()
    assert csv_text.startswith("# UIUC propeller geometry: apce 17.0x12.0")
    assert "Brandt" in csv_text  # source header kept


def test_standalone_propeller_with_flat_blade_keys(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('name = "p"\ndiameter_m = 0.3\nblades = 2\nhub_radius_m = 0.02\n'
                    'rotation = "left"\nsection = "clarky"\nr_R = [0.2, 1.0]\n'
                    'c_R = [0.1, 0.05]\nbeta_deg = [30, 10]\n')
    prop = load_propeller(path)
    assert prop.rotation is Rotation.LEFT
    assert prop.blade.beta_rad == pytest.approx(np.radians([30.0, 10.0]))


def test_wing_only_vehicle():
    v = load_vehicle(DATA / "vehicle_wing_only.toml")
    assert v.propeller_names == () and v.engines == () and v.surface_names == ()
    assert v.aero.body is None and v.contact_points == () and v.actuators == ()
    wing = v.aero.surfaces[0]
    assert v.aero.reference_area_m2 == pytest.approx(wing.area_m2) == pytest.approx(0.4)
    assert v.aero.reference_chord_m == pytest.approx(0.2)
    assert v.aero.reference_span_m == pytest.approx(2.0)


def test_isolated_propeller_vehicle():
    v = load_vehicle(DATA / "vehicle_isolated_propeller.toml")
    assert v.aero.surfaces == () and v.surface_names == ()
    assert v.propeller_names == ("prop",)
    prop = v.aero.propellers[0]
    assert prop.engine is v.engines[0] and prop.position_m == (0.1, 0.0, 0.0)
    assert prop.blade.beta_rad[0] == pytest.approx(math.radians(35.0))
    assert v.aero.reference_area_m2 == 1.0
    assert v.sensors == SensorConfig()


# --------------------------------------------------------------------------- bad input
BASE = """\
name = "mini"
[mass]
mass_kg = 3.0
cg_m = [0.0, 0.0, 0.0]
inertia_kgm2 = [[0.3, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.32]]

[[surface]]
name = "wing"
kind = "wing"
root_le_m = [0.0, 0.0, 0.0]
semispan_m = 1.0
root_chord_m = 0.3
section = "naca0015"
  [[surface.control_surface]]
  name = "aileron"
  side = 1
  chord_fraction = 0.25
  span_start = 0.5
  span_end = 0.9
  min_deg = -20.0
  max_deg = 20.0
  bandwidth_hz = 10.0
  rate_limit_deg_s = 300.0

[[engine]]
name = "motor"
max_power_W = 800.0
rpm = [0, 4000, 8000]
power_full_W = [0, 500, 800]
power_idle_W = [0, -10, -20]

[[propeller]]
name = "prop"
diameter_m = 0.3
blades = 2
hub_radius_m = 0.02
rotation = "right"
section = "clarky"
position_m = [0.2, 0.5, 0.0]
engine = "motor"
  [propeller.blade]
  r_R = [0.2, 0.4, 0.6, 0.8, 1.0]
  c_R = [0.15, 0.14, 0.12, 0.10, 0.06]
  beta_deg = [35.0, 25.0, 18.0, 14.0, 11.0]
"""


def _write(tmp_path: Path, text: str, name: str = "bad_vehicle.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_base_fixture_loads(tmp_path):
    v = load_vehicle(_write(tmp_path, BASE, "mini.toml"))
    assert v.surface_names == ("aileron",) and v.propeller_names == ("prop",)


BAD = [
    # (id, old text, new text, key path, value as shown, a word of the allowed range)
    ("negative chord", "c_R = [0.15, 0.14, 0.12, 0.10,", "c_R = [0.15, 0.14, 0.12, -0.1,",
     "propeller[0].blade.c_R[3]", "-0.1", "a number in (0, 1]"),
    ("unknown section", 'section = "naca0015"', 'section = "naca9999"',
     "surface[0].section", "'naca9999'", "'naca0012'"),
    ("unknown blade section", 'section = "clarky"', 'section = "e387"',
     "propeller[0].section", "'e387'", "'clarky'"),
    ("missing key", "diameter_m = 0.3\n", "",
     "propeller[0].diameter_m", "(missing)", "missing key; allowed: a number in (0, 100]"),
    ("non-monotonic r_R", "r_R = [0.2, 0.4, 0.6,", "r_R = [0.2, 0.4, 0.35,",
     "propeller[0].blade.r_R[2]", "0.35", "strictly increasing"),
    ("unknown key", "diameter_m = 0.3", "diamter_m = 0.3",
     "propeller[0].diamter_m", "0.3", "diameter_m"),
    ("bad rotation", 'rotation = "right"', 'rotation = "clockwise"',
     "propeller[0].rotation", "'clockwise'", "'right', 'left'"),
    ("blade length mismatch", "beta_deg = [35.0, 25.0, 18.0, 14.0, 11.0]",
     "beta_deg = [35.0, 25.0, 18.0, 14.0]", "propeller[0].blade.beta_deg",
     "[35.0, 25.0, 18.0, 14.0]", "array of 5 numbers"),
    ("unknown engine", 'engine = "motor"', 'engine = "turbine"',
     "propeller[0].engine", "'turbine'", "'motor'"),
    ("wrong type", "blades = 2", "blades = 2.5", "propeller[0].blades", "2.5", "an integer"),
    ("string for number", "mass_kg = 3.0", 'mass_kg = "3"', "mass.mass_kg", "'3'", "> 0"),
    ("negative hub", "hub_radius_m = 0.02", "hub_radius_m = -0.02",
     "propeller[0].hub_radius_m", "-0.02", "(0, 0.15)"),
    ("unknown control key", "chord_fraction = 0.25", "chord_frac = 0.25",
     "surface[0].control_surface[0].chord_frac", "0.25", "chord_fraction"),
    ("control range", "span_end = 0.9", "span_end = 1.2",
     "surface[0].control_surface[0].span_end", "1.2", "(0.5, 1]"),
    ("mirrored side 0", "side = 1", "side = 0",
     "surface[0].control_surface[0].side", "0", "-1, 1"),
    ("reserved name", 'name = "aileron"', 'name = "alpha"',
     "surface[0].control_surface[0].name", "'alpha'", "other than"),
    ("bad kind", 'kind = "wing"', 'kind = "tail"', "surface[0].kind", "'tail'", "'canard'"),
    ("not positive definite", "[0.0, 0.0, 0.32]]", "[0.0, 0.0, -0.32]]",
     "mass.inertia_kgm2", "-0.32", "positive-definite"),
    ("triangle inequality", "[0.0, 0.0, 0.32]]", "[0.0, 0.0, 0.5]]",
     "mass.inertia_kgm2", "0.5", "I1 + I2 >= I3"),
    ("asymmetric inertia", "[[0.3, 0.0, 0.0], [0.0, 0.05,", "[[0.3, 0.01, 0.0], [0.0, 0.05,",
     "mass.inertia_kgm2[0][1]", "0.01", "symmetric"),
    ("engine rpm order", "rpm = [0, 4000, 8000]", "rpm = [0, 8000, 4000]",
     "engine[0].rpm[2]", "4000.0", "strictly increasing"),
    ("power over rating", "power_full_W = [0, 500, 800]", "power_full_W = [0, 500, 900]",
     "engine[0].power_full_W[2]", "900", "[0, 800]"),
    ("nan", "semispan_m = 1.0", "semispan_m = nan", "surface[0].semispan_m", "nan", "(0, 100]"),
    ("position length", "position_m = [0.2, 0.5, 0.0]", "position_m = [0.2, 0.5]",
     "propeller[0].position_m", "[0.2, 0.5]", "array of 3 numbers"),
    ("top-level typo", "[mass]", "[masses]", "masses", "mass_kg", "mass"),
]


@pytest.mark.parametrize("old,new,key,value,allowed", [b[1:] for b in BAD],
                         ids=[b[0] for b in BAD])
def test_bad_input_names_file_key_and_value(tmp_path, old, new, key, value, allowed):
    assert old in BASE
    path = _write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(VehicleFileError) as info:
        load_vehicle(path)
    msg = str(info.value)
    assert isinstance(info.value, ValueError)
    assert str(path) in msg and "bad_vehicle.toml" in msg
    assert f"{key} = " in msg or f"{key}:" in msg, msg
    assert value in msg, msg
    assert allowed in msg, msg
    assert info.value.key == key


def test_duplicate_names(tmp_path):
    text = BASE.replace('name = "aileron"\n  side = 1', 'name = "aileron"\n  side = -1')
    text = text.replace("[[engine]]", """  [[surface.control_surface]]
  name = "aileron"
  side = 1
  chord_fraction = 0.25
  span_start = 0.5
  span_end = 0.9
  min_deg = -20.0
  max_deg = 20.0
  bandwidth_hz = 10.0
  rate_limit_deg_s = 300.0

[[engine]]""")
    with pytest.raises(VehicleFileError, match=r"surface\[0\]\.control_surface\[1\]\.name = "
                                               r"'aileron': duplicate control surface name"):
        load_vehicle(_write(tmp_path, text))
    engines = BASE[BASE.index("[[engine]]"):BASE.index("[[propeller]]")]
    with pytest.raises(VehicleFileError, match=r"engine\[1\]\.name = 'motor': duplicate engine"):
        load_vehicle(_write(tmp_path, BASE.replace("[[propeller]]", engines + "[[propeller]]")))


def test_overlapping_controls(tmp_path):
    text = BASE.replace("[[engine]]", """  [[surface.control_surface]]
  name = "flap"
  side = 1
  chord_fraction = 0.25
  span_start = 0.1
  span_end = 0.6
  min_deg = -20.0
  max_deg = 20.0
  bandwidth_hz = 10.0
  rate_limit_deg_s = 300.0

[[engine]]""")
    with pytest.raises(VehicleFileError, match="overlaps control surface 'aileron'"):
        load_vehicle(_write(tmp_path, text))


def test_bad_values_in_blade_csv(tmp_path):
    text = BASE.replace("r_R = [0.2, 0.4, 0.6, 0.8, 1.0]\n", 'geometry_csv = "blade.csv"\n')
    text = text.replace("  c_R = [0.15, 0.14, 0.12, 0.10, 0.06]\n", "")
    text = text.replace("  beta_deg = [35.0, 25.0, 18.0, 14.0, 11.0]\n", "")
    csv = tmp_path / "blade.csv"
    csv.write_text("# a comment\nr_R,c_R,beta_deg\n0.2,0.15,35\n0.6,-0.12,18\n1.0,0.06,11\n")
    path = _write(tmp_path, text)
    with pytest.raises(VehicleFileError) as info:
        load_vehicle(path)
    msg = str(info.value)
    assert "bad_vehicle.toml" in msg and "propeller[0].blade.c_R[1] = -0.12" in msg
    assert "blade.csv line 4" in msg and "(0, 1]" in msg
    csv.write_text("r_R,chord,beta_deg\n0.2,0.15,35\n1.0,0.06,11\n")
    with pytest.raises(VehicleFileError, match=r"geometry_csv = 'blade\.csv'.*columns"):
        load_vehicle(path)
    csv.unlink()
    with pytest.raises(VehicleFileError, match=r"propeller\[0\]\.blade\.geometry_csv"):
        load_vehicle(path)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(VehicleFileError, match="no such file or shipped name.*twing"):
        load_vehicle(tmp_path / "nope.toml")
    with pytest.raises(VehicleFileError, match="no such file or shipped name"):
        load_vehicle("no-such-vehicle")
    with pytest.raises(VehicleFileError, match="TOML syntax error"):
        load_vehicle(_write(tmp_path, "name = \n"))
    with pytest.raises(VehicleFileError, match=r"mass = \(missing\)"):
        load_vehicle(_write(tmp_path, 'name = "x"\n'))
    with pytest.raises(VehicleFileError, match="stand-alone propeller file"):
        load_vehicle(PKG_DIR / "apce_17x12.toml")
    with pytest.raises(VehicleFileError, match="a vehicle file"):
        load_propeller(PKG_DIR / "twing.toml")


def test_standalone_propeller_rejects_vehicle_keys(tmp_path):
    text = (PKG_DIR / "apce_17x12.toml").read_text()
    shutil.copy(PKG_DIR / "apce_17x12_geom.csv", tmp_path / "apce_17x12_geom.csv")
    path = tmp_path / "prop.toml"
    path.write_text(text.replace("[blade]", 'engine = "motor"\n\n[blade]'))
    with pytest.raises(VehicleFileError, match=r"prop\.toml: engine = 'motor': unknown key"):
        load_propeller(path)
    path.write_text(text.replace('rotation = "right"', 'rotation = "cw"'))
    with pytest.raises(VehicleFileError, match=r"rotation = 'cw'.*'right', 'left'"):
        load_propeller(path)
