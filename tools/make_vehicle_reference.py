"""Write docs/vehicle-file.md, the vehicle-file reference, from the loader itself.

Run from the repository root (``tests/tools/test_docs_vehicle.py`` checks that the committed
page equals a fresh one)::

    .venv/bin/python tools/make_vehicle_reference.py [--out docs/vehicle-file.md] [--check]

How: the readers of :class:`twing_sim.vehicle.validation.Table` are wrapped to record, for
every table, the keys its ``allow`` admits and, for every key read, the allowed range in the
loader's own words and the default. The shipped ``twing`` is loaded with every optional key
and table filled in (inline and tabulated blades, both bridge tables, every sensor), once
more with other sizes and names (a range that follows another value, e.g. ``hub_radius_m``
< ``diameter_m`` / 2, shows up as a difference and must have its words in ``DYNAMIC``), and
the shipped stand-alone propeller ``apce_17x12``. A key that a table allows but the sample
never reads stops the script.
"""

from __future__ import annotations

import copy
import dataclasses
import re
import sys
import tomllib
from collections import OrderedDict
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "vehicle-file.md"

#: Ranges and defaults that follow another value of the file, in words.
DYNAMIC: dict[tuple[str, str], tuple[str | None, str | None]] = {
    # (table, key): (allowed, default); None keeps the recorded one
    ("", "name"): (None, "the file stem"),
    ("surface", "tip_chord_m"): (None, "`root_chord_m`"),
    ("surface", "vertical"): (None, "true for kind = \"fin\", else false"),
    ("surface.control_surface", "span_end"): ("a number in (span_start, 1]", None),
    ("surface.control_surface", "side"): (
        "an integer: +1 or -1 on a mirrored surface (the starboard or port copy), 0 on a "
        "surface that is not mirrored", None),
    ("body", "cruciform_width_m"): (None, "`width_m`"),
    ("engine", "power_full_W"): ("an array of len(rpm) numbers (each in [0, max_power_W])", None),
    ("engine", "power_idle_W"): ("an array of len(rpm) numbers (each <= max_power_W)", None),
    ("propeller", "hub_radius_m"): ("a number in (0, diameter_m / 2), below the blade tip", None),
    ("propeller", "engine"): ("the name of an [[engine]] of this file", None),
    ("propeller", "c_R"): ("an array of len(r_R) numbers (each in (0, 1])", None),
    ("propeller", "beta_deg"): ("an array of len(r_R) numbers (each in [-90, 90])", None),
    ("propeller.blade", "c_R"): ("an array of len(r_R) numbers (each in (0, 1])", None),
    ("propeller.blade", "beta_deg"): ("an array of len(r_R) numbers (each in [-90, 90])", None),
    ("bridge.px4.output", "channels"): ("an array of distinct integers in [0, 15]", None),
    ("bridge.ardupilot.output", "channels"): ("an array of distinct integers in [0, 31]", None),
    ("bridge.px4.output", "actuator"): ("a propeller or control-surface name of this vehicle",
                                        None),
    ("bridge.ardupilot.output", "actuator"): (
        "a propeller or control-surface name of this vehicle", None),
}

#: The blade's keys: one of two forms is required, not each key.
BLADE_FORMS = "one form required: `r_R` + `c_R` + `beta_deg`, or `geometry_csv`"
EITHER: dict[tuple[str, str], str] = {
    **{(t, k): BLADE_FORMS for t in ("propeller", "propeller.blade", "blade")
       for k in ("r_R", "c_R", "beta_deg", "geometry_csv")},
    ("propeller", "blade"): "or the blade keys inline",
    ("", "blade"): "or the blade keys inline",  # a stand-alone propeller file
}

#: One line per table: what it is (``[x]`` a table, ``[[x]]`` an array of tables).
TABLES: dict[str, str] = {
    "": "Top level of the file.",
    "reference": "Reference area, chord and span of the coefficients (optional; default: the "
                 "first `kind = \"wing\"` surface, else 1).",
    "mass": "Mass, centre of gravity and inertia tensor about the CG (body axes). The tensor "
            "is [[Ixx, -Ixy, -Ixz], [-Ixy, Iyy, -Iyz], [-Ixz, -Iyz, Izz]]; it must be "
            "symmetric and positive definite, its principal moments must satisfy the "
            "triangle inequalities (I1 + I2 >= I3).",
    "body": "The fuselage (optional): a slender body for the panel method and its parasite "
            "drag.",
    "surface": "A lifting surface (wing, canard, fin, body plate), a trapezoid from its root "
               "leading edge; `mirrored` adds its mirror image about the plane of symmetry.",
    "surface.control_surface": "A control surface of that lifting surface and its servo. "
                               "Positive deflection: elevons trailing edge down, rudders "
                               "trailing edge to port. Names must differ from the aero "
                               "database's derivative cases (V, alpha, beta, p, q, r, "
                               "throttle, throttle_diff).",
    "engine": "An engine's power-available curve: power = idle + throttle * (full - idle), "
              "piecewise linear in rpm; idle may be negative (friction and pumping), so a "
              "windmilling propeller at idle finds a finite rpm.",
    "propeller": "A propeller on an engine. The blade is either inline (`r_R`, `c_R`, "
                 "`beta_deg` arrays, or `geometry_csv`) or a `[propeller.blade]` table with "
                 "the same keys. `geometry_csv` is relative to the TOML file: a header line "
                 "naming the columns r_R, c_R, beta_deg, `#` comment lines allowed.",
    "propeller.blade": "The blade of a propeller, as a table (the same keys as inline).",
    "sensors": "Sensor noise, bias, rate and latency (optional; every key has a default, a "
               "small-UAV autopilot; the defaults and their sources are in "
               "`twing_sim.vehicle.sensor_spec`). Rates and correlation times must be > 0, "
               "every other value >= 0.",
    "contact_point": "A ground-contact point (foot): a spring-damper normal to the ground "
                     "plus Coulomb friction.",
    "bridge": "Autopilot output channels -> plant actuators for `twing-sim sitl` (optional; "
              "not part of the plant, so not in the vehicle's hash). Each actuator takes the "
              "mean of its channels: throttle = clip(scale * mean(u) + offset, 0, 1), "
              "deflection = radians(scale_deg * mean(u) + offset_deg); u is PX4's control "
              "value, or ArduPilot's PWM normalised to (pwm - 1000) / 1000 for a propeller and "
              "(pwm - 1500) / 500 for a surface. Absent: the built-in table of the default "
              "airframe (see [SITL](sitl.md)).",
    "bridge.px4": "PX4's table: starts from the built-in table of `airframe` (13200: two "
                  "motors and two elevons; PX4's four-motor 1041 is refused: it cannot fly "
                  "this plant); `replace = true` keeps only the entries given here; "
                  "`parameters` names the PX4 airframe file that `twing-sim sitl --px4 DIR` "
                  "applies (relative to the vehicle file; see [SITL](sitl.md)).",
    "bridge.px4.output": "One actuator's entry (overrides or adds to the built-in table). "
                         "Propellers take `scale` and `offset`, control surfaces `scale_deg` "
                         "and `offset_deg`.",
    "bridge.ardupilot": "ArduPilot's table (JSON backend); `airframe = \"tailsitter\"` is the "
                        "only built-in table.",
    "bridge.ardupilot.output": "As `[[bridge.px4.output]]`, with ArduPilot's 32 servo "
                               "channels.",
}

#: What a key means, where its name does not say it all.
MEANING: dict[str, str] = {
    "name": "identifier: a letter, then letters, digits, `_` or `-`; unique among its kind",
    "description": "free text",
    "area_m2": "reference area", "chord_m": "reference chord", "span_m": "reference span",
    "mass_kg": "take-off mass", "cg_m": "centre of gravity, body FRD from the reference point",
    "inertia_kgm2": "inertia tensor about the CG, body axes (3 x 3)",
    "length_m": "body length", "width_m": "body width (and depth)",
    "nose_x_m": "body x of the nose", "frontal_area_m2": "frontal area of the parasite drag",
    "cd_frontal": "drag coefficient on the frontal area",
    "cruciform_width_m": "width of the cruciform body plates in the panel model",
    "kind": "what the surface is", "root_le_m": "root leading edge, body FRD",
    "semispan_m": "span of one side (of a fin: its height)", "root_chord_m": "root chord",
    "tip_chord_m": "tip chord", "section": "shipped 2-D section (0-180 deg tables)",
    "sweep_le_deg": "leading-edge sweep", "dihedral_deg": "dihedral",
    "incidence_deg": "incidence to the body x axis", "mirrored": "add the mirror image in y",
    "vertical": "a vertical surface (spans along z)",
    "span_sign": "spanwise direction: +1 along +y (or +z), -1 the other way",
    "chord_fraction": "flap chord over the local chord",
    "span_start": "inner end, fraction of the semispan", "span_end": "outer end, fraction of "
    "the semispan", "side": "which copy of a mirrored surface carries it",
    "min_deg": "servo lower limit", "max_deg": "servo upper limit",
    "bandwidth_hz": "servo first-order bandwidth", "rate_limit_deg_s": "servo rate limit",
    "max_power_W": "rated power", "rpm": "shaft speeds of the table, rev/min",
    "power_full_W": "power available at full throttle", "power_idle_W": "power at idle",
    "diameter_m": "disc diameter", "blades": "number of blades",
    "hub_radius_m": "hub radius (the blade and the slipstream start there)",
    "rotation": "right- or left-handed about the thrust axis",
    "position_m": "body FRD position", "engine": "the engine that drives it",
    "axis": "thrust direction, body FRD (normalised)", "blade": "the blade as a table",
    "r_R": "radial stations over the tip radius R", "c_R": "chord over R",
    "beta_deg": "blade pitch angle", "geometry_csv": "CSV file with the columns r_R, c_R, "
    "beta_deg", "stiffness_Npm": "spring stiffness", "damping_Nspm": "damper",
    "friction_coefficient": "Coulomb friction coefficient",
    "airframe": "which built-in table to start from",
    "parameters": "the PX4 airframe file for `sitl --px4` (optional)",
    "position_correlation_time_s": "correlation time of the wandering position error",
    "position_white_std_m": "white position noise per fix, 1 sigma",
    "replace": "true: only the entries of this table", "output": "actuator entries",
    "actuator": "the plant actuator this entry drives",
    "channels": "0-based output channels, averaged (PX4 0-15, ArduPilot 0-31)",
    "scale": "throttle per unit channel value", "offset": "throttle offset",
    "scale_deg": "deflection per unit channel value", "offset_deg": "deflection offset",
    "noise_density_mps2_per_rtHz": "white-noise density",
    "bias_sigma_mps2": "turn-on bias, 1 sigma",
    "bias_random_walk_mps3_per_rtHz": "bias random walk", "noise_density_radps_per_rtHz":
    "white-noise density", "bias_sigma_radps": "turn-on bias, 1 sigma",
    "bias_random_walk_radps2_per_rtHz": "bias random walk", "noise_density_T_per_rtHz":
    "white-noise density", "bias_sigma_T": "residual hard-iron bias, 1 sigma",
    "bias_random_walk_T_per_rts": "bias random walk",
    "bias_correlation_time_s": "bias correlation time (Gauss-Markov)",
    "rate_hz": "sample rate", "latency_s": "output delay", "noise_std_Pa": "white noise, 1 sigma",
    "bias_sigma_Pa": "offset, 1 sigma", "horizontal_std_m": "horizontal error, 1 sigma",
    "vertical_std_m": "vertical error, 1 sigma", "velocity_std_mps": "velocity error, 1 sigma",
}

#: Units from the key's suffix (first match wins).
UNITS: tuple[tuple[str, str], ...] = (
    (r"_mps2_per_rtHz$", "m/s²/√Hz"), (r"_mps3_per_rtHz$", "m/s³/√Hz"),
    (r"_radps_per_rtHz$", "rad/s/√Hz"), (r"_radps2_per_rtHz$", "rad/s²/√Hz"),
    (r"_T_per_rtHz$", "T/√Hz"), (r"_T_per_rts$", "T/√s"), (r"_mps2$", "m/s²"),
    (r"_mps$", "m/s"), (r"_radps$", "rad/s"), (r"_kgm2$", "kg m²"), (r"_m2$", "m²"),
    (r"_m$", "m"), (r"_kg$", "kg"), (r"_deg_s$", "deg/s"), (r"_deg$", "deg"),
    (r"_hz$", "Hz"), (r"_W$", "W"), (r"_Npm$", "N/m"), (r"_Nspm$", "N s/m"), (r"_Pa$", "Pa"),
    (r"_T$", "T"), (r"_s$", "s"), (r"^rpm$", "rev/min"), (r"^(r_R|c_R|chord_fraction|span_"
    r"start|span_end)$", "1"), (r"^(scale|offset)$", "1"),
)


@dataclasses.dataclass
class Key:
    allowed: str = ""
    default: str = ""
    required: bool = False


@dataclasses.dataclass
class TableInfo:
    array: bool = False
    keys: OrderedDict = dataclasses.field(default_factory=OrderedDict)  # name -> Key | None


def _norm(path: str) -> str:
    return re.sub(r"\[\d+\]", "", path)


def _show_default(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str):
        return f'"{value}"' if value else '""'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_show_default(v) for v in value) + "]"
    return str(value)


@contextmanager
def _recording(tables: dict[str, TableInfo]):
    """Wrap Table's readers so that each call records its table, key, range and default."""
    from twing_sim.vehicle.validation import MISSING, Table

    saved = {n: getattr(Table, n) for n in ("allow", "_raw", "check_numbers", "tables")}

    def info(t) -> TableInfo:
        return tables.setdefault(_norm(t.path), TableInfo())

    def other_file(t) -> bool:
        """A PX4 airframe file (``[bridge.px4] parameters``): its own format, in sitl.md."""
        return Path(str(t.file)).parent.name == "px4"

    def allow(self, required, optional=()):
        if other_file(self):
            return saved["allow"](self, required, optional)
        ti = info(self)
        for k in (*required, *optional):
            ti.keys.setdefault(k, None)
        for k in required:
            ti.keys[k] = ti.keys[k] or Key(required=True)
            ti.keys[k].required = True
        return saved["allow"](self, required, optional)

    def raw(self, key, default, allowed):
        if other_file(self):
            return saved["_raw"](self, key, default, allowed)
        ti = info(self)
        k = ti.keys.get(key) or Key()
        k.allowed = allowed
        k.required = k.required or default is MISSING
        k.default = ("" if default is MISSING or default is None
                     else f"`{_show_default(default)}`")
        ti.keys[key] = k
        return saved["_raw"](self, key, default, allowed)

    def check_numbers(self, key, values, **kw):
        if "[" not in key and not other_file(self):
            words = Table._array_words(kw.get("length"), kw.get("min_length", 1), kw.get("ge"),
                                       kw.get("gt"), kw.get("le"), kw.get("lt"),
                                       kw.get("increasing", False))
            ti = info(self)
            k = ti.keys.get(key) or Key()
            k.allowed = words
            ti.keys[key] = k
        return saved["check_numbers"](self, key, values, **kw)

    def tables_(self, key):
        if other_file(self):
            return saved["tables"](self, key)
        tables.setdefault(_norm(self.key_path(key)), TableInfo()).array = True
        k = info(self).keys.get(key) or Key()
        k.allowed = f"an array of tables ([[{_norm(self.key_path(key))}]])"
        info(self).keys[key] = k
        return saved["tables"](self, key)

    Table.allow, Table._raw, Table.check_numbers, Table.tables = (
        allow, raw, check_numbers, tables_)
    try:
        yield
    finally:
        for n, f in saved.items():
            setattr(Table, n, f)


def _full_sample(data_dir: Path) -> dict:
    """The shipped twing with every optional key and table given."""
    from twing_sim.vehicle import sensor_spec

    data = tomllib.loads((data_dir / "twing.toml").read_text(encoding="utf-8"))
    wing = data["surface"][0]
    wing.update(sweep_le_deg=0.0, dihedral_deg=0.0, incidence_deg=0.0, mirrored=True,
                vertical=False, span_sign=1)
    prop = data["propeller"][0]
    rows = [line.split(",") for line in (data_dir / "twing_blade.csv").read_text().splitlines()
            if line.strip() and not line.startswith("#")][1:]
    del prop["blade"]
    prop.update(axis=[1.0, 0.0, 0.0], r_R=[float(r[0]) for r in rows],
                c_R=[float(r[1]) for r in rows], beta_deg=[float(r[2]) for r in rows])
    defaults = sensor_spec.SensorConfig()
    data["sensors"] = {f.name: dataclasses.asdict(getattr(defaults, f.name))
                       for f in dataclasses.fields(defaults)}
    outputs = [{"actuator": "port_propeller", "channels": [1], "scale": 1.0, "offset": 0.0},
               {"actuator": "elevon_port", "channels": [4], "scale_deg": -25.0,
                "offset_deg": 0.0}]
    data["bridge"] = {"px4": {"airframe": 13200, "replace": False, "output": outputs,
                              "parameters": "px4/twing.toml"},
                      "ardupilot": {"airframe": "tailsitter", "replace": False,
                                    "output": copy.deepcopy(outputs)}}
    return data


def _variant(data: dict) -> dict:
    """Other sizes, counts and names: ranges that follow another value change."""
    data = copy.deepcopy(data)
    for i, e in enumerate(data["engine"]):
        e["name"] = f"engine_{i}"
        e["max_power_W"] *= 1.25
        for k in ("rpm", "power_full_W", "power_idle_W"):
            e[k] = e[k][:-1]
    for i, p in enumerate(data["propeller"]):
        p["engine"] = f"engine_{i}"
        p["diameter_m"] *= 1.1
    for s in data["surface"]:
        s["root_chord_m"] *= 1.2
        for c in s.get("control_surface", ()):
            c["span_start"] -= 0.05
    data["body"]["width_m"] *= 0.9
    p0 = data["propeller"][0]
    for k in ("r_R", "c_R", "beta_deg"):
        p0[k] = p0[k][1:]
    for ap in ("px4", "ardupilot"):
        data["bridge"][ap]["output"][0]["actuator"] = "starboard_propeller"
        data["bridge"][ap]["output"][0]["channels"] = [0]
    return data


def collect() -> tuple[dict[str, TableInfo], dict[str, TableInfo]]:
    """(vehicle-file tables, propeller-file tables), each key with its words and default."""
    sys.path.insert(0, str(ROOT))
    from twing_sim.vehicle import model
    from twing_sim.vehicle.validation import Table

    data_dir = ROOT / "twing_sim" / "vehicle" / "data"
    sample = _full_sample(data_dir)
    inline_csv = copy.deepcopy(sample)
    inline_csv["propeller"][1].update(inline_csv["propeller"][1].pop("blade"))
    runs = []
    for data in (sample, _variant(sample), inline_csv):
        tables: dict[str, TableInfo] = {}
        with _recording(tables):
            model._read_vehicle(Table(data, data_dir / "twing.toml", "", model.VehicleFileError),
                                data_dir / "twing.toml")
        runs.append(tables)
    tables, other, more = runs
    for path, ti in more.items():  # keys only the inline-CSV sample reads
        for name, key in ti.keys.items():
            if tables.setdefault(path, TableInfo(array=ti.array)).keys.get(name) is None:
                tables[path].keys[name] = key
    problems = []
    for path, ti in tables.items():
        for name, key in ti.keys.items():
            words = DYNAMIC.get((path, name), (None, None))
            if key is None:
                problems.append(f"{path or '(top level)'}.{name}: allowed but never read")
                continue
            okey = other.get(path, TableInfo()).keys.get(name)
            if okey is not None and (okey.allowed != key.allowed) and words[0] is None:
                problems.append(f"{path}.{name}: range follows another value "
                                f"({key.allowed!r} vs {okey.allowed!r}): add it to DYNAMIC")
            if okey is not None and (okey.default != key.default) and words[1] is None:
                problems.append(f"{path}.{name}: default follows another value: add it to "
                                "DYNAMIC")
            key.allowed = words[0] or key.allowed
            key.default = words[1] or key.default
    if problems:
        raise SystemExit("make_vehicle_reference: " + "; ".join(problems))
    prop_tables: dict[str, TableInfo] = {}
    with _recording(prop_tables):
        model.load_propeller("apce_17x12")
    for path, ti in prop_tables.items():
        for name, key in ti.keys.items():
            words = DYNAMIC.get(("propeller" + ("." + path if path else ""), name), (None, None))
            if key is not None:
                key.allowed = words[0] or key.allowed
    return tables, prop_tables


def _unit(name: str) -> str:
    for pattern, unit in UNITS:
        if re.search(pattern, name):
            return unit
    return ""


def _title(path: str, ti: TableInfo) -> str:
    if not path:
        return "Top level"
    return f"`[[{path}]]`" if ti.array else f"`[{path}]`"


def _table_rows(path: str, ti: TableInfo) -> list[str]:
    rows = ["| key | unit | allowed | default | meaning |", "|---|---|---|---|---|"]
    for name, key in ti.keys.items():
        meaning = MEANING.get(name, "")
        if key.allowed.startswith(("a table", "an array of tables")):
            meaning = "see below"
        default = EITHER.get((path, name)) or (
            "**required**" if key.required else key.default or "(absent)")
        rows.append(f"| `{name}` | {_unit(name)} | {key.allowed} | {default} | "
                    f"{meaning} |")
    return rows + [""]


HEADER = """# Vehicle file reference

A vehicle is one TOML file: `twing-sim ... --vehicle FILE`, `load_vehicle("FILE")` (a shipped
name such as `twing` or `twing-nofins` reads the packaged file,
`twing_sim/vehicle/data/twing.toml`, the commented example to start from). Every value is
checked when the file loads; a bad one stops with an error that names the file, the key path,
the value and what is allowed:

```
twing.toml: propeller[0].blade.c_R[3] = -0.1: out of range; allowed: a number > 0
```

Rules: units are SI and the key names carry them (`diameter_m`); angles are degrees in the
file (`*_deg`, `*_deg_s`) and radians inside. Positions are body FRD (X forward along the
thrust line, which points up in hover; Y starboard; Z down) from the vehicle's reference point,
which the file chooses (the `twing` uses the wing root leading edge). Numbers must be finite;
an integer is accepted where a number is expected, a boolean never. An unknown key (a typo) is
rejected with the closest allowed key. `[x]` is a table, `[[x]]` an array of tables (one
entry per component, in order: the order of the control surfaces is the order of
`Commands.surfaces_rad`, that of the propellers the order of `Commands.throttle`).

Hashes: `Vehicle.hash` covers everything loaded except `name`, `description` and `[bridge]`
(formatting, comments, key order and `1` vs `1.0` do not change it); `Vehicle.aero_hash`
covers the aerodynamic part only (geometry, propellers, engine curves, CG, control limits),
what an aero database depends on.

*This page is generated by `tools/make_vehicle_reference.py` from the loader; "allowed" is
the loader's own wording.*
"""


def _sensor_text(path: str) -> str:
    """A ``[sensors.NAME]`` table's words: its config class's docstring."""
    from twing_sim.vehicle.sensor_spec import SensorConfig

    name = path.removeprefix("sensors.")
    field = {f.name: f for f in dataclasses.fields(SensorConfig)}.get(name)
    if field is None:
        return ""
    return " ".join((field.default_factory.__doc__ or "").split())


def render() -> str:
    """The page's text."""
    tables, prop_tables = collect()
    lines = [HEADER]
    for path, ti in tables.items():
        if not ti.keys:
            continue
        lines += [f"## {_title(path, ti)}", "", TABLES.get(path) or _sensor_text(path), ""]
        lines += _table_rows(path, ti)
    lines += ["## Stand-alone propeller file", "",
              "`twing-sim aero prop --prop FILE` and `load_propeller(FILE)` read one propeller "
              "(shipped: `apce_17x12`, the APC 17x12E): the keys of a `[[propeller]]` table at "
              "the top level, without `position_m`, `axis` and `engine`; the propeller sits at "
              "the origin of its own axes, thrust along +X. A file with a top-level "
              "`diameter_m` is a propeller file.", ""]
    for path, ti in prop_tables.items():
        if ti.keys:
            lines += [f"### Propeller file: {'top level' if not path else '`[' + path + ']`'}", ""]
            lines += _table_rows(path, ti)
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, str(ROOT / "tools"))
    from docs_page import write_or_check

    return write_or_check(render, OUT, __doc__.splitlines()[0], argv)


if __name__ == "__main__":
    sys.exit(main())
