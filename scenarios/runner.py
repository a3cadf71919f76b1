"""Run a scenario: plant + designed controller + set-points + faults -> metrics and a verdict.

``run_scenario(scenario, database=None, seed=None, ...)``: builds the Simulator (the
scenario's wind, dt; the Simulator sub-steps ground contact, so any dt is stable on the feet),
designs the controller from the nominal plant's trim + linearisation, starts from the
scenario's initial condition (a trimmed hover / level flight of the plant as flown, i.e. with
any mass / force scaling of ``plant_options``, with a bumpless controller start, or standing
on the tail), then per controller update: the estimate (the true state; during a
``gps`` dropout the position is dead-reckoned from the velocity), the set-point, the
controller's commands, the faults (an engine out idles its throttle; a stuck or floating
surface is frozen in the servo model), and after the landing start a touchdown idles the
engines. A diverged plant ends the run (recorded, never raised). Returns a ``ScenarioResult``.
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.flight import CruiseController, FlightReference, TransitionController
from controllers.hover import HoverController, HoverReference
from controllers.mixer import actuator_limits
from scenarios.metrics import MetricResult, RunRecord, evaluate
from scenarios.spec import Scenario, load_scenario
from twing_sim.plant.actuators import FAULT_FLOATING, FAULT_STUCK
from twing_sim.plant.quaternion import quat_to_matrix
from twing_sim.plant.wind import Gust, WindParams
from twing_sim.sim.simulator import Commands, SimulationDiverged, Simulator, State
from twing_sim.sim.trim import PlantModel, trim_hover, trim_level

__all__ = ["ScenarioResult", "run_scenario"]


@dataclass(frozen=True, eq=False)
class ScenarioResult:
    scenario: Scenario
    passed: bool
    metrics: dict[str, MetricResult]
    seconds: float  # wall-clock time of the flight (the loop)
    sim_seconds: float
    setup_seconds: float  # loading the database, trim and the controller design
    record: RunRecord
    simulator: Simulator
    cpu_seconds: float = math.nan  # process CPU time of the flight loop (all threads)

    @property
    def realtime_factor(self) -> float:
        return self.sim_seconds / self.seconds if self.seconds > 0 else math.inf

    def to_json(self) -> dict:
        return {"scenario": self.scenario.name, "passed": self.passed,
                "metrics": {k: m.to_json() for k, m in self.metrics.items()},
                "seconds": self.seconds, "sim_seconds": self.sim_seconds,
                "realtime_factor": self.realtime_factor, "setup_seconds": self.setup_seconds,
                "diverged": self.record.diverged}


def _wind_params(sc: Scenario) -> WindParams:
    gusts = [Gust(g.start_s, g.duration_s, g.peak_ned_mps) for g in sc.wind.gusts]
    return WindParams.from_config(steady_ned_mps=sc.wind.steady_ned_mps, gusts=gusts,
                                  turbulence=sc.wind.turbulence)


def _reference_at(sc: Scenario, t: float):
    """(position or None, velocity feed-forward, heading, airspeed) at t: linear between the
    set-points, held after the last."""
    refs = sc.reference
    j = bisect.bisect_right(sc.reference_times_s, t) - 1
    a = refs[max(j, 0)]
    b = refs[min(j + 1, len(refs) - 1)]
    if j < 0 or b is a or b.t_s <= a.t_s:
        w, span = 0.0, math.inf
    else:
        span = b.t_s - a.t_s
        w = (t - a.t_s) / span
    heading = a.heading_rad + w * (b.heading_rad - a.heading_rad)
    speed = a.airspeed_mps + w * (b.airspeed_mps - a.airspeed_mps)
    if a.position_ned_m is None:
        return None, np.zeros(3), heading, speed
    pa = np.array(a.position_ned_m)
    pb = pa if b.position_ned_m is None else np.array(b.position_ned_m)
    vel = (pb - pa) / span if math.isfinite(span) else np.zeros(3)
    return pa + w * (pb - pa), vel, heading, speed


def _controller(sc: Scenario, model: PlantModel, vehicle, dt_c: float):
    if sc.controller == "hover":
        return HoverController.design(model, vehicle, dt_c)
    if sc.controller == "cruise":
        return CruiseController.design(model, vehicle, dt_c)
    return TransitionController.design(model, vehicle, dt_c)


def _initial(sc: Scenario, sim: Simulator, model: PlantModel):
    """(initial State, trim inputs or None, trim tilt)."""
    ini = sc.initial
    wind = np.array(sc.wind.steady_ned_mps)
    hover_trim = trim_hover(model, wind, psi_rad=ini.heading_rad,
                            altitude_m=-ini.position_ned_m[2])
    if ini.kind == "ground":
        return sim.reset(), None, hover_trim.tilt_into_wind_rad
    start_wind = wind if ini.trim_in_wind else np.zeros(3)
    if ini.kind == "hover-trim":
        trim = hover_trim if ini.trim_in_wind else trim_hover(
            model, start_wind, psi_rad=ini.heading_rad, altitude_m=-ini.position_ned_m[2])
    else:
        trim = trim_level(model, ini.airspeed_mps, psi_rad=ini.heading_rad,
                          wind_ned_mps=start_wind, altitude_m=-ini.position_ned_m[2])
    n = model.n_prop
    x = trim.state
    state = State(0.0, np.array(ini.position_ned_m), x[3:6], x[6:10], np.zeros(3),
                  np.zeros(n), trim.inputs[n:])
    return sim.reset(state, throttle=trim.inputs[:n]), trim.inputs, hover_trim.tilt_into_wind_rad


def _reference_object(sc: Scenario, t: float, state: State) -> Any:  # the controller's type
    pos, vel, heading, speed = _reference_at(sc, t)
    if sc.controller == "hover":
        return HoverReference(pos if pos is not None else state.position_ned_m, heading, vel)
    down = float(pos[2]) if pos is not None else float(sc.initial.position_ned_m[2])
    return FlightReference(speed, heading, down, None if speed > 0.0 else pos)


def run_scenario(scenario: Scenario | str | Path, *, database=None, seed: int | None = None,
                 progress=None, live=None, live_every_s: float = 10.0,
                 plant_options: dict | None = None, model: str = "default") -> ScenarioResult:
    """Fly a scenario with its designed controller and judge it.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A loaded scenario, a shipped scenario's name (``twing-sim scenarios``) or a file.
    database : str, Path or None
        An aero database file; None: the cached database of the scenario's grid.
    seed : int or None
        Overrides the scenario's seed.
    progress : callable or None
        ``progress(i, n)`` after each controller update.
    live : callable or None
        ``live(sim)`` every ``live_every_s`` of simulated time and at the end (e.g. a rerun
        ``LiveRecorder.record``).
    live_every_s : float
        Simulated seconds between ``live`` calls.
    plant_options : dict or None
        Extra ``Simulator`` keywords (``mass_scale``, ``aero_scale``, ``cg_offset_m``, ...)
        for robustness sweeps.
    model : str
        The solver's model form of the cached database (``aero.cases.MODELS``); only used
        without ``database``.

    Returns
    -------
    ScenarioResult
        ``passed``, the metrics against their limits, the simulator (with its log),
        ``realtime_factor``.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    t_start = time.perf_counter()
    if database is None:
        from twing_sim.database import cache as aero_cache

        database = aero_cache.load_or_build(sc.vehicle, grid=sc.database_grid, model=model)
    sim = Simulator.from_vehicle(sc.vehicle, dt=sc.dt_s, seed=sc.seed if seed is None else seed,
                                 database=database, wind=_wind_params(sc),
                                 **(plant_options or {}))
    design = PlantModel.from_simulator(sim)  # what the controller is designed on
    truth = PlantModel.from_simulator(sim, nominal=False)  # what flies (robustness runs)
    k = sc.steps_per_update
    dt_c = k * sc.dt_s
    controller = _controller(sc, design, sim.vehicle, dt_c)
    state, trim_inputs, trim_tilt = _initial(sc, sim, truth)
    if trim_inputs is not None:
        controller.match(state, _reference_object(sc, 0.0, state), trim_inputs)
    n_updates = int(math.ceil(sc.duration_s / dt_c - 1e-9))
    setup_seconds = time.perf_counter() - t_start
    t_loop, cpu_loop = time.perf_counter(), time.process_time()
    rows, refs, inputs, ref_speed, ref_heading = [], [], [], [], []
    diverged, touchdown = None, None
    feet = sim.ground.foot_position_body_m
    ground_z = sim.ground.ground_z_ned_m
    est_pos = np.array(state.position_ned_m)
    dropouts = [f for f in sc.faults if f.kind == "sensor-dropout"]
    landing_start = math.inf if sc.landing_start_s is None else sc.landing_start_s
    lo, hi = actuator_limits(design)
    live_every = max(1, round(live_every_s / dt_c))
    idle = Commands()
    for i in range(n_updates):
        t = i * dt_c
        x = sim.state_array[0].copy()
        rows.append(x)
        if dropouts:
            est_pos = _estimate_position(dropouts, t, dt_c, state, est_pos)
            estimate = State(t, est_pos, state.velocity_ned_mps, state.quat_body_to_ned_wxyz,
                             state.omega_body_radps, state.rpm, state.surface_deflection_rad)
        else:
            estimate = state
        ref = _reference_object(sc, t, state)
        cmd = controller.update(t, estimate, ref)
        refs.append(_ref_position(ref))
        ref_speed.append(getattr(ref, "airspeed_mps", 0.0))
        ref_heading.append(ref.heading_rad)
        if sc.faults:
            cmd = _apply_faults(sc, sim, t, cmd)
            _notify(sc, sim, controller, t)
        if touchdown is None and landing_start <= t \
                and _lowest_foot_heights(x[None], feet, ground_z)[0] <= 0.01:
            touchdown = i
        if touchdown is not None:
            cmd = idle
        inputs.append(_per_actuator(cmd, design.n_prop, design.n_surf))
        try:
            sim.step_arrays(cmd.throttle, cmd.surfaces_rad, k)
            state = sim.state()
        except SimulationDiverged as exc:
            diverged = str(exc)
            break
        if progress is not None:
            progress(i + 1, n_updates)
        if live is not None and (i + 1) % live_every == 0:
            live(sim)
    if live is not None:
        live(sim)
    seconds = time.perf_counter() - t_loop
    cpu_seconds = time.process_time() - cpu_loop
    record = _record(sim, sc, rows, refs, (ref_speed, ref_heading), inputs, lo, hi, trim_tilt,
                     diverged, touchdown, k, design)
    metrics = evaluate(record, sc.metrics)
    return ScenarioResult(sc, all(m.passed for m in metrics.values()), metrics, seconds,
                          len(rows) * dt_c, setup_seconds, record, sim, cpu_seconds)


def _estimate_position(dropouts, t: float, dt_c: float, state: State,
                       previous: np.ndarray) -> np.ndarray:
    for f in dropouts:
        if f.start_s <= t < f.end_s:
            return previous + np.asarray(state.velocity_ned_mps) * dt_c
    return np.array(state.position_ned_m, dtype=float)


def _apply_faults(sc: Scenario, sim: Simulator, t: float, cmd: Commands) -> Commands:
    throttle = None
    for f in sc.faults:
        active = f.start_s <= t < f.end_s
        if f.kind == "engine-out" and active:
            if throttle is None:
                throttle = np.array(np.broadcast_to(cmd.throttle, (sim.n_prop,)))
            throttle[sim.vehicle.propeller_names.index(f.target)] = 0.0
        elif f.kind in ("actuator-stuck", "actuator-floating"):
            j = sim.vehicle.surface_names.index(f.target)
            code = FAULT_STUCK if f.kind == "actuator-stuck" else FAULT_FLOATING
            sim.actuator_fault[:, j] = code if active else 0
    return cmd if throttle is None else Commands(throttle=throttle, surfaces_rad=cmd.surfaces_rad)


#: Delay of an engine's failure flag (ESC telemetry at 50 Hz) to the controller, s.
ENGINE_FAILURE_REPORT_DELAY_S = 0.02


def _notify(sc: Scenario, sim: Simulator, controller, t: float) -> None:
    for f in sc.faults:
        if f.kind == "engine-out" and f.start_s + ENGINE_FAILURE_REPORT_DELAY_S <= t < f.end_s \
                and hasattr(controller, "notify_engine_failure"):
            controller.notify_engine_failure(sim.vehicle.propeller_names.index(f.target))


def _per_actuator(cmd: Commands, n_prop: int, n_surf: int) -> np.ndarray:
    """(n_prop + n_surf,) the commands per actuator (a broadcast only where one is needed)."""
    t, s = cmd.throttle, cmd.surfaces_rad
    return np.concatenate([t if t.shape == (n_prop,) else np.broadcast_to(t, (n_prop,)),
                           s if s.shape == (n_surf,) else np.broadcast_to(s, (n_surf,))])


def _ref_position(ref) -> np.ndarray:
    if isinstance(ref, HoverReference):
        return np.asarray(ref.position_ned_m, dtype=float)
    pos = ref.position_ned_m
    return np.array([np.nan, np.nan, ref.down_m]) if pos is None else np.asarray(pos, float)


def _lowest_foot_heights(x: np.ndarray, feet: np.ndarray, ground_z: float) -> np.ndarray:
    """Height (m) of the lowest foot above the ground for states x (k, 13)."""
    r = quat_to_matrix(x[:, 6:10])
    return ground_z - np.max(x[:, 2:3] + np.einsum("fj,nj->nf", feet, r[:, 2, :]), axis=1)


def _record(sim, sc, rows, refs, ref_speed_heading, inputs, lo, hi, trim_tilt, diverged,
            touchdown, k, model) -> RunRecord:
    x = np.array(rows).reshape(-1, 13)
    n = len(x)
    log = sim.log()
    wind = log["wind_ned_mps"]
    idx = np.clip(np.arange(n) * k, 0, max(len(wind) - 1, 0))
    w = wind[idx] if len(wind) else np.zeros((n, 3))
    u = np.array(inputs).reshape(-1, model.n_prop + model.n_surf)[:n]
    heights = _lowest_foot_heights(x, sim.ground.foot_position_body_m,
                                   sim.ground.ground_z_ned_m) if n else np.zeros(0)
    return RunRecord(t_s=np.arange(n) * k * sc.dt_s, position_ned_m=x[:, 0:3],
                     velocity_ned_mps=x[:, 3:6], quat_body_to_ned_wxyz=x[:, 6:10],
                     omega_body_radps=x[:, 10:13],
                     airspeed_mps=np.linalg.norm(x[:, 3:6] - w, axis=1),
                     reference_position_ned_m=np.array(refs).reshape(-1, 3)[:n],
                     reference_airspeed_mps=np.array(ref_speed_heading[0])[:n],
                     reference_heading_rad=np.array(ref_speed_heading[1])[:n],
                     inputs=u, at_limit=(u <= lo + 1e-6) | (u >= hi - 1e-6),
                     input_labels=model.input_labels, ground_height_m=heights,
                     trim_tilt_rad=float(trim_tilt), diverged=diverged,
                     touchdown_index=touchdown)
