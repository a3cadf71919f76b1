"""Pass/fail metrics of a scenario run, each a pure function of the run's record.

A ``RunRecord`` holds one row per controller update (time, truth state, the set-point, what
the mixer commanded and whether each actuator sat on a limit), plus the run's outcome (the
trim tilt of its wind, whether it diverged). ``METRICS[kind](record, spec) -> (value, unit)``
over the window ``spec.after_s <= t <= spec.before_s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["METRICS", "MetricResult", "RunRecord", "evaluate"]


@dataclass(frozen=True, eq=False)
class RunRecord:
    t_s: np.ndarray  # (k,)
    position_ned_m: np.ndarray  # (k, 3)
    velocity_ned_mps: np.ndarray  # (k, 3)
    quat_body_to_ned_wxyz: np.ndarray  # (k, 4)
    omega_body_radps: np.ndarray  # (k, 3)
    airspeed_mps: np.ndarray  # (k,) |v - wind|
    reference_position_ned_m: np.ndarray  # (k, 3) (NaN where the mode holds no position)
    reference_airspeed_mps: np.ndarray  # (k,)
    reference_heading_rad: np.ndarray  # (k,)
    inputs: np.ndarray  # (k, n_u) mixer output
    at_limit: np.ndarray  # (k, n_u) bool
    input_labels: tuple[str, ...]
    ground_height_m: np.ndarray  # (k,) height of the lowest foot above the ground
    trim_tilt_rad: float
    diverged: str | None  # the divergence message, or None
    touchdown_index: int | None  # first update on the ground after the landing start

    def window(self, after_s: float, before_s: float) -> np.ndarray:
        return (self.t_s >= after_s - 1e-9) & (self.t_s <= before_s + 1e-9)


@dataclass(frozen=True)
class MetricResult:
    value: float | None
    threshold: float
    unit: str
    passed: bool

    def to_json(self) -> dict:
        value = None if self.value is None or not math.isfinite(self.value) else self.value
        return {"value": value, "threshold": self.threshold, "unit": self.unit,
                "passed": self.passed}


def tilt_from_vertical_rad(q: np.ndarray) -> np.ndarray:
    """Angle of body X from the vertical (rad) of quaternions q (..., 4) (body -> NED)."""
    w, x, y, z = q.T
    up = -2.0 * (x * z - w * y)
    return np.arccos(np.clip(up, -1.0, 1.0))


def _horizontal_error(r: RunRecord) -> np.ndarray:
    return np.hypot(*(r.position_ned_m[:, :2] - r.reference_position_ned_m[:, :2]).T)


def _altitude_error(r: RunRecord) -> np.ndarray:
    return np.abs(r.position_ned_m[:, 2] - r.reference_position_ned_m[:, 2])


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def horizontal_error_rms(r, m):
    return _rms(_horizontal_error(r)[r.window(m.after_s, m.before_s)]), "m"


def horizontal_error_max(r, m):
    e = _horizontal_error(r)[r.window(m.after_s, m.before_s)]
    return (float(np.max(e)) if len(e) else math.nan), "m"


def altitude_error_rms(r, m):
    return _rms(_altitude_error(r)[r.window(m.after_s, m.before_s)]), "m"


def altitude_excursion(r, m):
    e = _altitude_error(r)[r.window(m.after_s, m.before_s)]
    return (float(np.max(e)) if len(e) else math.nan), "m"


def tilt_error(r, m):
    """|mean tilt from vertical - the trim tilt of the scenario's steady wind|, deg."""
    tilt = tilt_from_vertical_rad(r.quat_body_to_ned_wxyz)[r.window(m.after_s, m.before_s)]
    return (math.degrees(abs(float(np.mean(tilt)) - r.trim_tilt_rad)) if len(tilt)
            else math.nan), "deg"


def max_tilt(r, m):
    tilt = tilt_from_vertical_rad(r.quat_body_to_ned_wxyz)[r.window(m.after_s, m.before_s)]
    return (math.degrees(float(np.max(tilt))) if len(tilt) else math.nan), "deg"


def max_tilt_before_touchdown(r, m):
    """Largest tilt from the vertical from ``after_s`` to the touchdown (or the end), deg."""
    end = len(r.t_s) if r.touchdown_index is None else r.touchdown_index + 1
    w = r.window(m.after_s, m.before_s)
    w[end:] = False
    tilt = tilt_from_vertical_rad(r.quat_body_to_ned_wxyz)[w]
    return (math.degrees(float(np.max(tilt))) if len(tilt) else math.nan), "deg"


def saturation_fraction(r, m):
    """The largest fraction of the updates any one actuator sat on a limit, %."""
    sat = r.at_limit[r.window(m.after_s, m.before_s)]
    return (100.0 * float(np.max(np.mean(sat, axis=0))) if len(sat) else math.nan), "%"


def time_to_airspeed(r, m):
    """First time after ``after_s`` that the airspeed is within 1 m/s of ``value``, minus
    ``after_s`` (s; inf if never)."""
    w = r.window(m.after_s, m.before_s)
    hit = np.flatnonzero(w & (np.abs(r.airspeed_mps - m.value) <= 1.0))
    return (float(r.t_s[hit[0]] - m.after_s) if len(hit) else math.inf), "s"


def airspeed_error_max(r, m):
    w = r.window(m.after_s, m.before_s)
    e = np.abs(r.airspeed_mps - r.reference_airspeed_mps)[w]
    return (float(np.max(e)) if len(e) else math.nan), "m/s"


def track_error_final(r, m):
    """Largest |ground track - reference heading| over the window, deg."""
    w = r.window(m.after_s, m.before_s)
    track = np.arctan2(r.velocity_ned_mps[w, 1], r.velocity_ned_mps[w, 0])
    d = np.angle(np.exp(1j * (track - r.reference_heading_rad[w])))
    return (math.degrees(float(np.max(np.abs(d)))) if len(d) else math.nan), "deg"


def landing_horizontal_error(r, m):
    i = r.touchdown_index
    return (math.inf if i is None else float(_horizontal_error(r)[i])), "m"


def touchdown_vertical_speed(r, m):
    """Downward speed at the first update with a foot on the ground after the landing start
    (for an engine-out: the impact speed), m/s."""
    i = r.touchdown_index
    return (math.inf if i is None else float(r.velocity_ned_mps[i, 2])), "m/s"


def impact_speed(r, m):
    i = r.touchdown_index
    return (math.inf if i is None else float(np.linalg.norm(r.velocity_ned_mps[i]))), "m/s"


def diverged(r, m):
    """1 if the simulation stopped on a non-finite state, else 0."""
    return (1.0 if r.diverged else 0.0), "1"


METRICS: dict[str, Callable] = {f.__name__: f for f in (
    horizontal_error_rms, horizontal_error_max, altitude_error_rms, altitude_excursion,
    tilt_error, max_tilt, max_tilt_before_touchdown, saturation_fraction, time_to_airspeed,
    airspeed_error_max, track_error_final,
    landing_horizontal_error, touchdown_vertical_speed, impact_speed, diverged)}


def evaluate(record: RunRecord, specs) -> dict[str, MetricResult]:
    out = {}
    for m in specs:
        value, unit = METRICS[m.kind](record, m)
        ok = math.isfinite(value) and (value <= m.threshold if m.pass_if == "<="
                                       else value >= m.threshold)
        out[m.name] = MetricResult(value, m.threshold, unit, bool(ok))
    return out
