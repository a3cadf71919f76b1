"""Transition and wing-borne cruise: airspeed, altitude and heading hold on one scheduled LQR.

The flight schedule (``design_flight_schedule``) covers the corridor of level-flight trims from
hover (V = 0, body X up) to cruise; the reference at airspeed V and heading psi is that trim
rotated by psi (attitude yaw(psi) (x) q_trim(V), velocity V along psi, trim controls), K and
the trim interpolated on V. The along-track position is not held: the reference point slides
along the track with the vehicle, the cross-track distance and the altitude are held (with
integrators). ``CruiseController`` is this law; ``TransitionController`` adds hover at the ends:
the hover controller while the reference airspeed is 0 and the vehicle is slow, with a
bumpless hand-over both ways (the next law's integrators matched to the present output).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from aero.kernel_cache import JIT
from controllers.design import Schedule, design_flight_schedule, design_hover_schedule
from controllers.hover import HoverController, HoverReference, state_vector
from controllers.lqr import ScheduledLqr
from controllers.mixer import Mixer
from twing_sim.sim.simulator import Commands, State, compiled_entry
from twing_sim.sim.trim import PlantModel

__all__ = ["CruiseController", "FlightReference", "TrackTarget", "TransitionController"]


@dataclass(frozen=True)
class FlightReference:
    """Airspeed (m/s, 0 = hover), heading (rad from north) and the NED down position to hold
    (m, negative above the origin); ``position_ned_m`` is the hover point at the ends."""

    airspeed_mps: float
    heading_rad: float
    down_m: float
    position_ned_m: np.ndarray | None = None


class TrackTarget(NamedTuple):
    """What ``_reference_kernel`` steers to: heading (rad from north), airspeed (m/s) and
    NED down position (m)."""

    heading_rad: float
    airspeed_mps: float
    down_m: float


@nb.njit(**JIT)
def _reference_kernel(quats, blend, target, x, track_point, out):
    """The reference state (module docstring) into ``out`` (13,): the trim attitude nlerp'ed
    between the schedule points of ``blend`` (a ``Blend``), turned by the heading psi;
    velocity ``speed`` along psi; position: ``track_point`` slid along the track to the
    vehicle at ``x`` (updated in place), at ``down``; zero rates (``target``: a
    ``TrackTarget``)."""
    i, j, w = blend.lower, blend.upper, blend.weight
    psi, speed, down = target.heading_rad, target.airspeed_mps, target.down_m
    sign = 1.0 if quats[i] @ quats[j] >= 0.0 else -1.0
    q = (1.0 - w) * quats[i] + w * sign * quats[j]
    q /= np.sqrt(q @ q)
    c, s = math.cos(0.5 * psi), math.sin(0.5 * psi)  # yaw(psi) (x) q
    out[6] = c * q[0] - s * q[3]
    out[7] = c * q[1] - s * q[2]
    out[8] = c * q[2] + s * q[1]
    out[9] = c * q[3] + s * q[0]
    hn, he = math.cos(psi), math.sin(psi)
    along = (x[0] - track_point[0]) * hn + (x[1] - track_point[1]) * he
    track_point[0] += along * hn
    track_point[1] += along * he
    track_point[2] = down
    out[0], out[1], out[2] = track_point[0], track_point[1], track_point[2]
    out[3], out[4], out[5] = speed * hn, speed * he, 0.0
    out[10] = out[11] = out[12] = 0.0


class CruiseController:
    """``update(t, estimate, reference: FlightReference) -> Commands``."""

    def __init__(self, schedule: Schedule, mixer: Mixer, n_prop: int, dt_s: float) -> None:
        if schedule.mode != "flight":
            raise ValueError(f"CruiseController needs a flight schedule, got {schedule.mode!r}")
        self.law = ScheduledLqr(schedule, mixer, dt_s)
        self.n_prop, self.dt_s = n_prop, float(dt_s)
        self._quats = np.stack([p.trim.state[6:10] for p in schedule.points])
        self._kernel = None  # _reference_kernel's compiled entry, from the first call on
        self.reset()

    @classmethod
    def design(cls, model: PlantModel, vehicle, dt_s: float, **options) -> CruiseController:
        return cls(design_flight_schedule(model, vehicle, **options), Mixer.from_model(model),
                   model.n_prop, dt_s)

    def reset(self) -> None:
        self.law.reset()
        self.track_point: np.ndarray | None = None

    def reference_state(self, x: np.ndarray, ref: FlightReference) -> np.ndarray:
        if self.track_point is None:
            self.track_point = np.array(x[0:3], dtype=np.float64)
        out = np.empty(13)
        args = (self._quats, self.law.schedule.weights(ref.airspeed_mps),
                TrackTarget(float(ref.heading_rad), float(ref.airspeed_mps), float(ref.down_m)),
                np.ascontiguousarray(x, dtype=np.float64), self.track_point, out)
        if self._kernel is None:  # skip numba's per-call dispatch from the second call on
            self._kernel = compiled_entry(_reference_kernel, args)
        self._kernel(*args)
        return out

    def match(self, estimate: State, ref: FlightReference, inputs_now) -> None:
        x = state_vector(estimate)
        self.law.match(x, self.reference_state(x, ref), ref.heading_rad, ref.airspeed_mps,
                       self.law.mixer.to_virtual(inputs_now))

    def update(self, t_s: float, estimate: State, ref: FlightReference) -> Commands:
        x = state_vector(estimate)
        u = self.law.update(x, self.reference_state(x, ref), ref.heading_rad,
                                 ref.airspeed_mps)
        return Commands(throttle=u[:self.n_prop], surfaces_rad=u[self.n_prop:])


class TransitionController:
    """Hover <-> wing-borne flight: ``HoverController`` while the reference airspeed is 0 and
    the ground speed below ``hover_speed_mps``, ``CruiseController`` otherwise."""

    def __init__(self, hover: HoverController, cruise: CruiseController,
                 hover_speed_mps: float = 1.0) -> None:
        self.hover, self.cruise, self.hover_speed_mps = hover, cruise, float(hover_speed_mps)
        self.reset()

    @classmethod
    def design(cls, model: PlantModel, vehicle, dt_s: float) -> TransitionController:
        mixer = Mixer.from_model(model)
        return cls(HoverController(design_hover_schedule(model, vehicle), mixer, model.n_prop,
                                   dt_s),
                   CruiseController(design_flight_schedule(model, vehicle), mixer,
                                    model.n_prop, dt_s))

    def reset(self) -> None:
        self.hover.reset()
        self.cruise.reset()
        self.mode = "hover"
        self.last_inputs: np.ndarray | None = None
        self.hover_point: np.ndarray | None = None

    def notify_engine_failure(self, index: int) -> None:
        self.hover.notify_engine_failure(index)

    def match(self, estimate: State, ref: FlightReference, inputs_now) -> None:
        """Bumpless start in the mode the reference asks for."""
        self.last_inputs = np.asarray(inputs_now, dtype=float)
        if ref.airspeed_mps <= 0.0:
            self.mode = "hover"
            self.hover.match(estimate, self._hover_reference(estimate, ref), inputs_now)
        else:
            self.mode = "flight"
            self.cruise.match(estimate, ref, inputs_now)

    def _hover_reference(self, estimate: State, ref: FlightReference) -> HoverReference:
        if ref.position_ned_m is not None:
            pos = ref.position_ned_m
        else:  # hold where hover began
            if self.hover_point is None:
                self.hover_point = np.array(estimate.position_ned_m, dtype=float)
            pos = self.hover_point
        return HoverReference(np.array([pos[0], pos[1], ref.down_m]), ref.heading_rad)

    def update(self, t_s: float, estimate: State, ref: FlightReference) -> Commands:
        speed = float(np.hypot(*estimate.velocity_ned_mps[:2]))
        want = "hover" if ref.airspeed_mps <= 0.0 and speed < self.hover_speed_mps else "flight"
        if want != self.mode and self.last_inputs is not None:
            if want == "hover":
                self.hover_point = None
                self.hover.match(estimate, self._hover_reference(estimate, ref),
                                 self.last_inputs)
            else:
                self.cruise.reset()
                self.cruise.match(estimate, ref, self.last_inputs)
        self.mode = want
        if want == "hover":
            cmd = self.hover.update(t_s, estimate, self._hover_reference(estimate, ref))
        else:
            cmd = self.cruise.update(t_s, estimate, ref)
        self.last_inputs = np.concatenate([cmd.throttle, cmd.surfaces_rad])
        return cmd
