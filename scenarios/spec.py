"""Scenario files (TOML, shipped as package data in ``scenarios/data``) -> frozen ``Scenario``.

Layout (every key validated; errors name the file, key, value and the allowed range)::

    name = "hover-crosswind"          # the file's stem
    description = "..."
    duration_s = 30.0
    dt_s = 0.004                      # plant step
    control_rate_hz = 125.0           # controller updates (a whole number of plant steps)
    seed = 0
    database_grid = "medium"          # the cached database the run uses (built if missing)

    [initial]                          # where the run starts
    kind = "hover-trim"                # hover-trim | level-trim | ground (standing on the tail)
    position_ned_m = [0, 0, -10]
    heading_deg = 0                    # hover: the belly's heading; level: the nose's
    airspeed_mps = 0                   # level-trim only
    trim_in_wind = true                # false: start from the still-air trim, the wind on

    [wind]                             # steady + turbulence + 1-cos gusts (twing_sim.plant.wind)
    speed_mps = 6.096
    direction_from_deg = 0             # where the wind comes from (0: north)
    turbulence = "none"                # none | light | moderate | severe
    [[wind.gust]]
    start_s = 10.0
    duration_s = 2.0
    peak_ned_mps = [-3, 0, 0]

    [controller]
    kind = "hover"                     # hover | transition | cruise

    [[reference]]                      # set-points, linear between entries, held after the last
    t_s = 0
    position_ned_m = [0, 0, -10]       # hover
    heading_deg = 0
    airspeed_mps = 0                   # transition / cruise

    [landing]                          # optional: from start_s, touching down idles the engines
    start_s = 25.0

    [[fault]]            # engine-out | actuator-stuck | actuator-floating | sensor-dropout
    kind = "engine-out"
    target = "starboard_propeller"     # a propeller or surface name, or "gps" for a dropout
    start_s = 10.0
    end_s = 1e9

    [[metric]]
    name = "horizontal_error_rms"      # shown name; kind defaults to the name
    kind = "horizontal_error_rms"      # see scenarios.metrics.METRICS
    threshold = 0.5
    pass_if = "<="                     # <= | >=
    after_s = 5.0                      # evaluated over t >= after_s
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from twing_sim.vehicle.validation import ConfigError, Table, load_toml

__all__ = ["FaultSpec", "GustSpec", "InitialSpec", "MetricSpec", "ReferencePoint", "Scenario",
           "WindSpec", "list_scenarios", "load_scenario", "scenario_path"]

INITIAL_KINDS = ("hover-trim", "level-trim", "ground")
CONTROLLER_KINDS = ("hover", "transition", "cruise")
FAULT_KINDS = ("engine-out", "actuator-stuck", "actuator-floating", "sensor-dropout")
TURBULENCE = ("none", "light", "moderate", "severe")


@dataclass(frozen=True)
class InitialSpec:
    kind: str
    position_ned_m: tuple[float, float, float]
    heading_rad: float
    airspeed_mps: float
    trim_in_wind: bool  # trim in the scenario's steady wind (False: in still air)


@dataclass(frozen=True)
class GustSpec:
    start_s: float
    duration_s: float
    peak_ned_mps: tuple[float, float, float]


@dataclass(frozen=True)
class WindSpec:
    speed_mps: float
    direction_from_rad: float
    turbulence: str
    gusts: tuple[GustSpec, ...]

    @property
    def steady_ned_mps(self) -> tuple[float, float, float]:
        c, s = math.cos(self.direction_from_rad), math.sin(self.direction_from_rad)
        return (-self.speed_mps * c, -self.speed_mps * s, 0.0)


@dataclass(frozen=True)
class ReferencePoint:
    t_s: float
    position_ned_m: tuple[float, float, float] | None
    heading_rad: float
    airspeed_mps: float


@dataclass(frozen=True)
class FaultSpec:
    kind: str
    target: str
    start_s: float
    end_s: float


@dataclass(frozen=True)
class MetricSpec:
    name: str
    kind: str
    threshold: float
    pass_if: str
    after_s: float
    before_s: float
    value: float  # a metric's parameter (e.g. the target airspeed); NaN = unused


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    source: str
    vehicle: str
    duration_s: float
    dt_s: float
    control_rate_hz: float
    seed: int
    database_grid: str
    initial: InitialSpec
    wind: WindSpec
    controller: str
    reference: tuple[ReferencePoint, ...]
    landing_start_s: float | None
    faults: tuple[FaultSpec, ...]
    metrics: tuple[MetricSpec, ...]

    @property
    def reference_times_s(self) -> tuple[float, ...]:
        return tuple(r.t_s for r in self.reference)

    @property
    def steps_per_update(self) -> int:
        return max(1, round(1.0 / (self.control_rate_hz * self.dt_s)))


def _data_dir() -> Path:
    return Path(str(resources.files("scenarios") / "data"))


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios, sorted."""
    return sorted(p.stem for p in _data_dir().glob("*.toml"))


def scenario_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    shipped = _data_dir() / f"{name_or_path}.toml"
    if not shipped.is_file():
        raise ConfigError(str(name_or_path), "", str(name_or_path),
                          f"a shipped scenario ({', '.join(list_scenarios())}) or a TOML file",
                          "unknown scenario")
    return shipped


def _vec(t: Table, key: str, default=None) -> tuple[float, float, float] | None:
    """The 3-vector at ``key``; ``default`` (None: the key is optional) when absent."""
    if default is None and not t.has(key):
        return None
    return tuple(t.vector(key, default))


def _initial(t: Table) -> InitialSpec:
    t.allow(("kind",), ("position_ned_m", "heading_deg", "airspeed_mps", "trim_in_wind"))
    kind = t.string("kind", choices=INITIAL_KINDS)
    pos = _vec(t, "position_ned_m", (0.0, 0.0, -10.0))
    speed = t.number("airspeed_mps", 0.0, ge=0.0, le=60.0)
    if kind == "level-trim" and speed <= 0.0:
        t.fail("airspeed_mps", speed, "a number > 0 for a level-trim start", "out of range")
    return InitialSpec(kind, pos, math.radians(t.number("heading_deg", 0.0, ge=-360.0,
                                                         le=360.0)), speed,
                       t.boolean("trim_in_wind", True))


def _wind(t: Table | None) -> WindSpec:
    if t is None:
        return WindSpec(0.0, 0.0, "none", ())
    t.allow((), ("speed_mps", "direction_from_deg", "turbulence", "gust"))
    gusts = []
    for g in (t.tables("gust") if t.has("gust") else []):
        g.allow(("start_s", "duration_s", "peak_ned_mps"))
        gusts.append(GustSpec(g.number("start_s", ge=0.0), g.number("duration_s", gt=0.0),
                              tuple(g.vector("peak_ned_mps"))))
    return WindSpec(t.number("speed_mps", 0.0, ge=0.0, le=30.0),
                    math.radians(t.number("direction_from_deg", 0.0, ge=-360.0, le=360.0)),
                    t.string("turbulence", "none", choices=TURBULENCE), tuple(gusts))


def _reference(ts: list[Table], duration: float) -> tuple[ReferencePoint, ...]:
    out = []
    for t in ts:
        t.allow(("t_s",), ("position_ned_m", "heading_deg", "airspeed_mps"))
        time_s = t.number("t_s", ge=0.0, le=duration)
        if out and time_s < out[-1].t_s:
            t.fail("t_s", time_s, f"a time >= the previous entry's {out[-1].t_s:g} s",
                   "not increasing")
        out.append(ReferencePoint(time_s, _vec(t, "position_ned_m"),
                                  math.radians(t.number("heading_deg", 0.0, ge=-360.0,
                                                        le=360.0)),
                                  t.number("airspeed_mps", 0.0, ge=0.0, le=60.0)))
    return tuple(out)


def _faults(ts: list[Table], names: tuple[str, ...]) -> tuple[FaultSpec, ...]:
    out = []
    for t in ts:
        t.allow(("kind", "target", "start_s"), ("end_s",))
        kind = t.string("kind", choices=FAULT_KINDS)
        allowed = {"engine-out": [n for n in names if n.endswith("propeller")],
                   "sensor-dropout": ["gps"]}.get(kind, [n for n in names
                                                        if not n.endswith("propeller")])
        target = t.string("target", choices=allowed)
        start = t.number("start_s", ge=0.0)
        out.append(FaultSpec(kind, target, start, t.number("end_s", math.inf, gt=start)))
    return tuple(out)


def _metrics(ts: list[Table]) -> tuple[MetricSpec, ...]:
    from scenarios.metrics import METRICS

    out = []
    for t in ts:
        t.allow(("name", "threshold"), ("kind", "pass_if", "after_s", "before_s", "value"))
        name = t.string("name")
        kind = t.string("kind", name, choices=sorted(METRICS))
        out.append(MetricSpec(name, kind, t.number("threshold"),
                              t.string("pass_if", "<=", choices=("<=", ">=")),
                              t.number("after_s", 0.0, ge=0.0),
                              t.number("before_s", math.inf, ge=0.0),
                              t.number("value", math.nan) if t.has("value") else math.nan))
    return tuple(out)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name, or a scenario TOML file."""
    path = scenario_path(name_or_path)
    root = load_toml(path)
    root.allow(("duration_s", "initial", "controller", "metric"),
               ("name", "description", "vehicle", "dt_s", "control_rate_hz", "seed",
                "database_grid", "wind", "reference", "landing", "fault"))
    from twing_sim.vehicle.model import load_vehicle

    vehicle = root.string("vehicle", "twing")
    v = load_vehicle(vehicle)
    duration = root.number("duration_s", gt=0.0, le=3600.0)
    dt = root.number("dt_s", 0.004, gt=0.0, le=0.02)
    rate = root.number("control_rate_hz", 125.0, gt=0.0, le=1.0 / dt + 1e-9)
    ctl = root.table("controller")
    ctl.allow(("kind",))
    landing = root.table("landing", None)
    if landing is not None:
        landing.allow(("start_s",))
    refs = _reference(root.tables("reference") if root.has("reference") else [], duration)
    if not refs:
        raise ConfigError(str(path), "reference", "(missing)",
                          "at least one [[reference]] entry", "no set-points")
    return Scenario(
        name=root.string("name", path.stem), description=root.string("description", ""),
        source=str(path), vehicle=vehicle, duration_s=duration, dt_s=dt,
        control_rate_hz=rate, seed=root.integer("seed", 0, ge=0),
        database_grid=root.string("database_grid", "medium"),
        initial=_initial(root.table("initial")), wind=_wind(root.table("wind", None)),
        controller=ctl.string("kind", choices=CONTROLLER_KINDS), reference=refs,
        landing_start_s=None if landing is None else landing.number("start_s", ge=0.0),
        faults=_faults(root.tables("fault") if root.has("fault") else [],
                       tuple(v.propeller_names) + tuple(v.surface_names)),
        metrics=_metrics(root.tables("metric")))
