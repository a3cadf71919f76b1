"""The Simulator's compiled step: one ``numba.njit`` kernel that advances all vehicles.

``_run_steps`` runs ``n_steps`` steps of every vehicle (the physics is in
:mod:`twing_sim.sim.simulator`'s docstring). Per step, the wind, servos and engine lags
advance for the whole batch, then one RK4 step of all vehicles: four stage evaluations
(``_stage_rows``: air data per vehicle, one batched database lookup, then per vehicle ground
contact, rotor momentum, variation and the rigid-body derivative, ``_loads_rows``). A vehicle
whose feet touch, or could reach, the ground within the step (``_may_touch``) is then redone
alone (``_vehicle_step``) in ``n_sub`` RK4 sub-steps of dt / n_sub, with the commands,
servos, throttle and wind held over all of them: the regularised-friction ground model is
stable only for short steps. When every vehicle is near the ground (one standing vehicle, a
batch on the ground) the step of all is not taken (it would be thrown away: 16 stage
evaluations a step instead of 20, the same values). Nothing is allocated per step: the
lookups run on the scratch of the ``KernelArgs`` (allocated in Python, ``scratch_for``).

Vehicles do not interact, so a vehicle's arithmetic does not depend on the others: a batch
equals single runs bit for bit, and the parallel run (``Simulator``: contiguous groups of
vehicles, each a ``KernelArgs`` of row views, ``rows_of``, stepped by ``_run_steps`` on
Python threads at once: it runs without the GIL) equals the serial kernel bit for bit. The
groups' records have the whole batch's types, so one compiled step serves both.

Divergence: every stage state and the new state are checked (finite, and a quaternion norm
that is neither 0 nor overflowing, which the renormalisation and the rotation divide by);
the kernel then returns (step, vehicle, column) with the vehicles' states left at the
previous step. The kernel also returns early, with no error, when a vehicle's pre-drawn
turbulence normals run out (the caller refills them and calls again).

Log rows go to ``logs`` (preallocated ``LogBlock``s, :mod:`twing_sim.sim.log`) from row
``row0`` on; a block of 0 rows turns recording off.

Data by name: the kernels take named records (``typing.NamedTuple``: numba sees a tuple with
attribute access, at no cost at run time), not positional arguments: ``KernelData`` (start
time, ``VehicleArrays``, the ``WindKernel``, ``PlantParams``, ``Scratch``, ``LogBlock``);
``PlantParams`` holds each model's ``kernel_args()`` record (rigid body, engine, actuators,
ground) and the database's ``LookupTables``. A new parameter is a field of its record and the
line that reads it. The two big read-only records, ``PlantParams`` and ``LookupTables``, are
structrefs: numba passes a tuple by its members (a reference count per array and call, and a
type that grows every signature), a structref as one reference, which keeps the step and its
compile time as they were with positional arguments.

No reference counting in the step: numba counts references to every array it reads out of a
record or passes on (an atomic increment and decrement each, which cost ~35 % of the step's
CPU time when done per vehicle and stage, and more when the threads of the parallel run
count the same shared arrays). ``_run_steps``, the entry Python calls, is compiled with
``_nrt=False`` like every function below it (marked so explicitly: numba keeps one compiled
version per signature, the first one compiled wins); it reads its ``KernelArgs`` and the
``PlantParams`` in it once, without counting (``borrow.field``, through ``plant_view``: a
``PlantView``, plain tuples of the same arrays), valid while the caller holds them, which it
does for the whole call.
The rule for a function called in the step: it allocates nothing, reads no structref (but
through ``borrow.field``) and returns no array (``actuator_into`` and ``throttle_lag_into``
are the step's forms of ``actuator_step`` and ``throttle_lag_step``, which return their
output). The stage derivative
``_stage_rows(xs, wind, inputs, plant_view(plant), scratch, k)`` is what trim and linearisation
evaluate, through ``stage_derivative(plant, xs, wind, thr, defl, var)``
(``Simulator.kernel_plant()`` gives ``plant``).

Compile time (issue 17 item 1; a fresh install compiles all of this once, ~17 s of CPU, in
a helper process beside the first step's set-up: ``twing_sim.sim.cold_start``): numba
re-optimises and re-emits every callee's code inside each caller it is linked into, so each
compiled layer above the step costs the whole tree again (Python calls ``_run_steps``
itself, also for the parallel run: a numba ``prange`` kernel around it compiled the tree a
second time, in ~45 s, where the threads now cost nothing to compile). A record held in a
local variable lives in a stack slot: each use in a later block loads it whole, and numba
clears it (a load and a store of the whole record) wherever it dies, on every path out of the
loops; LLVM's SROA pass splitting those loads and stores field by field was most of
``_run_steps``' own compile time (3.0 of its ~8 s). So the step reads every field its loops
use once, from records that are values of its first block only (numba keeps those out of
stack slots), holds each record it passes on once, and leaves its loops by one path, where
``_held_to_here`` is the held records' last use (each cleared once: 0.7 s); it calls each
record-taking function from one site (the RK4 stages in a loop). Functions only compiled
code calls have no CPython wrapper and none has numba's C-callable wrapper (``borrow.INNER``
and ``aero.kernel_cache.JIT``: the wrappers unbox every argument, hundreds of record
members, and were two thirds of the IR numba lowered for a first env step); and the
structrefs built from Python are made by cached compiled factories (``make_plant_params``,
``lookup.make_lookup_tables``), not by the proxy's constructor, which numba compiles afresh in
every process.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np
from numba import types
from numba.experimental import structref

from aero.kernel_cache import JIT, JIT_INNER
from twing_sim.database.borrow import INNER, NO_NRT, field
from twing_sim.database.lookup import (
    AeroLoads,
    LookupInputs,
    LookupPoint,
    LookupScratch,
    TableView,
    _flight_condition_one,
    _lookup_one,
    _lookup_rows,
    lookup_scratch,
    new_lookup_scratch,
    table_view,
    throttle_mix_row,
)
from twing_sim.database.structrefs import define_proxy
from twing_sim.plant.actuators import ActuatorKernel, actuator_into
from twing_sim.plant.atmosphere import geopotential_altitude_point, isa_point
from twing_sim.plant.engine import EngineKernel, rotor_momentum_row, throttle_lag_into
from twing_sim.plant.ground import BodyMotion, ContactForces, GroundKernel, contact_row
from twing_sim.plant.quaternion import rotation_entries
from twing_sim.plant.rigid_body import (
    I_QUAT,
    STATE_SIZE,
    BodyLoads,
    RigidBodyKernel,
    _combine_row,
    _derivative_row,
    _normalize_row,
    _stage_row,
)
from twing_sim.plant.wind import WindKernel, wind_kernel
from twing_sim.sim.log import LogBlock

__all__ = ["KERNEL_ARGS", "QUANTITIES", "REACH_ACCELERATION_MPS2", "KernelArgs", "KernelData",
           "LoadsScratch", "PlantParams", "Scratch", "StageInputs", "StageScratch", "VehicleArrays",
           "compiled_entry", "kernel_args_type", "make_kernel_args", "make_stage_scratch",
           "new_scratch", "new_stage_scratch", "rows_of", "scratch_for", "set_kernel_logs",
           "stage_derivative"]

QUANTITIES = tuple([f"position_ned_m[{k}]" for k in range(3)]
                   + [f"velocity_ned_mps[{k}]" for k in range(3)]
                   + [f"quat_body_to_ned_wxyz[{k}]" for k in range(4)]
                   + [f"omega_body_radps[{k}]" for k in range(3)]
                   + ["norm of quat_body_to_ned_wxyz"])
_NORM = STATE_SIZE  # the column index naming a degenerate quaternion norm
# A foot within (|v| + |omega| r) dt + a dt^2 / 2 of the ground at the step's start may touch
# it during the step (a = 3 g bounds what the feet can gain in one step): sub-step.
REACH_ACCELERATION_MPS2 = 3.0 * 9.80665


# ----------------------------------------------------------------------------- records
@structref.register
class PlantParamsType(types.StructRef):
    """numba type of ``PlantParams`` (fields: ``PLANT_PARAMS_FIELDS``)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class PlantParams(structref.StructRefProxy):
    """What stays the same over a run (``Simulator.kernel_plant``): the models' kernel
    records ``rigid_body``, ``engine`` (its rotor_momentum_per_radps gives the gyroscopic h),
    ``actuators``, ``ground``; the database's ``tables``; ``density_inv_m3pkg`` (1 / the
    database's density), ``origin_altitude_m`` (the NED origin, ISA density), ``dt_s``,
    ``ground_substeps`` (RK4 sub-steps near the ground) and ``foot_reach_m`` (the largest
    |foot position| from the CG). A structref: one reference for all of it."""


PLANT_PARAMS_FIELDS = ("rigid_body", "engine", "actuators", "ground", "tables",
                       "density_inv_m3pkg", "origin_altitude_m", "dt_s", "ground_substeps",
                       "foot_reach_m")
define_proxy(PlantParams, PlantParamsType, list(PLANT_PARAMS_FIELDS))


@nb.njit(**JIT)
def make_plant_params(rigid_body, engine, actuators, ground, tables, density_inv_m3pkg,
                      origin_altitude_m, dt_s, ground_substeps, foot_reach_m):
    """A ``PlantParams`` of these fields (``PLANT_PARAMS_FIELDS``; the arrays shared). Compiled
    and cached: the proxy's own constructor, called from Python, compiles in every process."""
    return PlantParams(rigid_body, engine, actuators, ground, tables, density_inv_m3pkg,
                       origin_altitude_m, dt_s, ground_substeps, foot_reach_m)


class PlantView(NamedTuple):
    """``PlantParams`` as a plain record (``plant_view``), what the step reads: the same
    records and arrays, the tables as a ``TableView`` and their throttle mixing weights. A
    structref's field reads need numba's reference counting (an atomic increment and
    decrement per array and read, ~40 % of the step's time when read per vehicle), a tuple's
    do not: the step (``_run_steps``) compiles without reference counting
    (``_nrt=False``) and reads this."""

    rigid_body: RigidBodyKernel
    engine: EngineKernel
    actuators: ActuatorKernel
    ground: GroundKernel
    tables: TableView
    throttle_mean_weights: np.ndarray
    throttle_diff_weights: np.ndarray
    density_inv_m3pkg: float
    origin_altitude_m: float
    dt_s: float
    ground_substeps: int
    foot_reach_m: float


class VehicleArrays(NamedTuple):
    """The simulator's live per-vehicle arrays (leading axis N), updated in place."""

    x: np.ndarray  # (N, 13) state (``rigid_body`` layout)
    throttle: np.ndarray  # (N, n_prop) effective (lagged) throttle
    deflection_rad: np.ndarray  # (N, n_surf)
    rpm: np.ndarray  # (N, n_prop) of the last stage lookup
    out_of_table: np.ndarray  # (N,) int64 counter
    cmd_throttle: np.ndarray  # (N, n_prop)
    cmd_surfaces_rad: np.ndarray  # (N, n_surf)
    actuator_fault: np.ndarray  # (N, n_surf) int64
    variation: np.ndarray  # (N, 5): aero scale, 1 / mass scale, CG offset body x, y, z m


class StageInputs(NamedTuple):
    """Per-vehicle inputs held over an RK4 stage; ``rpm`` (the looked-up rpm) is written and
    ``out_of_table`` incremented by the stage evaluation."""

    throttle_mean: np.ndarray  # (N,)
    throttle_diff: np.ndarray  # (N,) starboard - port
    deflection_rad: np.ndarray  # (N, n_surf)
    variation: np.ndarray  # (N, 5), see ``VehicleArrays``
    rpm: np.ndarray  # (N, n_prop)
    out_of_table: np.ndarray  # (N,) int64


class LoadsScratch(NamedTuple):
    """``_loads_rows``' work arrays of N vehicles (a part of ``StageScratch``)."""

    aero_force: np.ndarray  # (N, 3) body, from the lookup
    aero_moment: np.ndarray  # (N, 3)
    ground: ContactForces  # (N, 3), (N, 3), (N, n_feet, 3)
    body: BodyLoads  # total force, moment, rotor momentum (N, 3): the rigid body's inputs
    rotation: np.ndarray  # (3, 3)


class StageScratch(NamedTuple):
    """Work arrays of a stage evaluation (``_stage_rows``) of N vehicles
    (``make_stage_scratch``; contents not read before written)."""

    loads: LoadsScratch
    power: np.ndarray  # (N, n_prop)
    lookup: LookupScratch
    V: np.ndarray  # (N,) the batched lookup's coordinates (airspeed, m/s)
    alpha: np.ndarray
    beta: np.ndarray
    p: np.ndarray
    q: np.ndarray
    r: np.ndarray
    density_ratio: np.ndarray


class Scratch(NamedTuple):
    """The kernel's work arrays for N vehicles (``new_scratch``; contents not read before
    written)."""

    stage: StageScratch
    throttle_mean: np.ndarray  # (N,)
    throttle_diff: np.ndarray  # (N,)
    t_s: np.ndarray  # (N,) time of the step's start
    k1: np.ndarray  # (N, 13) RK4 stage derivatives
    k2: np.ndarray
    k3: np.ndarray
    k4: np.ndarray
    x_stage: np.ndarray  # (N, 13) stage state
    x_new: np.ndarray  # (N, 13) new state
    position0: np.ndarray  # (N, 3) NED at the step's start
    velocity0: np.ndarray  # (N, 3)
    wind: np.ndarray  # (N, 3) NED, held over the step
    out_of_table0: np.ndarray  # (N,) int64 at the step's start
    near: np.ndarray  # (N,) bool: redone in ground sub-steps


class KernelData(NamedTuple):
    """The step's data: start time, vehicles, wind, parameters, scratch, the log block
    (``LogBlock``; rows of length 0: no recording) and the block's column of the first of
    these vehicles (0 for a whole batch; a group's first vehicle in the parallel run).
    ``_run_steps`` takes these fields held in a ``KernelArgs``."""

    t0_s: float
    vehicles: VehicleArrays
    wind: WindKernel
    plant: PlantParams
    scratch: Scratch
    logs: LogBlock
    log_column0: int


# ----------------------------------------------------------------------------- kernels
@nb.njit(**INNER)
def _bad_column(x, i):
    """First non-finite column of row i; ``_NORM`` for a quaternion norm^2 of 0 or inf."""
    for j in range(STATE_SIZE):
        if not math.isfinite(x[i, j]):
            return j
    n2 = x[i, 6] * x[i, 6] + x[i, 7] * x[i, 7] + x[i, 8] * x[i, 8] + x[i, 9] * x[i, 9]
    if not (n2 > 0.0 and math.isfinite(n2)):
        return _NORM
    return -1


@nb.njit(**INNER)
def _may_touch(x, i, feet, ground_z, foot_reach, dt):
    """True if a foot of vehicle i (``feet`` (F, 3) body m from the CG, the farthest
    ``foot_reach`` m) is in the ground (NED z ``ground_z``) or could reach it within ``dt``."""
    _, _, _, _, _, _, r20, r21, r22 = rotation_entries(x[i, 6], x[i, 7], x[i, 8], x[i, 9])
    low = -math.inf
    for j in range(feet.shape[0]):
        low = max(low, r20 * feet[j, 0] + r21 * feet[j, 1] + r22 * feet[j, 2])
    speed = math.sqrt(x[i, 3] * x[i, 3] + x[i, 4] * x[i, 4] + x[i, 5] * x[i, 5]) + foot_reach \
        * math.sqrt(x[i, 10] * x[i, 10] + x[i, 11] * x[i, 11] + x[i, 12] * x[i, 12])
    reach = speed * dt + 0.5 * REACH_ACCELERATION_MPS2 * dt * dt
    return x[i, 2] + low + reach >= ground_z


@nb.njit(**INNER)
def _air_data(xs, i, wind, origin_altitude_m, density_inv):
    """(V, alpha, beta, ISA density ratio) of vehicle i at the stage state ``xs[i]`` (the NED
    origin at ``origin_altitude_m``, the ratio to the density 1 / ``density_inv``)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(xs[i, 6], xs[i, 7],
                                                                   xs[i, 8], xs[i, 9])
    ax, ay, az = xs[i, 3] - wind[i, 0], xs[i, 4] - wind[i, 1], xs[i, 5] - wind[i, 2]
    # body = R^T (v - wind)
    u = r00 * ax + r10 * ay + r20 * az
    v = r01 * ax + r11 * ay + r21 * az
    w = r02 * ax + r12 * ay + r22 * az
    V, al, be = _flight_condition_one(u, v, w)
    air = isa_point(geopotential_altitude_point(origin_altitude_m - xs[i, 2]))
    ratio = air.density_kgpm3 * density_inv
    return V, al, be, ratio


@nb.njit(**INNER)
def _loads_rows(xs, start, stop, inputs, rigid_body, ground, rotor_momentum_per_radps, scr, k):
    """After the lookup (aero force / moment in ``scr``, a ``LoadsScratch``): ground contact,
    rotor momentum, variation and the rigid-body derivative of vehicles start..stop-1 into
    their rows of ``k`` (``variation``: see ``Simulator.set_variation``). Takes the plant's
    records it uses, not the whole ``PlantParams``, and loops over the vehicles itself: a
    call passes every array of its records word by word (a call per vehicle and stage was
    ~9 % of a batch's step)."""
    # each record read once (a read of a record field takes references to its arrays)
    contact, body = scr.ground, scr.body
    fa, ma, fg, mg = scr.aero_force, scr.aero_moment, contact.force_body_N, \
        contact.moment_body_Nm
    ft, mt, h = body.force_body_N, body.moment_body_Nm, body.rotor_momentum_body_Nms
    rotation, var, rpm = scr.rotation, inputs.variation, inputs.rpm
    for i in range(start, stop):
        contact_row(BodyMotion(xs[i, 2], xs[i, 3], xs[i, 4], xs[i, 5], xs[i, 6], xs[i, 7],
                               xs[i, 8], xs[i, 9], xs[i, 10], xs[i, 11], xs[i, 12]),
                    ground, rotation, i, contact)
        rotor_momentum_row(rpm, i, rotor_momentum_per_radps, h)
        a, s_inv, dx, dy, dz = var[i, 0], var[i, 1], var[i, 2], var[i, 3], var[i, 4]
        fx, fy, fz = a * fa[i, 0], a * fa[i, 1], a * fa[i, 2]
        # about the shifted CG: M - d x F; mass scale s: external loads and h over s
        ft[i, 0] = (fx + fg[i, 0]) * s_inv
        ft[i, 1] = (fy + fg[i, 1]) * s_inv
        ft[i, 2] = (fz + fg[i, 2]) * s_inv
        mt[i, 0] = (a * ma[i, 0] - (dy * fz - dz * fy) + mg[i, 0]) * s_inv
        mt[i, 1] = (a * ma[i, 1] - (dz * fx - dx * fz) + mg[i, 1]) * s_inv
        mt[i, 2] = (a * ma[i, 2] - (dx * fy - dy * fx) + mg[i, 2]) * s_inv
        for j in range(3):
            h[i, j] *= s_inv
        _derivative_row(xs, i, body, rigid_body, k)


@nb.njit(**INNER)
def _throttle_mix(thr, w_mean, w_diff, th, td):
    """The lookup's mean ``th`` and differential (starboard - port) ``td`` throttle (N,) of
    the effective throttles ``thr`` (N, n_prop), by the weights (n_prop,) of the tables
    (``LookupTables.throttle_mean_weights``, ``throttle_diff_weights``)."""
    for i in range(thr.shape[0]):
        th[i], td[i] = throttle_mix_row(thr, i, w_mean, w_diff)


@nb.njit(inline="always")
def plant_view(plant):
    """The ``PlantView`` of ``plant`` (a ``PlantParams``; the same arrays, not copies).
    Inlined into its callers, with or without reference counting (``borrow.field``)."""
    t = field(plant, "tables")
    return PlantView(field(plant, "rigid_body"), field(plant, "engine"),
                     field(plant, "actuators"), field(plant, "ground"), table_view(t),
                     field(t, "throttle_mean_weights"), field(t, "throttle_diff_weights"),
                     field(plant, "density_inv_m3pkg"), field(plant, "origin_altitude_m"),
                     field(plant, "dt_s"), field(plant, "ground_substeps"),
                     field(plant, "foot_reach_m"))


@nb.njit(**INNER)
def _stage_rows(xs, wind, inputs, plant, scr, k):
    """Derivatives of all vehicles at the stage states ``xs`` (N, 13) into ``k`` (N, 13),
    with the wind (N, 3) NED and ``inputs`` (a ``StageInputs``) held: air data per vehicle,
    one batched lookup, then ``_loads_rows`` over the vehicles. ``plant`` a ``PlantView``, ``scr``
    a ``StageScratch`` of N vehicles (``make_stage_scratch``)."""
    V, al, be, p, q, r, ratio = scr.V, scr.alpha, scr.beta, scr.p, scr.q, scr.r, \
        scr.density_ratio
    h0_m, rho_inv = plant.origin_altitude_m, plant.density_inv_m3pkg  # read once (see _run_steps)
    for i in range(xs.shape[0]):
        V[i], al[i], be[i], ratio[i] = _air_data(xs, i, wind, h0_m, rho_inv)
        p[i], q[i], r[i] = xs[i, 10], xs[i, 11], xs[i, 12]
    ls = scr.loads
    out = AeroLoads(ls.aero_force, ls.aero_moment, inputs.rpm, scr.power, inputs.out_of_table)
    # the batched lookup's rows, on the stage's scratch (no allocation)
    _lookup_rows(plant.tables, LookupInputs(V, al, be, inputs.throttle_mean, p, q, r,
                                            inputs.throttle_diff, ratio, inputs.deflection_rad),
                 out, scr.lookup, np.int64(0), xs.shape[0])
    _loads_rows(xs, np.int64(0), xs.shape[0], inputs, plant.rigid_body, plant.ground,
                plant.engine.rotor_momentum_per_radps, ls, k)


@nb.njit(**INNER)
def _stage_loads_one(xs, i, wind, inputs, plant, scr, k):
    """``_stage_rows`` of vehicle i alone (its own lookup); ``plant`` a ``PlantView``."""
    V, al, be, ratio = _air_data(xs, i, wind, plant.origin_altitude_m, plant.density_inv_m3pkg)
    pt = LookupPoint(V, al, be, inputs.throttle_mean[i], xs[i, 10], xs[i, 11], xs[i, 12],
                     inputs.throttle_diff[i], ratio)
    ls = scr.loads
    out = AeroLoads(ls.aero_force, ls.aero_moment, inputs.rpm, scr.power, inputs.out_of_table)
    if _lookup_one(plant.tables, i, pt, inputs.deflection_rad, out, scr.lookup):
        inputs.out_of_table[i] += 1
    _loads_rows(xs, i, i + 1, inputs, plant.rigid_body, plant.ground,
                plant.engine.rotor_momentum_per_radps, ls, k)


@nb.njit(**INNER)
def _vehicle_step(x, i, wind, inputs, plant, scr, logs, row, c0):
    """RK4 of vehicle i over a step in ``plant.ground_substeps`` sub-steps (``plant`` a
    ``PlantView``), from x[i] into ``scr.x_new[i]``; the aero loads at the step's start go
    to log row ``row``, column c0 + i (when ``row`` >= 0). Returns the first bad column of
    a stage or of the new state, or -1."""
    k1, k2, k3, k4, xs, xn, st = scr.k1, scr.k2, scr.k3, scr.k4, scr.x_stage, scr.x_new, \
        scr.stage
    ks = (k1, k2, k3, k4)
    fa, ma = st.loads.aero_force, st.loads.aero_moment
    n_sub = plant.ground_substeps
    h = plant.dt_s / n_sub
    half = 0.5 * h
    for j in range(STATE_SIZE):
        xn[i, j] = x[i, j]
    for sub in range(n_sub):
        for stage in range(4):  # one call site of the stage evaluation, as in _run_steps
            if stage > 0:
                _stage_row(xn, ks[stage - 1], h if stage == 3 else half, i, xs)
                bad = _bad_column(xs, i)
                if bad >= 0:
                    return bad
            _stage_loads_one(xn if stage == 0 else xs, i, wind, inputs, plant, st, ks[stage])
            if stage == 0 and sub == 0 and row >= 0:
                for j in range(3):
                    logs.aero_force_body_N[row, c0 + i, j] = fa[i, j]
                    logs.aero_moment_body_Nm[row, c0 + i, j] = ma[i, j]
        _combine_row(xn, k1, k2, k3, k4, h, i, xn)
        bad = _bad_column(xn, i)
        if bad >= 0:
            return bad
        _normalize_row(xn, i, np.int64(I_QUAT))  # not a literal: one compile of it
    return _bad_column(xn, i)


def new_stage_scratch(n, n_prop, n_feet, lookup):
    """A ``StageScratch`` for ``n`` vehicles of ``n_prop`` propellers and ``n_feet`` feet,
    with the lookup scratch ``lookup`` (``new_lookup_scratch``). Plain Python that numba also
    compiles (``make_stage_scratch``, for compiled callers): Python callers allocate without
    a compile (issue 17 item 1: the allocations were ~10 % of a first step's compile)."""
    s3 = np.empty((7, n, 3))
    s1 = np.empty((7, n))
    loads = LoadsScratch(s3[0], s3[1], ContactForces(s3[2], s3[3], np.empty((n, n_feet, 3))),
                         BodyLoads(s3[4], s3[5], s3[6]), np.empty((3, 3)))
    return StageScratch(loads, np.empty((n, n_prop)), lookup, s1[0], s1[1], s1[2], s1[3],
                        s1[4], s1[5], s1[6])


def new_scratch(n, n_prop, n_feet, stage):
    """A ``Scratch`` for ``n`` vehicles of ``n_prop`` propellers and ``n_feet`` feet, with the
    stage scratch ``stage`` (``new_stage_scratch``)."""
    s3 = np.empty((3, n, 3))
    s13 = np.empty((6, n, STATE_SIZE))
    s1 = np.empty((3, n))
    return Scratch(stage, s1[0], s1[1], s1[2], s13[0], s13[1], s13[2], s13[3], s13[4],
                   s13[5], s3[0], s3[1], s3[2], np.empty(n, np.int64), np.empty(n, np.bool_))


#: ``new_stage_scratch`` compiled (for compiled callers: ``stage_derivative``).
make_stage_scratch = nb.njit(**JIT_INNER)(new_stage_scratch)


def scratch_for(n, n_prop, n_feet) -> Scratch:
    """A whole ``Scratch`` (stage and lookup scratch in it) for ``n`` vehicles, allocated in
    Python (numpy; no compile)."""
    return new_scratch(n, n_prop, n_feet,
                       new_stage_scratch(n, n_prop, n_feet, new_lookup_scratch(n_prop)))


@nb.njit(**INNER)
def _check_rows(x, near):
    """(vehicle, column) of the first bad row among the vehicles not ``near``, or (-1, -1)."""
    for i in range(x.shape[0]):
        if not near[i]:
            j = _bad_column(x, i)
            if j >= 0:
                return i, j
    return -1, -1


@nb.njit(**INNER)
def _write_log_row(logs, row, c0, t_s, v, wind):
    """Log row ``row`` of all vehicles after a step (the aero loads are written before),
    vehicle i in the block's column c0 + i."""
    x, rpm, thr, defl = v.x, v.rpm, v.throttle, v.deflection_rad
    for i in range(x.shape[0]):
        c = c0 + i
        logs.t_s[row, c] = t_s
        for j in range(STATE_SIZE):
            logs.state[row, c, j] = x[i, j]
        for j in range(rpm.shape[1]):
            logs.rpm[row, c, j] = rpm[i, j]
            logs.throttle_effective[row, c, j] = thr[i, j]
            logs.cmd_throttle[row, c, j] = v.cmd_throttle[i, j]
        for j in range(defl.shape[1]):
            logs.surface_deflection_rad[row, c, j] = defl[i, j]
            logs.cmd_surfaces_rad[row, c, j] = v.cmd_surfaces_rad[i, j]
        for j in range(3):
            logs.wind_ned_mps[row, c, j] = wind[i, j]


@nb.njit(**INNER)
def _held_to_here(vehicles, wind, plant, scratch, logs, inputs, stage):
    """Nothing: the last use of ``_run_steps``' held records, on its one path out. numba
    clears every record variable where it dies (a load and a store of the whole record, which
    LLVM's SROA pass splits field by field), on each path out of the loops: held to here,
    each is cleared once (``_run_steps``' function passes 3.0 -> 0.7 s of compile)."""


@nb.njit(**NO_NRT, nogil=True)
def _run_steps(n_steps, step0, row0, args):
    """Advance all vehicles of ``args`` (a ``KernelArgs``, read without reference counting:
    ``borrow.field``) up to ``n_steps`` steps (see the module docstring), logging from row
    ``row0`` on into the columns from ``args.log_column0`` on. Returns (steps done, bad
    vehicle, bad column, largest turbulence cursor); (steps, -1, -1, c) when all stayed
    finite (steps < n_steps when the turbulence block ran out). Called from Python, for a
    whole batch or, on several threads at once (it runs without the GIL), for contiguous
    groups of vehicles (``Simulator``'s parallel run)."""
    # Every field the loops read is read once, here, from records that are values of this
    # block only (``vehicles``, ``scratch``, ``view``); the records the loops pass on are held
    # once each (module docstring, "Compile time": each use of a record variable in a later
    # block loads it whole from its stack slot, and LLVM's SROA pass splits every such load).
    vehicles, scratch, view = field(args, "vehicles"), field(args, "scratch"), \
        plant_view(field(args, "plant"))
    x, thr, defl, oot = vehicles.x, vehicles.throttle, vehicles.deflection_rad, \
        vehicles.out_of_table
    cmd_surf, fault, cmd_thr = vehicles.cmd_surfaces_rad, vehicles.actuator_fault, \
        vehicles.cmd_throttle
    dt, n_sub, foot_reach_m = view.dt_s, view.ground_substeps, view.foot_reach_m
    w_mean, w_diff = view.throttle_mean_weights, view.throttle_diff_weights
    feet, ground_z = view.ground.foot_position_body_m, view.ground.ground_z_ned_m
    actuators, engine = view.actuators, view.engine
    n = x.shape[0]
    wind_state = field(args, "wind").state
    cursor, noise = wind_state.cursor, wind_state.noise
    fa, ma = scratch.stage.loads.aero_force, scratch.stage.loads.aero_moment
    k1, k2, k3, k4, xs, xn = scratch.k1, scratch.k2, scratch.k3, scratch.k4, scratch.x_stage, \
        scratch.x_new
    ks = (k1, k2, k3, k4)
    th, td, tv = scratch.throttle_mean, scratch.throttle_diff, scratch.t_s
    pos0, vel0, wind_now, oot0, near = scratch.position0, scratch.velocity0, scratch.wind, \
        scratch.out_of_table0, scratch.near
    inputs = StageInputs(th, td, defl, vehicles.variation, vehicles.rpm, oot)
    t0_s, c0 = field(args, "t0_s"), field(args, "log_column0")
    log_block = field(args, "logs")
    log_force, log_moment, log_oot = log_block.aero_force_body_N, log_block.aero_moment_body_Nm, \
        log_block.out_of_table
    recording = log_block.t_s.shape[0] > 0
    # the records the loops pass on
    v, wind, plant, scr, logs = field(args, "vehicles"), field(args, "wind"), \
        plant_view(field(args, "plant")), field(args, "scratch"), field(args, "logs")
    st = scr.stage
    worst = 0
    for i in range(n):
        worst = max(worst, cursor[i, 0])
    last_row = noise.shape[2] - 1
    half = 0.5 * dt
    # one path out (``_held_to_here``); s counts the steps done, (bad, col) the first
    # diverged vehicle's
    s, bad, col = 0, -1, -1
    while s < n_steps and worst < last_row:  # else the next step would read past the
        # pre-drawn turbulence normals
        t_start = t0_s + (step0 + s) * dt
        row = row0 + s if recording else -1
        any_near, all_near = False, True
        for i in range(n):
            tv[i] = t_start
            oot0[i] = oot[i]
            near[i] = n_sub > 1 and _may_touch(x, i, feet, ground_z, foot_reach_m, dt)
            any_near |= near[i]
            all_near &= near[i]
            for j in range(3):
                pos0[i, j] = x[i, j]
                vel0[i, j] = x[i, 3 + j]
        worst = wind_kernel(tv, pos0, vel0, dt, wind, wind_now)
        actuator_into(defl, cmd_surf, dt, fault, actuators, defl)
        throttle_lag_into(thr, cmd_thr, dt, engine, thr)
        _throttle_mix(thr, w_mean, w_diff, th, td)
        # one RK4 step of dt for all (the vehicles near the ground are redone below, and
        # when all are, it is not taken: its values for them are thrown away); one
        # call site of the stage evaluation (each site's record arguments cost compile time)
        if not all_near:
            for stage in range(4):
                if stage > 0:
                    a = dt if stage == 3 else half
                    for i in range(n):  # rk4_stage (which returns its output: not below here)
                        _stage_row(x, ks[stage - 1], a, i, xs)
                    bad, col = _check_rows(xs, near)
                    if bad >= 0:
                        break
                _stage_rows(x if stage == 0 else xs, wind_now, inputs, plant, st, ks[stage])
                if stage == 0 and recording:
                    for i in range(n):
                        for j in range(3):
                            log_force[row, c0 + i, j] = fa[i, j]
                            log_moment[row, c0 + i, j] = ma[i, j]
            if bad >= 0:
                break
            for i in range(n):  # rk4_combine
                _combine_row(x, k1, k2, k3, k4, dt, i, xn)
            bad, col = _check_rows(xn, near)
            if bad >= 0:
                break
            for i in range(n):
                if not near[i]:
                    _normalize_row(xn, i, np.int64(I_QUAT))
            bad, col = _check_rows(xn, near)
            if bad >= 0:
                break
        if any_near:
            for i in range(n):
                if near[i]:
                    oot[i] = oot0[i]
                    col = _vehicle_step(x, i, wind_now, inputs, plant, scr, logs, row, c0)
                    if col >= 0:
                        bad = i
                        break
            if bad >= 0:
                break
        for i in range(n):  # (a loop: a slice assignment compiles numba's shape-error text)
            for c in range(STATE_SIZE):
                x[i, c] = xn[i, c]
        if recording:
            _write_log_row(logs, row, c0, t_start + dt, v, wind_now)
            for i in range(n):
                log_oot[row, c0 + i] = oot[i] - oot0[i]
        s += 1
    _held_to_here(v, wind, plant, scr, logs, inputs, st)
    return s, bad, col, worst


def rows_of(record, a, b):
    """``record`` (a ``NamedTuple`` of per-vehicle arrays, leading axis N, and scalars;
    records nested) for vehicles a..b-1: every array row-sliced (views, so a C-contiguous
    array stays C-contiguous and the step's types stay those of the whole batch), scalars
    kept (the parallel run's groups of ``VehicleArrays`` and ``WindKernel``)."""
    return type(record)(*(v[a:b] if isinstance(v, np.ndarray)
                          else rows_of(v, a, b) if hasattr(v, "_fields") else v
                          for v in record))


def compiled_entry(dispatcher, args: tuple):
    """The compiled entry of ``dispatcher`` for the types of ``args`` (compiled first when
    new): calling it skips numba's per-call type dispatch (~8 us for the kernel's nested
    tuples); the caller must keep passing arguments of exactly these types. Falls back to
    the dispatcher itself where numba does not expose the entry."""
    sig = tuple(nb.typeof(a) for a in args)
    if sig not in dispatcher.overloads:
        dispatcher.compile(sig)
    entry = getattr(dispatcher.overloads.get(sig), "entry_point", None)
    return dispatcher if entry is None else entry


# ----------------------------------------------------------------------------- held arguments
# The serial kernel's data that stays the same from call to call (the simulator's state
# arrays, updated in place, its parameters, the database, the scratch, the current log
# block), held once on the compiled side: a call then unboxes one object (~0.2 us) where the
# ~60 arrays and scalars of the nested records took ~3 us, and allocates nothing.
KERNEL_ARGS = KernelData._fields


@structref.register
class KernelArgsType(types.StructRef):
    """numba type of ``KernelArgs`` (fields: ``KERNEL_ARGS``, types from the values)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class KernelArgs(structref.StructRefProxy):
    """A ``KernelData`` held by reference (the arrays are shared with the caller, not
    copied): build with ``make_kernel_args``, point at a log block with ``set_kernel_logs``,
    run with ``_run_steps``."""


define_proxy(KernelArgs, KernelArgsType, list(KERNEL_ARGS))


@nb.njit(**JIT)
def make_kernel_args(t0_s, vehicles, wind, plant, scratch, logs, log_column0):
    """A ``KernelArgs`` of these (``KernelData``'s fields; ``scratch``: ``scratch_for``)."""
    return KernelArgs(t0_s, vehicles, wind, plant, scratch, logs, log_column0)


def kernel_args_type(t0_s, vehicles, wind, plant, scratch, logs,
                     log_column0) -> KernelArgsType:
    """The numba type of ``make_kernel_args`` of these arguments, from their types (nothing
    is compiled or built): what the step kernel will be called with
    (``twing_sim.sim.cold_start.compile_ahead``)."""
    values = (t0_s, vehicles, wind, plant, scratch, logs, log_column0)
    return KernelArgsType([(name, nb.typeof(v))
                           for name, v in zip(KERNEL_ARGS, values, strict=True)])


@nb.njit(**JIT)
def set_kernel_logs(args, logs):
    """Log rows of later ``_run_steps`` calls go to the block ``logs`` (an empty block
    turns recording off)."""
    args.logs = logs


@nb.njit(**JIT)
def stage_derivative(plant, xs, wind, thr, defl, var):
    """d(state)/dt (M, 13) of the state rows ``xs`` (M, 13) by the step's own stage
    evaluation (``_stage_rows``) with ``plant`` (a ``PlantParams``,
    ``Simulator.kernel_plant``) and, per row, the wind ``wind`` (M, 3) NED m/s held,
    effective throttle ``thr`` (M, n_prop) after the lag, deflections ``defl`` (M, n_surf)
    rad and variation ``var`` (M, 5) (a row of ``Simulator.variation``).
    Returns (derivative, rpm (M, n_prop), out-of-table lookups (M,))."""
    n, n_prop = xs.shape[0], thr.shape[1]
    th, td, tables = np.empty(n), np.empty(n), plant.tables
    _throttle_mix(thr, tables.throttle_mean_weights, tables.throttle_diff_weights, th, td)
    inputs = StageInputs(th, td, defl, var, np.empty((n, n_prop)), np.zeros(n, np.int64))
    k = np.empty((n, STATE_SIZE))
    n_feet = plant.ground.foot_position_body_m.shape[0]
    _stage_rows(xs, wind, inputs, plant_view(plant),
                make_stage_scratch(n, n_prop, n_feet, lookup_scratch(n_prop)), k)
    return k, inputs.rpm, inputs.out_of_table
