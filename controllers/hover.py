"""Hover controller: attitude, altitude and position hold that tilts into the wind.

One scheduled LQR (``controllers.lqr``) over the full 12-state error from the hover
reference (standing on the tail, belly toward ``heading_rad``, at ``position_ned_m``), with
integrators on the three position errors: in a steady wind the integrators find the tilt into
the wind and the trim controls, the gains are scheduled on the crosswind that the current tilt
implies (the hover trims' tilt-vs-wind curve). Pitch (body Y) by the symmetric elevons, the
rotation about the thrust axis by the differential elevons, the remaining axis (body Z) by the
rudders and the differential throttle, height by the mean throttle — all through the mixer.

Engine out: after ``notify_engine_failure`` (the engine's failure flag, as an ESC reports
it) both engines idle and the surfaces keep the vehicle upright for the descent (the
demonstrator cannot hover on one engine: ``hover-engine-out`` documents the outcome).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from controllers.design import Schedule, design_hover_schedule
from controllers.lqr import ScheduledLqr
from controllers.mixer import Mixer
from twing_sim.sim.simulator import Commands, State
from twing_sim.sim.trim import PlantModel, hover_reference_quat

__all__ = ["HoverController", "HoverReference"]


@dataclass(frozen=True)
class HoverReference:
    """Where to hover: NED position (m), the belly's heading (rad from north) and an optional
    NED velocity feed-forward (m/s) for a moving set-point."""

    position_ned_m: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -10.0]))
    heading_rad: float = 0.0
    velocity_ned_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))


class HoverController:
    """``update(t, estimate, reference) -> Commands`` at ``dt_s``; see the module docstring."""

    def __init__(self, schedule: Schedule, mixer: Mixer, n_prop: int, dt_s: float,
                 wind_filter_s: float = 1.0) -> None:
        if schedule.mode != "hover":
            raise ValueError(f"HoverController needs a hover schedule, got {schedule.mode!r}")
        self.law = ScheduledLqr(schedule, mixer, dt_s)
        self.n_prop, self.dt_s = n_prop, float(dt_s)
        tilts = np.array([p.trim.tilt_into_wind_rad for p in schedule.points])
        self._tilt_table = (tuple(np.maximum.accumulate(tilts).tolist()),
                            tuple(schedule.values.tolist()))
        self._wind_alpha = 1.0 - math.exp(-self.dt_s / wind_filter_s)
        self._heading = (math.nan, np.zeros(4))
        self.reset()

    @classmethod
    def design(cls, model: PlantModel, vehicle, dt_s: float, **options) -> HoverController:
        """Design from the plant's trim + linearisation (``design_hover_schedule``)."""
        return cls(design_hover_schedule(model, vehicle, **options), Mixer.from_model(model),
                   model.n_prop, dt_s)

    def reset(self) -> None:
        self.law.reset()
        self.wind_estimate_mps = 0.0
        self.failed_engine: int | None = None

    def notify_engine_failure(self, index: int) -> None:
        """The failure flag of engine ``index`` (an ESC's telemetry): from the next update on
        the engine-out policy of the module docstring applies."""
        self.failed_engine = int(index)

    def reference_state(self, reference: HoverReference) -> np.ndarray:
        if reference.heading_rad != self._heading[0]:
            self._heading = (reference.heading_rad, hover_reference_quat(reference.heading_rad))
        x_ref = np.empty(13)
        x_ref[0:3] = reference.position_ned_m
        x_ref[3:6] = reference.velocity_ned_mps
        x_ref[6:10] = self._heading[1]
        x_ref[10:13] = 0.0
        return x_ref

    def match(self, estimate: State, reference: HoverReference, inputs_now) -> None:
        """Bumpless start from the per-actuator ``inputs_now`` (e.g. the trim controls)."""
        x = state_vector(estimate)
        self.wind_estimate_mps = _interp(
            self.tilt_from_vertical(estimate.quat_body_to_ned_wxyz), *self._tilt_table)
        self.law.match(x, self.reference_state(reference), reference.heading_rad,
                       self.wind_estimate_mps, self.law.mixer.to_virtual(inputs_now))

    def tilt_from_vertical(self, quat_wxyz: np.ndarray) -> float:
        w, x, y, z = quat_wxyz
        up = -(2.0 * (x * z - w * y))  # -(R[2, 0]): the up component of body X
        return math.acos(max(-1.0, min(1.0, up)))

    def update(self, t_s: float, estimate: State, reference: HoverReference) -> Commands:
        x, x_ref = state_vector(estimate), self.reference_state(reference)
        tilt = self.tilt_from_vertical(estimate.quat_body_to_ned_wxyz)
        wind = _interp(tilt, *self._tilt_table)
        self.wind_estimate_mps += self._wind_alpha * (wind - self.wind_estimate_mps)
        u = self.law.update(x, x_ref, reference.heading_rad, self.wind_estimate_mps)
        if self.failed_engine is not None:
            # engine-out policy: one engine cannot carry the weight and its asymmetric thrust
            # overwhelms the rudders, so both engines idle and the surfaces hold the attitude
            u[:self.n_prop] = 0.0
        return Commands(throttle=u[:self.n_prop], surfaces_rad=u[self.n_prop:])


def _interp(x: float, xs: tuple[float, ...], ys: tuple[float, ...]) -> float:
    """``numpy.interp`` (clamped ends) for a short table, without numpy's call overhead."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    j = bisect.bisect_right(xs, x) - 1
    span = xs[j + 1] - xs[j]
    return ys[j] if span <= 0.0 else ys[j] + (x - xs[j]) / span * (ys[j + 1] - ys[j])


def state_vector(estimate: State) -> np.ndarray:
    """(13,) [position, velocity, quaternion, rates] of a single-vehicle State."""
    x = np.empty(13)
    x[0:3] = estimate.position_ned_m
    x[3:6] = estimate.velocity_ned_mps
    x[6:10] = estimate.quat_body_to_ned_wxyz
    x[10:13] = estimate.omega_body_radps
    return x
