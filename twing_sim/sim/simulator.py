"""The plant simulator: vehicle(s) stepped at a fixed dt by one compiled kernel, batched.

``Simulator.from_vehicle("twing", batch=None, dt=0.004, seed=None, database=None)`` builds
the plant of one vehicle (``batch=None``: arrays without a batch axis) or of ``batch``
vehicles (every array gains a leading axis N); ``reset()`` puts them standing on their tails
at rest, ``step(commands)`` / ``run(n, commands)`` advance them and return the ``State``.

Per step of ``dt`` s, with the commands held constant (zero-order hold), for every vehicle:

1. wind (steady + 1 - cos gusts + Dryden turbulence, :mod:`twing_sim.plant.wind`) evaluated at the
   step's start (t, position, velocity) and held over the step; the turbulence advances one
   row of its pre-drawn normals (stream ``"wind.turbulence"``, one per vehicle);
2. servos (``actuators.actuator_step``) and engine throttle lag (``engine.throttle_lag_step``)
   advance to the end of the step; their new values are held over the step;
3. RK4 (``rigid_body``), four stage evaluations each of: aero loads from the database lookup
   at the stage's air-relative velocity R^T (v_ned - wind) in body axes, the stage's body rates,
   the mean and differential (starboard - port) effective throttle, the deflections and the
   ISA density ratio at the stage's altitude; ground contact of the feet; rotor angular
   momentum (gyroscopic term) from the looked-up rpm; gravity (in the rigid-body derivative).
   The quaternion is renormalised after the step.

All of it, for all vehicles and many steps, is one ``numba.njit`` function
(:mod:`twing_sim.sim.kernel`) that loops over the vehicles inside; N = 1 takes the same
path, so a batch seeded [s0 .. sN-1] equals N single runs seeded s0 .. sN-1 bit for bit.
``State.rpm`` is the rpm of the last stage lookup (end of the step); the rotor spin-up
reaction moment is not applied yet.

Ground contact and step size: the regularised-friction ground model is stable with RK4 only
up to ``GroundParams.rk4_stable_step_s`` (1.35 ms for the demonstrator at the default slip
speed 0.02 m/s; its feet chatter at 4 ms). A vehicle whose feet are in, or could reach, the
ground within a step is therefore integrated in ``ground_substeps`` RK4 sub-steps of at most
``SUBSTEP_MARGIN`` x that (4 of 1 ms at the default dt = 4 ms; 1 at dt <= 1 ms, where the
arithmetic is unchanged), with the wind, servos and throttle held over the step; in the
air one RK4 step of dt. The out-of-table count of a step then goes up to 4 per sub-step.

Failure: a non-finite state (or a quaternion norm of 0 or overflowing) at any RK4 stage stops
``step``/``run`` with :class:`SimulationDiverged`, naming the step (counted from the last
reset, 1 = the first), the vehicle and the quantity; the state stays at the last finite step.

Sensors (``sensors=True`` or a ``SensorParams``): after every step the vehicle's sensors
(:mod:`twing_sim.plant.sensors`; streams ``"sensors.<name>"`` of each vehicle's seed, so a batch
equals single runs bit for bit) sample the state at the step's end; ``sensors()`` returns the
held readings. The accelerometer's CG acceleration is the step's mean, (v_end - v_start) / dt:
exactly the RK4-weighted average of (aero + ground + gravity) / m over the step (what a
delta-velocity IMU integrates), so at rest it reads R^T (0 - g) = (+9.81, 0, 0) body on the tail;
the angular acceleration is (omega_end - omega_start) / dt likewise. The reset reading takes the
initial state as unaccelerated. Baro and GPS altitude use ``origin_altitude_m`` as the home
altitude (the plant's ISA density does too), GPS latitude/longitude the sensors' default home.

Log: an in-memory flight log (``record=True``, the default, :mod:`twing_sim.sim.log`):
``log()`` returns a dict of numpy arrays, one row per step (leading axes (steps, N), or
(steps,) without a batch); ``save_log(path)`` writes it as Parquet.

Cost per call: the kernel's arguments are built once (again after ``reset`` or
``set_wind_params``) and passed to its compiled entry; ``step(commands)`` converts a
``Commands`` only when a different object comes (the same one is reused as is) and returns
a ``State`` of fresh copies.
"""

from __future__ import annotations

import itertools
import math
import weakref
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numba as nb
import numpy as np

from twing_sim.database.lookup import PARALLEL_MIN_BATCH, AeroTables
from twing_sim.plant.actuators import ActuatorParams
from twing_sim.plant.engine import EngineParams
from twing_sim.plant.ground import GroundParams
from twing_sim.plant.random_streams import vehicle_seed_sequences
from twing_sim.plant.rigid_body import I_QUAT, STATE_SIZE, RigidBodyParams, normalize_quaternions
from twing_sim.plant.sensors import SensorParams, SensorReadings, Sensors
from twing_sim.plant.wind import Wind, WindParams
from twing_sim.sim.cold_start import compile_ahead, compile_notice, compile_pending, spawn_helper
from twing_sim.sim.kernel import (
    PLANT_PARAMS_FIELDS,
    QUANTITIES,
    PlantParams,
    VehicleArrays,
    _run_steps,
    compiled_entry,
    kernel_args_type,
    make_kernel_args,
    make_plant_params,
    rows_of,
    scratch_for,
    set_kernel_logs,
)
from twing_sim.sim.log import LogBlocks
from twing_sim.sim.state import Commands, SimulationDiverged, State

__all__ = ["Commands", "SimulationDiverged", "Simulator", "State", "compiled_entry"]

UPRIGHT_QUAT = np.array([math.cos(math.pi / 4.0), 0.0, math.sin(math.pi / 4.0), 0.0])
SUBSTEP_MARGIN = 0.75  # ground sub-steps of at most this fraction of the RK4 stability limit
_NO_COMMANDS = object()  # the command arrays hold no Commands' values (step_arrays wrote them)


class Simulator:
    """N vehicles (``batch``; None = one, without a batch axis) stepped at ``dt`` s.

    ``parallel`` (default: from ``PARALLEL_MIN_BATCH`` vehicles on) splits the batch into
    groups stepped on as many Python threads as numba has (``numba.get_num_threads()``; the
    compiled step releases the GIL), same results bit for bit and the same compiled step as
    a serial run. If a vehicle diverges in a parallel run, the other groups of vehicles may
    have gone further: the simulator must be reset.

    Variation (domain randomisation, per vehicle, :meth:`set_variation`): ``mass_scale``
    (mass and inertia together), ``aero_scale`` (the looked-up aero-propulsive loads),
    ``cg_offset_m`` (body FRD, m). The defaults leave the arithmetic bit for bit unchanged.
    Front ends that step every few microseconds use :meth:`step_arrays` / :attr:`state_array`.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (``twing_sim.vehicle.load_vehicle``); its propeller and surface names must
        be the database's.
    tables : AeroTables
        The aero database's lookup (``AeroTables.load(path)``).
    batch : int or None
        Number of vehicles; None: one, and no batch axis on ``State`` / ``Commands``.
    dt : float
        Step, s (default 0.004: 250 Hz).
    seed : int, SeedSequence, sequence of them, or None
        Random streams (turbulence, sensors); one per vehicle for a batch (docs/conventions).
    wind : WindParams or None
        Steady wind, gusts, turbulence (``twing_sim.plant.wind``); None: still air.
    record : bool
        Keep a flight log (:meth:`log`, :meth:`save_log`).
    origin_altitude_m : float
        Geopotential altitude of the NED origin, m (ISA density there).
    ground_slip_speed_mps : float
        Friction regularisation speed of the ground contact, m/s.
    throttle_time_constant_s : float or None
        Engine lag, s; None: the vehicle file's.
    parallel : bool or None
        Split the batch over threads (numba's thread count); None: from
        ``PARALLEL_MIN_BATCH`` vehicles on.
    mass_scale, aero_scale : float or (N,) array
        Per-vehicle variation (see above); 1: nominal.
    cg_offset_m : (3,) or (N, 3) array
        CG offset, body FRD, m.
    sensors : bool or SensorParams
        Simulate the IMU, barometer, magnetometer, GPS and airspeed sensors (True: the vehicle
        file's ``[sensors]``).
    compile_helper : bool
        Where numba's cache lacks the step kernel, compile it in a helper process from the
        construction on (``twing_sim.sim.cold_start``; the first step waits for it); False
        for a simulator that will not step (a trim model's).
    """

    def __init__(self, vehicle, tables: AeroTables, *, batch: int | None = None,
                 dt: float = 0.004, seed=None, wind: WindParams | None = None,
                 record: bool = True, origin_altitude_m: float = 0.0,
                 ground_slip_speed_mps: float = 0.02,
                 throttle_time_constant_s: float | None = None,
                 parallel: bool | None = None, mass_scale=1.0, aero_scale=1.0,
                 cg_offset_m=(0.0, 0.0, 0.0),
                 sensors: bool | SensorParams = False, compile_helper: bool = True) -> None:
        if batch is not None and (isinstance(batch, bool) or int(batch) != batch or batch < 1):
            raise ValueError(f"batch = {batch!r}: must be None or an int >= 1")
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt = {dt!r}: must be > 0 s")
        if tables.controls != vehicle.surface_names \
                or tables.propellers != vehicle.propeller_names:
            raise ValueError(f"aero database controls {tables.controls} / propellers "
                             f"{tables.propellers} do not match vehicle {vehicle.name!r} "
                             f"({vehicle.surface_names} / {vehicle.propeller_names})")
        self.vehicle, self.tables = vehicle, tables
        self.single = batch is None
        self.n = 1 if batch is None else int(batch)
        self.parallel = self.n >= PARALLEL_MIN_BATCH if parallel is None else bool(parallel)
        if compile_notice(_run_steps) and compile_helper:  # the helper imports meanwhile
            spawn_helper(_run_steps)
        self.dt, self.record = float(dt), bool(record)
        self.origin_altitude_m = float(origin_altitude_m)
        self.rigid_body = RigidBodyParams.from_vehicle(vehicle)
        self.engines = (EngineParams.from_vehicle(vehicle) if throttle_time_constant_s is None
                        else EngineParams.from_vehicle(vehicle, throttle_time_constant_s))
        self.actuators = ActuatorParams.from_vehicle(vehicle)
        self.ground = GroundParams.from_vehicle(vehicle, slip_speed_mps=ground_slip_speed_mps)
        rb = self.rigid_body
        h_max = SUBSTEP_MARGIN * self.ground.rk4_stable_step_s(
            rb.mass_kg, rb.inertia_kgm2, float(np.linalg.norm(rb.gravity_ned_mps2)))
        self.ground_substeps = max(1, math.ceil(self.dt / h_max - 1e-9))
        self.n_prop, self.n_surf = self.engines.n_engines, self.actuators.n_surfaces
        self.seeds = vehicle_seed_sequences(seed, self.n)
        wp = WindParams.from_config(batch=1) if wind is None else wind
        if wp.batch == 1 and self.n > 1:
            wp = WindParams.stack([wp] * self.n)
        if wp.batch != self.n:
            raise ValueError(f"wind: batch {wp.batch} for a simulator of {self.n} vehicles")
        rows = int(min(4096, max(256, 2 ** 18 // self.n)))
        self.wind = Wind(wp, self.dt, seed=self.seeds, ground_z_ned_m=self.ground.ground_z_ned_m,
                         rows=rows)
        self.actuator_fault = np.zeros((self.n, self.n_surf), dtype=np.int64)
        self.variation = np.zeros((self.n, 5))
        self.set_variation(mass_scale=mass_scale, aero_scale=aero_scale, cg_offset_m=cg_offset_m)
        self._cmd_t, self._cmd_s = np.zeros((self.n, self.n_prop)), np.zeros((self.n, self.n_surf))
        self._cmd_of: object = _NO_COMMANDS
        self._call: tuple | None = None
        self._pool: ThreadPoolExecutor | None = None  # the parallel run's other threads
        self._pool_threads = 0
        self._set_logs, self._held_logs = None, None  # the log block the held args point at
        self._no_log = LogBlocks(self.n, self.n_prop, self.n_surf).empty(0)
        self._log = LogBlocks(self.n, self.n_prop, self.n_surf, keep=self.record)
        self._sensors = self._make_sensors(sensors)
        self._first_reset = True
        self._helper, self._compile_helper = None, bool(compile_helper)
        self.reset()

    @classmethod
    def from_vehicle(cls, name_or_vehicle="twing", batch: int | None = None, dt: float = 0.004,
                     seed=None, database: str | Path | None = None, **options) -> Simulator:
        """A simulator of a shipped or file vehicle over its aero database.

        Parameters
        ----------
        name_or_vehicle : str, Path or Vehicle
            A shipped vehicle's name (``"twing"``), a vehicle file or a loaded ``Vehicle``.
        batch, dt, seed
            As for ``Simulator``.
        database : str, Path or None
            An aero database file; None: the cached medium-grid database of the vehicle
            (built first if missing, ~1 min on 2 cores).
        **options
            The other keywords of ``Simulator`` (wind, record, origin_altitude_m, ...).
        """
        from twing_sim.database import cache as aero_cache
        from twing_sim.vehicle.model import load_vehicle

        vehicle = name_or_vehicle if hasattr(name_or_vehicle, "contact_points") \
            else load_vehicle(name_or_vehicle)
        if database is None:
            database = aero_cache.load_or_build(vehicle, grid="medium")
        return cls(vehicle, AeroTables.load(database), batch=batch, dt=dt, seed=seed,
                   **options)

    # ----------------------------------------------------------------- state
    def standing_state(self) -> np.ndarray:
        """(13,) state standing on the tail at rest (body X up), feet at the static
        deflection m g / sum(k)."""
        g = self.ground
        feet_up = -g.foot_position_body_m[:, 0]  # upright: NED z of a foot = z_cg - x_body
        deflection = self.rigid_body.mass_kg * self.rigid_body.gravity_ned_mps2[2] \
            / float(np.sum(g.stiffness_Npm))
        x = np.zeros(STATE_SIZE)
        x[2] = g.ground_z_ned_m - float(np.max(feet_up)) + deflection
        x[I_QUAT:I_QUAT + 4] = UPRIGHT_QUAT
        return x

    def reset(self, initial_state: State | None = None, throttle=None) -> State:
        """Back to t = 0: ``initial_state`` (a State, broadcast over the batch) or standing on
        the tail at rest; the engines' effective throttle at ``throttle`` ((n_prop,) or
        (N, n_prop), default 0: idle; e.g. the trim throttle for a start in trimmed flight),
        the turbulence redrawn, logs cleared."""
        n = self.n
        self._x = np.empty((n, STATE_SIZE))
        self._defl = np.zeros((n, self.n_surf))
        self.t0 = 0.0
        if initial_state is None:
            self._x[:] = self.standing_state()
        else:
            s = initial_state
            self.t0 = float(np.ravel(s.t_s)[0])
            for sl, a, w in ((slice(0, 3), s.position_ned_m, 3), (slice(3, 6),
                             s.velocity_ned_mps, 3), (slice(6, 10), s.quat_body_to_ned_wxyz, 4),
                             (slice(10, 13), s.omega_body_radps, 3)):
                self._x[:, sl] = np.broadcast_to(np.asarray(a, dtype=float), (n, w))
            self._defl[:] = np.broadcast_to(np.asarray(s.surface_deflection_rad, dtype=float),
                                            (n, self.n_surf))
            if not np.all(np.isfinite(self._x)):
                raise ValueError("reset: initial_state must be finite")
            normalize_quaternions(self._x, I_QUAT)
        self._thr = np.zeros((n, self.n_prop))
        if throttle is not None:
            th = np.asarray(throttle, dtype=float)
            if not (np.all(np.isfinite(th)) and np.all((th >= 0.0) & (th <= 1.0))):
                raise ValueError(f"reset: throttle must lie in 0..1, got {th.tolist()!r}")
            self._thr[:] = np.broadcast_to(th, (n, self.n_prop))
        self._oot = np.zeros(n, dtype=np.int64)
        self.steps = 0
        self._broken = False
        if not self._first_reset:
            self.wind.reset()
        self._rpm = np.zeros((n, self.n_prop))
        if self._first_reset and self._compile_helper:  # the arrays' types are known: the
            # step can start compiling
            self._helper = self._compile_ahead()
        self._first_reset = False
        self._rpm[:] = self._initial_rpm()
        self._rows0 = (self._x[0], self._rpm[0], self._defl[0])  # state() of one vehicle
        self._log = self._log.recycled()  # its blocks reused as it grows: no fresh pages
        if self._sensors is not None:
            x = self._x
            self._readings = self._sensors.reset(x[:, 0:3], x[:, 3:6], 0.0, x[:, 6:10],
                                                 x[:, 10:13])
        return self.state()

    # ----------------------------------------------------------------- sensors
    def _make_sensors(self, sensors: bool | SensorParams) -> Sensors | None:
        self.sensor_params: SensorParams | None = None
        if sensors is False or sensors is None:
            return None
        if sensors is True:
            sensors = SensorParams.from_vehicle(self.vehicle, self.dt,
                                                home_alt_m=self.origin_altitude_m)
        if not isinstance(sensors, SensorParams) or sensors.dt_s != self.dt:
            raise ValueError(f"sensors = {sensors!r}: expected True, False or a SensorParams "
                             f"made for dt = {self.dt} s")
        self.sensor_params = sensors
        return Sensors(sensors, batch=self.n, seed=self.seeds)

    def _update_sensors(self, x_before: np.ndarray, log_x: np.ndarray,
                        log_w: np.ndarray) -> None:
        """Step the sensors through the kernel's log rows ``log_x`` (state after each step)
        and ``log_w`` (wind held over it); ``x_before`` is the state before the first."""
        prev = x_before
        for s in range(len(log_x)):
            x = log_x[s]
            acc = (x[:, 3:6] - prev[:, 3:6]) / self.dt
            alpha = (x[:, 10:13] - prev[:, 10:13]) / self.dt
            self._readings = self._sensors.step(x[:, 0:3], x[:, 3:6], acc, x[:, 6:10],  # pyright: ignore[reportOptionalMemberAccess]
                                                x[:, 10:13], alpha, log_w[s])
            prev = x

    def sensors(self) -> SensorReadings:
        """The held sensor readings after the last step (or the reset), ``fresh`` set for the
        sensors that updated in it; without a batch the fields lose their leading axis.
        Needs ``sensors=True``."""
        if self._sensors is None:
            raise RuntimeError("sensors(): build the Simulator with sensors=True")
        r = self._readings
        return SensorReadings(*(a[0] for a in r)) if self.single else r

    def _initial_rpm(self, index: slice | np.ndarray = slice(None)) -> np.ndarray:
        """The looked-up rpm of the vehicles ``index`` (default all) at their state,
        throttle and deflections (each vehicle's own lookup: the same values whichever
        others are looked up with it)."""
        x = self._x[index]
        from twing_sim.plant.quaternion import quat_to_matrix

        vb = np.einsum("nji,nj->ni", quat_to_matrix(x[:, 6:10]), x[:, 3:6])
        return self.tables.forces(vb, x[:, 10:13], self._thr[index], self._defl[index]).rpm

    def state(self) -> State:
        """The current state (fresh copies)."""
        t = self.t0 + self.steps * self.dt
        s = State.__new__(State)  # the fields' types are known: skip the frozen __init__
        if self.single:
            x0, rpm0, defl0 = self._rows0
            x = x0.copy()
            d = s.__dict__
            d["t_s"], d["position_ned_m"], d["velocity_ned_mps"] = t, x[0:3], x[3:6]
            d["quat_body_to_ned_wxyz"], d["omega_body_radps"] = x[6:10], x[10:13]
            d["rpm"], d["surface_deflection_rad"] = rpm0.copy(), defl0.copy()
            return s
        x = self._x.copy()
        s.__dict__.update(t_s=np.full(self.n, t), position_ned_m=x[:, 0:3],
                          velocity_ned_mps=x[:, 3:6], quat_body_to_ned_wxyz=x[:, 6:10],
                          omega_body_radps=x[:, 10:13], rpm=self._rpm.copy(),
                          surface_deflection_rad=self._defl.copy())
        return s

    # ----------------------------------------------------------------- stepping
    def _set_commands(self, commands: Commands | None) -> None:
        """Validate ``commands`` into the kernel's command arrays (remembered by identity)."""
        c = Commands() if commands is None else commands
        for a, w, name, out in ((c.throttle, self.n_prop, "throttle", self._cmd_t),
                                (c.surfaces_rad, self.n_surf, "surfaces_rad", self._cmd_s)):
            if a.ndim > 2 or (a.ndim >= 1 and a.shape[-1] not in (1, w)) \
                    or (a.ndim == 2 and a.shape[0] not in (1, self.n)):
                self._cmd_of = _NO_COMMANDS
                raise ValueError(f"Commands.{name}: shape {a.shape}, expected ({w},) or "
                                 f"({self.n}, {w})")
            out[...] = a
        self._cmd_of = commands

    def step(self, commands: Commands | None = None) -> State:
        """One step with ``commands`` (default: idle, neutral)."""
        if commands is not self._cmd_of:
            self._set_commands(commands)
        self._advance(1)
        return self.state()

    def run(self, n: int, commands: Commands | None = None) -> State:
        """``n`` steps with the same ``commands``; returns the final state."""
        n = int(n)
        if n < 0:
            raise ValueError(f"run: n = {n!r} must be >= 0")
        if commands is not self._cmd_of:
            self._set_commands(commands)
        self._advance(n)
        return self.state()

    def step_arrays(self, throttle, surfaces_rad, n_steps: int = 1) -> None:
        """``n_steps`` steps with commands ``throttle`` (N, n_prop) and ``surfaces_rad``
        (N, n_surf) (or anything that broadcasts to them), like ``run`` bit for bit but
        without ``Commands`` validation or a ``State``: read :attr:`state_array`."""
        self._cmd_of = _NO_COMMANDS
        self._cmd_t[...] = throttle
        self._cmd_s[...] = surfaces_rad
        self._advance(n_steps)

    def kernel_plant(self) -> PlantParams:
        """The compiled step's ``PlantParams`` record (the models' kernel records, the
        database, dt): what ``kernel.stage_derivative`` takes to evaluate the derivatives."""
        gp = self.ground
        fields = dict(
            rigid_body=self.rigid_body.kernel_args(), engine=self.engines.kernel_args(),
            actuators=self.actuators.kernel_args(), ground=gp.kernel_args(),
            tables=self.tables.kernel_tables,
            density_inv_m3pkg=1.0 / self.tables.density_kgpm3,
            origin_altitude_m=self.origin_altitude_m, dt_s=self.dt,
            ground_substeps=int(self.ground_substeps),
            foot_reach_m=float(np.max(np.linalg.norm(gp.foot_position_body_m, axis=1))))
        return make_plant_params(*(fields[name] for name in PLANT_PARAMS_FIELDS))

    def _kernel_records(self) -> tuple:
        """The step kernel's records of the current state arrays: (``VehicleArrays``, the
        wind's kernel record, ``PlantParams``)."""
        vehicles = VehicleArrays(
            x=self._x, throttle=self._thr, deflection_rad=self._defl, rpm=self._rpm,
            out_of_table=self._oot, cmd_throttle=self._cmd_t, cmd_surfaces_rad=self._cmd_s,
            actuator_fault=self.actuator_fault, variation=self.variation)
        return vehicles, self.wind.kernel_args(), self.kernel_plant()

    def _groups(self) -> list[tuple[int, int]]:
        """The vehicle ranges of the step kernel's calls: the whole batch, or in the parallel
        run contiguous groups, 4 per numba thread (the ground sub-steps make some vehicles
        cost more than others)."""
        if not self.parallel:
            return [(0, self.n)]
        chunks = min(self.n, 4 * nb.get_num_threads())
        return [(c * self.n // chunks, (c + 1) * self.n // chunks) for c in range(chunks)]

    def _group_args(self, records, a: int, b: int) -> tuple:
        """``make_kernel_args``' arguments for vehicles a..b-1 (views of the records, their
        own scratch, log columns from a on)."""
        vehicles, wind, plant = records
        return (self.t0, rows_of(vehicles, a, b), rows_of(wind, a, b), plant,
                scratch_for(b - a, self.n_prop, len(self.ground.foot_position_body_m)),
                self._no_log, a)

    def _compile_ahead(self):
        """The step kernel compiling in a helper process (``cold_start.compile_ahead``) when
        a first step would compile it: the signature ``_kernel_call`` will call it with
        (every group's: their records have the whole batch's types)."""
        if not compile_pending(_run_steps):
            return None
        a, b = self._groups()[0]
        args = self._group_args(self._kernel_records(), a, b)
        return compile_ahead(_run_steps, (*(nb.typeof(0),) * 3, kernel_args_type(*args)))

    def _kernel_call(self) -> tuple:
        """(x, wind params, kernel entry, the held ``KernelArgs`` of each group (one: the
        whole batch), each group's first vehicle, the turbulence cursors (N, 1), the held
        wind parameter record), cached: rebuilt after ``reset`` (new state arrays) or a
        ``set_wind_params`` of other shapes. The arguments are held on the compiled side: one
        object to unbox per call."""
        c = self._call
        if c is not None and c[0] is self._x and c[1] is self.wind.params:
            return c
        wp = self.wind.params
        vehicles, wind, plant = self._kernel_records()
        # the held wind parameters are this simulator's own arrays (``set_wind_params``
        # updates them in place), never a caller's ``WindParams``' arrays
        held_wind = wind.params._replace(**{k: np.array(v) for k, v in
                                            wind.params._asdict().items()
                                            if isinstance(v, np.ndarray)})
        records = (vehicles, wind._replace(params=held_wind), plant)
        groups = self._groups()
        held = [make_kernel_args(*self._group_args(records, a, b)) for a, b in groups]
        self._set_logs = compiled_entry(set_kernel_logs, (held[0], self._no_log))
        self._held_logs = self._no_log
        if self._helper is not None:  # the step compiled in a helper (this process compiled
            # the records' makers meanwhile): load it from the cache
            self._helper.wait()
            self._helper = None
        kernel = compiled_entry(_run_steps, (0, 0, 0, held[0]))
        if any(nb.typeof(h) != nb.typeof(held[0]) for h in held[1:]):  # not by construction
            kernel = _run_steps  # typed per call
        threads = nb.get_num_threads() - 1 if len(held) > 1 else 0
        if threads != self._pool_threads:  # the pool of the calling thread's helpers
            if self._pool is not None:
                self._pool.shutdown(wait=False)
            self._pool = ThreadPoolExecutor(threads, thread_name_prefix="twing-sim-step") \
                if threads > 0 else None
            self._pool_threads = threads
            if self._pool is not None:
                weakref.finalize(self, self._pool.shutdown, wait=False)
        turbulence = records[1].state
        self._call = c = (self._x, wp, kernel, held, [a for a, _ in groups],
                          (turbulence.cursor, turbulence.noise.shape[2]), held_wind)
        return c

    def _run_groups(self, kernel, held: list, starts: list, turbulence: tuple, k: int,
                    row0: int) -> tuple:
        """``k`` steps of every group, on the numba threads' count of Python threads at once
        (``_run_steps`` releases the GIL), each group the same number of steps (what the
        turbulence block holds for the whole batch); (steps, bad vehicle, bad column,
        largest turbulence cursor) of the batch, the earliest divergence first."""
        cursor, rows = turbulence  # the cursors (N, 1) and rows of the pre-drawn normals
        k = max(0, min(k, rows - 1 - int(cursor[:, 0].max())))
        result = np.empty((len(held), 4), np.int64)
        order = itertools.count()

        def work():
            while (g := next(order)) < len(held):
                result[g] = kernel(k, self.steps, row0, held[g])

        pool = self._pool
        workers = [] if pool is None else [pool.submit(work) for _ in range(self._pool_threads)]
        work()
        for future in workers:
            future.result()
        bad = np.flatnonzero(result[:, 1] >= 0)
        self._broken = len(bad) > 0
        g = bad[np.argmin(result[bad, 0])] if len(bad) else 0
        bad_i = int(result[g, 1]) + starts[g] if len(bad) else -1
        return int(result[g, 0]), bad_i, int(result[g, 2]), int(result[:, 3].max())

    def _advance(self, n_steps: int) -> None:
        """``n_steps`` steps with the commands in the command arrays."""
        if self._broken:
            raise RuntimeError("a parallel run diverged: reset() the simulator first")
        c = self._call
        if c is None or c[0] is not self._x or c[1] is not self.wind.params:
            c = self._kernel_call()
        kernel, held, starts, turbulence = c[2], c[3], c[4], c[5]
        sensing, log = self._sensors is not None, self._log
        recording = self.record or sensing
        done = 0
        while done < n_steps:
            logs, row0, k = log.reserve(n_steps - done) if recording else \
                (self._no_log, 0, n_steps - done)
            x_before = self._x.copy() if sensing else None
            if logs is not self._held_logs:
                for h in held:
                    self._set_logs(h, logs)  # pyright: ignore[reportOptionalCall]
                self._held_logs = logs
            if len(held) == 1:
                steps, bad_i, bad_j, worst = kernel(k, self.steps, row0, held[0])
            else:
                steps, bad_i, bad_j, worst = self._run_groups(kernel, held, starts, turbulence,
                                                              k, row0)
            log.commit(steps)
            if sensing:
                self._update_sensors(x_before, logs.state[row0:row0 + steps],  # pyright: ignore[reportArgumentType]
                                     logs.wind_ned_mps[row0:row0 + steps])
            self.steps += steps
            done += steps
            if bad_i >= 0:
                raise SimulationDiverged(self.steps + 1, bad_i, QUANTITIES[bad_j],
                                         self.t0 + (self.steps + 1) * self.dt)
            if worst >= self.wind.blocks.rows // 2:
                self.wind.blocks.refill()

    # ----------------------------------------------------------------- log
    def log(self, start: int = 0) -> dict[str, np.ndarray]:
        """The flight log since the last reset: one row per step (t_s at the step's end,
        state after it, aero loads at its start, wind held over it, out-of-table lookups
        in it (0..4 per RK4 sub-step)). Leading axes (steps, N), or (steps,) without a
        batch. ``start``: only the rows from that one on (0-based), at a cost of the rows
        returned, not of the whole log (a live recorder polls the new rows)."""
        out = (self._log if self.record else LogBlocks(self.n, self.n_prop,
                                                        self.n_surf)).arrays(start)
        if self.single:
            out = {key: a[:, 0] for key, a in out.items()}
        return out

    def save_log(self, path):
        """Write the flight log to ``path`` as Parquet (columns in ``twing_sim.sim.flight_log``)."""
        from twing_sim.sim.flight_log import save_log  # noqa: PLC0415 (pyarrow only when saving)

        log = self.log()
        if self.single:
            log = {key: a[:, None] for key, a in log.items()}
        return save_log(log, path, {"vehicle": self.vehicle.name,
                                    "vehicle_hash": self.vehicle.hash, "dt_s": self.dt,
                                    "aero_hash": str(self.tables.attrs.get("aero_hash", ""))})

    # ----------------------------------------------------------------- fast path (front ends)
    def set_variation(self, *, mass_scale=None, aero_scale=None, cg_offset_m=None,
                      index=None) -> None:
        """Per-vehicle variation of the vehicles ``index`` (default all; scalars or one value
        per indexed vehicle; None keeps the current value). ``mass_scale`` s > 0 multiplies
        mass and inertia (uniform density): applied exactly, as the external loads and rotor
        momentum over s (J dω/dt = M - ω × (J ω + h) is homogeneous in J, M, h). ``aero_scale``
        > 0 multiplies the looked-up aero-propulsive force and moment. ``cg_offset_m`` (3,)
        body m moves the CG: the aero moment becomes M - d × F (the feet and the inertia stay
        as tabulated about the nominal CG)."""
        rows = slice(None) if index is None else np.asarray(index, dtype=np.int64)
        for name, value, col in (("mass_scale", mass_scale, 1), ("aero_scale", aero_scale, 0)):
            if value is None:
                continue
            v = np.asarray(value, dtype=float)
            if not np.all(np.isfinite(v) & (v > 0.0)):
                raise ValueError(f"set_variation: {name} = {v.tolist()!r} must be finite > 0")
            self.variation[rows, col] = 1.0 / v if col == 1 else v
        if cg_offset_m is not None:
            d = np.asarray(cg_offset_m, dtype=float)
            if d.shape[-1:] != (3,) or not np.all(np.isfinite(d)):
                raise ValueError(f"set_variation: cg_offset_m = {d.tolist()!r} must be finite, "
                                 "(3,) or (k, 3) m")
            self.variation[rows, 2:5] = d

    def set_wind_params(self, params: WindParams) -> None:
        """Replace the wind parameters (same batch) from the next step on; the turbulence
        states and streams are kept (``reset_vehicles`` redraws them)."""
        if params.batch != self.n:
            raise ValueError(f"wind: batch {params.batch} for a simulator of {self.n} vehicles")
        self.wind.params = params
        c = self._call
        if c is not None:  # the held step's wind arrays take the new values in place (a
            # vector env sets new wind at every episode reset: rebuilding every group's
            # kernel arguments took ~0.7 ms); other shapes or scalars: rebuilt at the next step
            held, new = c[6], params.kernel_args(self.wind.ground_z_ned_m)
            pairs = list(zip(held, new, strict=True))
            arrays = [(a, b) for a, b in pairs if isinstance(a, np.ndarray)]
            if all(isinstance(b, np.ndarray) and (a.shape, a.dtype) == (b.shape, b.dtype)
                   for a, b in arrays) and all(a == b for a, b in pairs
                                              if not isinstance(a, np.ndarray)):
                for a, b in arrays:
                    a[...] = b
                self._call = (c[0], params, *c[2:])

    def reset_vehicles(self, index, state_rows: np.ndarray, *, throttle=0.0,
                       deflection_rad=0.0, seed=None) -> None:
        """Restart only the vehicles ``index`` (k,) from ``state_rows`` (k, 13) (quaternion
        renormalised) with effective throttle ``throttle`` and deflections (broadcast to
        (k, n_prop) / (k, n_surf)); their turbulence is redrawn, from restarted streams
        when ``seed`` (k seeds) is given. The clock, the log and the other vehicles go on:
        this is what a vector env's per-episode reset needs."""
        idx = np.atleast_1d(np.asarray(index, dtype=np.int64))
        rows = np.array(np.broadcast_to(state_rows, (len(idx), STATE_SIZE)), dtype=float)
        if not np.all(np.isfinite(rows)):
            raise ValueError("reset_vehicles: state_rows must be finite")
        normalize_quaternions(rows, I_QUAT)
        self._x[idx] = rows
        self._thr[idx] = np.broadcast_to(throttle, (len(idx), self.n_prop))
        self._defl[idx] = np.broadcast_to(deflection_rad, (len(idx), self.n_surf))
        self._oot[idx] = 0
        mask = np.zeros(self.n, dtype=bool)
        mask[idx] = True
        self.wind.reset(seed=seed, mask=mask)
        self._rpm[idx] = self._initial_rpm(idx)

    @property
    def state_array(self) -> np.ndarray:
        """(N, 13) read-only view of the live state (position, velocity NED, quaternion
        body→NED wxyz, body rates; ``rigid_body`` column order), updated in place by every
        step: copy it to keep a value."""
        return _read_only(self._x)

    @property
    def throttle_array(self) -> np.ndarray:
        """(N, n_prop) read-only view of the effective (lagged) throttle, live."""
        return _read_only(self._thr)

    @property
    def rpm_array(self) -> np.ndarray:
        """(N, n_prop) read-only view of the rpm of the last lookup, live."""
        return _read_only(self._rpm)

    @property
    def deflection_array(self) -> np.ndarray:
        """(N, n_surf) read-only view of the surface deflections (rad), live."""
        return _read_only(self._defl)


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view
