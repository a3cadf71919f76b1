"""Autopilot output mapping of a vehicle: the optional ``[bridge.px4]`` and
``[bridge.ardupilot]`` tables of a vehicle file (used by :mod:`twing_sim.bridge`).

An autopilot drives the plant through numbered output channels: PX4's
``HIL_ACTUATOR_CONTROLS.controls[16]`` (motors 0..1, servos -1..1) or ArduPilot's servo PWM
(normalised here to u = (pwm - 1000) / 1000 for a propeller, (pwm - 1500) / 500 for a control
surface). Each plant actuator (a propeller's throttle or a control surface, by its vehicle-file
name) takes the mean of one or more channels::

    throttle       = clip(scale * mean(u[channels]) + offset, 0, 1)
    deflection_rad = radians(scale_deg * mean(u[channels]) + offset_deg)

An actuator that no entry names stays idle (throttle 0) or neutral (0 rad). File layout::

    [bridge.px4]               # optional; absent: the default table of airframe 13200
    airframe = 13200           # the built-in default table to start from (13200 only)
    parameters = "px4/twing.toml"  # optional: the PX4 airframe (relative to the vehicle file,
                               # else a shipped one: a copied vehicle file keeps working)
    replace = false            # true: only the [[bridge.px4.output]] entries below
    [[bridge.px4.output]]      # overrides (or adds) the entry of one actuator
    actuator = "elevon_port"   # a propeller or control-surface name of this vehicle
    channels = [4]             # 0-based output indices (PX4 0..15, ArduPilot 0..31), averaged
    scale_deg = -25.0          # surfaces: scale_deg / offset_deg; propellers: scale / offset
    offset_deg = 0.0

    [bridge.ardupilot]         # the same keys; airframe = "tailsitter" is the only default

Built-in defaults (names of the shipped ``twing``; docs/sitl.md derives the signs). The
elevon sign: PX4's ``CA_SV_CS*_TRQ_P > 0`` is a nose-up (positive pitch) torque, which the
plant's elevons (positive = trailing edge down) make with a negative deflection:

* PX4 13200 (``generic_vtol_tailsitter``, 2 motors + 2 elevons; PWM_MAIN_FUNC1..2 = 101, 102,
  PWM_MAIN_FUNC5..6 = 201, 202): motor 1 (channel 0, CA_ROTOR0_PY > 0) the starboard propeller,
  motor 2 (channel 1) the port one; servo 1 (channel 4, CA_SV_CS0 = left elevon) elevon_port,
  servo 2 (channel 5) elevon_starboard, scale_deg -25; rudders neutral.
* PX4's SITL airframe 1041 (a *four*-rotor tail-sitter) has no table: it pitches with front and
  back rotor pairs, which two engines cannot do (averaged per engine the pitch command cancels)
  and it locks the elevons in hover; it cannot fly this plant (``airframe = 1041`` fails and
  says so).
* ArduPilot tailsitter (Q_TAILSIT_ENABLE = 1; SERVO1..5_FUNCTION = 77, 78, 73, 74, 21):
  channel 0 elevon_port, 1 elevon_starboard (scale_deg -25), 2 port_propeller, 3
  starboard_propeller, 4 both rudders (scale_deg 25).

PX4 airframe file (``parameters``, :class:`Px4Airframe`): the parameters ``twing-sim sitl
--px4 DIR`` boots PX4 with, each with the reason for its value::

    autostart = 1041           # the SITL airframe script PX4 sources (SYS_AUTOSTART)
    [parameters]
    CA_ROTOR_COUNT = { value = 2, reason = "two engines" }

Names are PX4's (upper case, at most 16 characters), values finite numbers (an integer stays
an integer), reasons non-empty. Checked against the output table: every mapped channel ``c``
has ``PWM_MAIN_FUNC<c+1>`` set, a motor function (101..112) for a propeller and a servo
function (201..208) for a surface, and ``CA_ROTOR_COUNT`` equals the number of motor outputs.

Vehicle layer (with ``twing_sim.vehicle.model``): imports only ``twing_sim.vehicle.validation``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from twing_sim.vehicle.validation import Table, load_toml

__all__ = ["AUTOPILOT_CHANNELS", "BridgeConfig", "OutputMap", "OutputMapping", "Px4Airframe",
           "Px4Parameter", "default_output_map", "px4_airframe_path", "read_bridge",
           "read_px4_airframe", "resolve_output_map"]

#: Output channels per autopilot: PX4 HIL_ACTUATOR_CONTROLS.controls, ArduPilot servo PWM.
AUTOPILOT_CHANNELS = {"px4": 16, "ardupilot": 32}
_AIRFRAMES = {"px4": (13200,), "ardupilot": ("tailsitter",)}
_FOUR_ROTOR = 1041
_PARAM_NAME = r"[A-Z][A-Z0-9_]{0,15}"


@dataclass(frozen=True)
class OutputMapping:
    """One actuator fed by the mean of ``channels``: ``scale`` and ``offset`` in the actuator's
    unit (throttle 0..1, or rad for a surface) per unit of normalised channel value."""

    actuator: str
    channels: tuple[int, ...]
    scale: float
    offset: float = 0.0


@dataclass(frozen=True)
class OutputMap:
    """An autopilot's output table: the default ``airframe`` it started from and the entries."""

    autopilot: str
    airframe: int | str
    outputs: tuple[OutputMapping, ...]


@dataclass(frozen=True)
class Px4Parameter:
    """One PX4 parameter of an airframe: ``value`` (int or float) and why it has it."""

    name: str
    value: int | float
    reason: str


@dataclass(frozen=True)
class Px4Airframe:
    """A PX4 airframe (module docstring): the SITL ``autostart`` script and the parameters
    set over it, read from ``source``."""

    autostart: int
    parameters: tuple[Px4Parameter, ...]
    source: str = ""

    def values(self) -> dict[str, int | float]:
        """Parameter name -> value."""
        return {p.name: p.value for p in self.parameters}


@dataclass(frozen=True)
class BridgeConfig:
    """The ``[bridge]`` table as written (``None``: that autopilot's table is absent).
    Entries are validated against the vehicle's actuator names at load; ``px4_airframe`` is
    the PX4 airframe file named by ``[bridge.px4] parameters`` (``None``: none)."""

    px4: OutputMap | None = None
    ardupilot: OutputMap | None = None
    px4_airframe: Px4Airframe | None = None


_DEG = 0.017453292519943295
_T = ("port_propeller", "starboard_propeller")
_E = ("elevon_port", "elevon_starboard")
_R = ("rudder_port", "rudder_starboard")
_DEFAULTS: dict[tuple[str, int | str], tuple[OutputMapping, ...]] = {
    ("px4", 13200): (OutputMapping(_T[0], (1,), 1.0), OutputMapping(_T[1], (0,), 1.0),
                     OutputMapping(_E[0], (4,), -25.0 * _DEG),
                     OutputMapping(_E[1], (5,), -25.0 * _DEG)),
    ("ardupilot", "tailsitter"): (
        OutputMapping(_E[0], (0,), -25.0 * _DEG), OutputMapping(_E[1], (1,), -25.0 * _DEG),
        OutputMapping(_T[0], (2,), 1.0), OutputMapping(_T[1], (3,), 1.0),
        OutputMapping(_R[0], (4,), 25.0 * _DEG), OutputMapping(_R[1], (4,), 25.0 * _DEG)),
}


def default_output_map(autopilot: str, airframe: int | str | None = None) -> OutputMap:
    """The built-in table (module docstring) of ``autopilot`` for ``airframe``
    (default: 13200 for PX4, "tailsitter" for ArduPilot)."""
    if autopilot not in _AIRFRAMES:
        raise ValueError(f"autopilot {autopilot!r}: expected one of {tuple(_AIRFRAMES)}")
    frame = _AIRFRAMES[autopilot][0] if airframe is None else airframe
    if (autopilot, frame) not in _DEFAULTS:
        raise ValueError(f"{autopilot} airframe {frame!r}: built-in tables exist for "
                         f"{_AIRFRAMES[autopilot]}")
    return OutputMap(autopilot, frame, _DEFAULTS[(autopilot, frame)])


def resolve_output_map(config: BridgeConfig | None, autopilot: str, propellers: tuple[str, ...],
                       surfaces: tuple[str, ...], source: str = "vehicle") -> OutputMap:
    """The table the bridge uses: the vehicle's (already merged with its default at load) or
    the built-in default, checked against the vehicle's actuator names."""
    table = getattr(config, autopilot, None) if config is not None else None
    table = default_output_map(autopilot) if table is None else table
    known = set(propellers) | set(surfaces)
    missing = [m.actuator for m in table.outputs if m.actuator not in known]
    if missing:
        raise ValueError(f"{source}: the {autopilot} output table (airframe {table.airframe!r})"
                         f" names {missing}, not actuators of this vehicle "
                         f"({', '.join(propellers + surfaces)}); add a [bridge.{autopilot}] "
                         "table with replace = true")
    return table


def read_bridge(t: Table | None, propellers: tuple[str, ...],
                surfaces: tuple[str, ...]) -> BridgeConfig | None:
    """The ``[bridge]`` table (``None``: absent). Unknown keys, channels out of range, an
    actuator name the vehicle lacks or a duplicate entry fail naming the key path."""
    if t is None:
        return None
    t.allow((), tuple(_AIRFRAMES))
    maps = {ap: _read_map(t.table(ap, None), ap, propellers, surfaces) for ap in _AIRFRAMES}
    px4 = t.table("px4", None)
    airframe = None
    if px4 is not None and px4.has("parameters"):
        name = px4.string("parameters", pattern=r"(?!/)(?!.*\.\.)[^\\]+\.toml",
                          pattern_words="naming a .toml file relative to the vehicle file")
        airframe = read_px4_airframe(px4_airframe_path(Path(t.file).parent, name), t.error)
        check_airframe_outputs(airframe, maps["px4"], propellers, px4)
    return BridgeConfig(**maps, px4_airframe=airframe)


def px4_airframe_path(vehicle_dir: Path, name: str) -> Path:
    """Where ``[bridge.px4] parameters = name`` points: beside the vehicle file if it is
    there, else the shipped file of that name (``twing_sim/vehicle/data``), so that a copy of
    a shipped vehicle file elsewhere keeps its airframe; else the (missing) local path, which
    the reader reports."""
    local = vehicle_dir / name
    if local.is_file():
        return local
    from importlib import resources

    shipped = Path(str(resources.files("twing_sim.vehicle").joinpath("data", name)))
    return shipped if shipped.is_file() else local


def read_px4_airframe(path: str | Path, error=None) -> Px4Airframe:
    """A PX4 airframe file (module docstring); errors name the file, key and value."""
    t = load_toml(path) if error is None else load_toml(path, error)
    t.allow(("autostart", "parameters"))
    autostart = t.integer("autostart", ge=1, le=99999999)
    params = t.table("parameters")
    out = []
    for name in params.data:
        if not isinstance(name, str) or re.fullmatch(_PARAM_NAME, name) is None:
            params.fail(name, params.data[name], "a PX4 parameter name (A-Z, 0-9, _; at most "
                        "16 characters)", "not a PX4 parameter name")
        e = params.table(name)
        e.allow(("value", "reason"))
        raw = e.data.get("value")
        value: int | float = raw if isinstance(raw, int) and not isinstance(raw, bool) \
            else e.number("value")
        reason = e.string("reason", pattern=r"\s*\S.*", pattern_words="(not empty)")
        out.append(Px4Parameter(name, value, reason.strip()))
    if not out:
        params.fail(None, {}, "at least one parameter", "empty")
    return Px4Airframe(autostart, tuple(out), str(path))


def check_airframe_outputs(airframe: Px4Airframe, table: OutputMap | None,
                           propellers: tuple[str, ...], t: Table) -> None:
    """The airframe drives every channel the output table reads (module docstring)."""
    table = table or default_output_map("px4")
    values = airframe.values()
    motors = [v for k, v in values.items() if k.startswith("PWM_MAIN_FUNC") and 101 <= v <= 112]
    for m in table.outputs:
        want, lo = ("a motor", 101) if m.actuator in propellers else ("a servo", 201)
        for c in m.channels:
            key = f"PWM_MAIN_FUNC{c + 1}"
            f = values.get(key, 0)
            if not lo <= f <= lo + (11 if lo == 101 else 7):
                t.fail("parameters", airframe.source, f"{key} = {want} function for channel {c}"
                       f" ({m.actuator})", f"{key} is {f}")
    count = values.get("CA_ROTOR_COUNT")
    if count is not None and count != len(motors):
        t.fail("parameters", airframe.source, f"CA_ROTOR_COUNT = {len(motors)} (the motor "
               "outputs PWM_MAIN_FUNC* = 101..112)", f"CA_ROTOR_COUNT is {count}")


def _read_map(t: Table | None, autopilot: str, propellers: tuple[str, ...],
              surfaces: tuple[str, ...]) -> OutputMap | None:
    if t is None:
        return None
    t.allow((), ("airframe", "replace", "output") + (("parameters",) if autopilot == "px4"
                                                      else ()))
    frames = _AIRFRAMES[autopilot]
    if autopilot == "px4":
        if t.data.get("airframe") == _FOUR_ROTOR:
            t.fail("airframe", _FOUR_ROTOR, "13200 (two rotors and elevons, this vehicle's "
                   "layout)", "PX4's SITL airframe 1041 is a four-rotor tail-sitter: it "
                   "pitches with rotor pairs two engines cannot follow and locks the elevons in"
                   " hover, so it cannot fly this plant (docs/sitl.md)")
        frame: int | str = t.integer("airframe", frames[0], choices=frames)
    else:
        frame = t.string("airframe", frames[0], choices=frames)
    replace = t.boolean("replace", False)
    names = propellers + surfaces
    entries: dict[str, OutputMapping] = {}
    for e in t.tables("output"):
        is_prop = e.has("actuator") and e.data["actuator"] in propellers
        e.allow(("actuator", "channels"), ("scale", "offset") if is_prop
                else ("scale_deg", "offset_deg"))
        name = e.string("actuator", choices=names)
        n = AUTOPILOT_CHANNELS[autopilot]
        chans = e.numbers("channels", ge=0, le=n - 1)
        if any(c != int(c) for c in chans) or len(set(chans)) != len(chans):
            e.fail("channels", list(chans), f"distinct integers 0..{n - 1}", "not allowed")
        if name in entries:
            e.fail("actuator", name, "an actuator not mapped before in this table",
                   "duplicate actuator")
        if is_prop:
            scale, offset = e.number("scale", 1.0), e.number("offset", 0.0)
        else:
            scale, offset = e.number("scale_deg") * _DEG, e.number("offset_deg", 0.0) * _DEG
        entries[name] = OutputMapping(name, tuple(int(c) for c in chans), scale, offset)
    base = {} if replace else {m.actuator: m for m in _DEFAULTS[(autopilot, frame)]}
    base.update(entries)
    missing = [name for name in base if name not in names]
    if missing:
        t.fail("replace", replace, "true (with [[output]] entries for this vehicle's actuators)",
               f"the built-in {frame!r} table names {missing}, not actuators of this vehicle")
    return OutputMap(autopilot, frame, tuple(base.values()))
