"""The Simulator's compiled step: one ``numba.njit`` kernel that advances all vehicles.

``_run_kernel`` runs ``n_steps`` steps of every vehicle (the physics is in
:mod:`twing_sim.sim.simulator`'s docstring). Per step, the wind, servos and engine lags advance
for the whole batch, then one RK4 step of all vehicles: four stage evaluations
(``_stage_loads``: air data per vehicle, one batched database lookup, then per vehicle
ground contact, rotor momentum, variation and the rigid-body derivative, ``_loads_row``).
A vehicle whose feet touch, or could reach, the ground within the step (``_may_touch``) is
then redone alone (``_vehicle_step``) in ``n_sub`` RK4 sub-steps of dt / n_sub, with the
commands, servos, throttle and wind held over all of them: the regularised-friction ground
model is stable only for short steps. The lookups take no allocation for N = 1 (the
kernel's scratch); the scratch is allocated once per ``KernelArgs`` (serial kernel) or per
call and group (parallel kernel).

Vehicles do not interact, so a vehicle's arithmetic does not depend on the others: a batch
equals single runs bit for bit, and ``_run_parallel`` (contiguous groups of vehicles on the
numba threads) equals the serial kernel bit for bit.

Divergence: every stage state and the new state are checked (finite, and a quaternion norm
that is neither 0 nor overflowing, which the renormalisation and the rotation divide by);
the kernel then returns (step, vehicle, column) with the vehicles' states left at the
previous step. The kernel also returns early, with no error, when a vehicle's pre-drawn
turbulence normals run out (the caller refills them and calls again).

Log rows go to ``logs`` (preallocated blocks, :mod:`twing_sim.sim.log`) from row
``row0`` on; an empty first log array turns recording off.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import types
from numba.experimental import structref

from twing_sim.database.lookup import (
    _flight_condition_one,
    _lookup_one,
    lookup_kernel_into,
    lookup_scratch,
)
from twing_sim.plant.actuators import actuator_step
from twing_sim.plant.atmosphere import geopotential_altitude_point, isa_point
from twing_sim.plant.engine import rotor_momentum_row, throttle_lag_step
from twing_sim.plant.ground import contact_row
from twing_sim.plant.rigid_body import (
    I_QUAT,
    STATE_SIZE,
    _combine_row,
    _derivative_row,
    _normalize_row,
    _stage_row,
    rk4_combine,
    rk4_stage,
)
from twing_sim.plant.wind import wind_kernel

__all__ = ["KERNEL_ARGS", "QUANTITIES", "REACH_ACCELERATION_MPS2", "KernelArgs",
           "compiled_entry", "make_kernel_args", "run_kernel_args", "set_kernel_logs",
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


@nb.njit(cache=True)
def _bad_column(x, i):
    """First non-finite column of row i; ``_NORM`` for a quaternion norm^2 of 0 or inf."""
    for j in range(STATE_SIZE):
        if not math.isfinite(x[i, j]):
            return j
    n2 = x[i, 6] * x[i, 6] + x[i, 7] * x[i, 7] + x[i, 8] * x[i, 8] + x[i, 9] * x[i, 9]
    if not (n2 > 0.0 and math.isfinite(n2)):
        return _NORM
    return -1


@nb.njit(cache=True)
def _may_touch(x, i, feet, ground_z, r_max, dt):
    """True if a foot of vehicle i is in the ground or could reach it within ``dt``."""
    qw, qx, qy, qz = x[i, 6], x[i, 7], x[i, 8], x[i, 9]
    r20, r21 = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    low = -math.inf
    for j in range(feet.shape[0]):
        low = max(low, r20 * feet[j, 0] + r21 * feet[j, 1] + r22 * feet[j, 2])
    speed = math.sqrt(x[i, 3] * x[i, 3] + x[i, 4] * x[i, 4] + x[i, 5] * x[i, 5]) + r_max \
        * math.sqrt(x[i, 10] * x[i, 10] + x[i, 11] * x[i, 11] + x[i, 12] * x[i, 12])
    reach = speed * dt + 0.5 * REACH_ACCELERATION_MPS2 * dt * dt
    return x[i, 2] + low + reach >= ground_z


@nb.njit(cache=True)
def _air_data(xs, i, wind, origin_alt, rho0_inv):
    """(V, alpha, beta, ISA density ratio) of vehicle i at the stage state ``xs[i]``."""
    qw, qx, qy, qz = xs[i, 6], xs[i, 7], xs[i, 8], xs[i, 9]
    ax, ay, az = xs[i, 3] - wind[i, 0], xs[i, 4] - wind[i, 1], xs[i, 5] - wind[i, 2]
    # body = R^T (v - wind)
    u = (1.0 - 2.0 * (qy * qy + qz * qz)) * ax + 2.0 * (qx * qy + qw * qz) * ay \
        + 2.0 * (qx * qz - qw * qy) * az
    v = 2.0 * (qx * qy - qw * qz) * ax + (1.0 - 2.0 * (qx * qx + qz * qz)) * ay \
        + 2.0 * (qy * qz + qw * qx) * az
    w = 2.0 * (qx * qz + qw * qy) * ax + 2.0 * (qy * qz - qw * qx) * ay \
        + (1.0 - 2.0 * (qx * qx + qy * qy)) * az
    V, al, be = _flight_condition_one(u, v, w)
    ratio = isa_point(geopotential_altitude_point(origin_alt - xs[i, 2]))[2] * rho0_inv
    return V, al, be, ratio


@nb.njit(cache=True)
def _loads_row(xs, i, rpm, ground, mom_per, var, rb, scr, k):
    """After the lookup (aero force / moment in scr[0], scr[1]): ground contact, rotor
    momentum, variation and the rigid-body derivative of vehicle i into ``k[i]``. ``var``
    (N, 5): per vehicle (aero scale, 1 / mass scale, CG offset body x, y, z m), see
    ``Simulator.set_variation``."""
    fa, ma, fg, mg, feet_f, ft, mt, h, rot = scr[0], scr[1], scr[3], scr[4], scr[5], \
        scr[6], scr[7], scr[8], scr[12]
    contact_row(xs[i, 2], xs[i, 3], xs[i, 4], xs[i, 5], xs[i, 6], xs[i, 7], xs[i, 8], xs[i, 9],
                xs[i, 10], xs[i, 11], xs[i, 12], ground[0], ground[1], ground[2], ground[3],
                ground[4], ground[5], rot, i, fg, mg, feet_f)
    rotor_momentum_row(rpm, i, mom_per, h)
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
    _derivative_row(xs, i, ft, mt, h, rb[0], rb[1], rb[2], rb[3], k)


@nb.njit(cache=True)
def _stage_loads(xs, wind, th, td, defl, rpm, oot, origin_alt, rho0_inv, tables, ground,
                 mom_per, var, rb, scr, lk, k):
    """Derivatives of all vehicles at the stage states ``xs`` into ``k``: one batched
    lookup (``lk``: its (N,) inputs V, alpha, beta, p, q, r, density ratio), then
    ``_loads_row`` per vehicle."""
    V, al, be, p, q, r, ratio = lk
    for i in range(xs.shape[0]):
        V[i], al[i], be[i], ratio[i] = _air_data(xs, i, wind, origin_alt, rho0_inv)
        p[i], q[i], r[i] = xs[i, 10], xs[i, 11], xs[i, 12]
    if xs.shape[0] == 1:  # as lookup_kernel_into, on the kernel's scratch (no allocation)
        if _lookup_one(tables, 0, V[0], al[0], be[0], th[0], p[0], q[0], r[0], defl, td[0],
                       ratio[0], scr[0], scr[1], rpm, scr[2], scr[9], scr[10], scr[11]):
            oot[0] += 1
    else:
        lookup_kernel_into(tables, V, al, be, th, p, q, r, defl, td, ratio, oot, scr[0], scr[1],
                           rpm, scr[2])
    for i in range(xs.shape[0]):
        _loads_row(xs, i, rpm, ground, mom_per, var, rb, scr, k)


@nb.njit(cache=True)
def _stage_loads_one(xs, i, wind, th, td, defl, rpm, oot, origin_alt, rho0_inv, tables,
                     ground, mom_per, var, rb, scr, k):
    """``_stage_loads`` of vehicle i alone (its own lookup)."""
    V, al, be, ratio = _air_data(xs, i, wind, origin_alt, rho0_inv)
    if _lookup_one(tables, i, V, al, be, th[i], xs[i, 10], xs[i, 11], xs[i, 12], defl, td[i],
                   ratio, scr[0], scr[1], rpm, scr[2], scr[9], scr[10], scr[11]):
        oot[i] += 1
    _loads_row(xs, i, rpm, ground, mom_per, var, rb, scr, k)


@nb.njit(cache=True)
def _vehicle_step(x, i, dt, n_sub, wind, th, td, defl, rpm, oot, origin_alt, rho0_inv, tables,
                  ground, mom_per, var, rb, scr, ks, log_f, log_m, row):
    """RK4 of vehicle i over ``dt`` in ``n_sub`` sub-steps, from x[i] into ks[5][i] (the new
    state); the aero loads at the step's start go to log row ``row`` (when ``row`` >= 0).
    Returns the first bad column of a stage or of the new state, or -1."""
    k1, k2, k3, k4, xs, xn = ks[0], ks[1], ks[2], ks[3], ks[4], ks[5]
    fa, ma = scr[0], scr[1]
    h = dt / n_sub
    half = 0.5 * h
    for j in range(STATE_SIZE):
        xn[i, j] = x[i, j]
    for sub in range(n_sub):
        _stage_loads_one(xn, i, wind, th, td, defl, rpm, oot, origin_alt, rho0_inv, tables,
                         ground, mom_per, var, rb, scr, k1)
        if sub == 0 and row >= 0:
            for j in range(3):
                log_f[row, i, j] = fa[i, j]
                log_m[row, i, j] = ma[i, j]
        for stage in range(3):
            _stage_row(xn, ks[stage], h if stage == 2 else half, i, xs)
            bad = _bad_column(xs, i)
            if bad >= 0:
                return bad
            _stage_loads_one(xs, i, wind, th, td, defl, rpm, oot, origin_alt, rho0_inv, tables,
                             ground, mom_per, var, rb, scr, ks[stage + 1])
        _combine_row(xn, k1, k2, k3, k4, h, i, xn)
        bad = _bad_column(xn, i)
        if bad >= 0:
            return bad
        _normalize_row(xn, i, I_QUAT)
    return _bad_column(xn, i)


@nb.njit(cache=True)
def _scratch(n, n_prop, n_feet):
    """Per-call scratch: the stage loads (see ``_loads_row``), the RK4 rows (k1..k4, stage
    state, new state), the lookup inputs and per-step arrays."""
    s3 = np.empty((10, n, 3))
    scr = (s3[0], s3[1], np.empty((n, n_prop)), s3[2], s3[3], np.empty((n, n_feet, 3)), s3[4],
           s3[5], s3[6], np.empty(16, np.uint64), np.empty(16), lookup_scratch(n_prop),
           np.empty((3, 3)))
    s13 = np.empty((6, n, STATE_SIZE))
    s1 = np.empty((10, n))
    lk = (s1[0], s1[1], s1[2], s1[3], s1[4], s1[5], s1[6])
    return scr, s13, lk, s1, s3[7], s3[8], s3[9], np.empty(n, np.int64), np.empty(n, np.bool_)


@nb.njit(cache=True)
def _check_rows(x, near):
    """(vehicle, column) of the first bad row among the vehicles not ``near``, or (-1, -1)."""
    for i in range(x.shape[0]):
        if not near[i]:
            j = _bad_column(x, i)
            if j >= 0:
                return i, j
    return -1, -1


@nb.njit(cache=True)
def _run_kernel(n_steps, step0, t0, dt, x, thr, defl, rpm, oot, cmd_t, cmd_s, fault, rb, eng,
                mom_per, var, act, tables, w_mean, w_diff, rho0_inv, origin_alt, ground, wind_p,
                wind_s, scratch, logs, row0):
    """Advance all vehicles up to ``n_steps`` steps (see the module docstring). ``ground`` =
    (feet, stiffness, damping, friction, ground z, slip speed, n_sub, foot reach m);
    ``scratch`` = ``_scratch(n, n_prop, n_feet)`` (contents not read before written). Returns
    (steps done, bad vehicle, bad column, largest turbulence cursor); (steps, -1, -1, c)
    when all stayed finite (steps < n_steps when the turbulence block ran out)."""
    n, n_prop = x.shape[0], thr.shape[1]
    feet, gz, n_sub, r_max = ground[0], ground[4], ground[6], ground[7]
    steady, g_start, g_dur, g_hold, g_peak, w20, v_floor, h_floor, gz_wind = wind_p
    wz, noise, cursor, turb = wind_s
    log_t, log_x, log_rpm, log_defl, log_thr, log_ct, log_cs, log_f, log_m, log_w, log_oot = logs
    recording = log_t.shape[0] > 0
    scr, s13, lk, s1, pos0, vel0, wind, oot0, near = scratch
    fa, ma = scr[0], scr[1]
    k1, k2, k3, k4, xs, xn = s13[0], s13[1], s13[2], s13[3], s13[4], s13[5]
    ks = (k1, k2, k3, k4, xs, xn)
    th, td, tv = s1[7], s1[8], s1[9]
    worst = 0
    for i in range(n):
        worst = max(worst, cursor[i, 0])
    last_row = noise.shape[2] - 1
    half = 0.5 * dt
    for s in range(n_steps):
        if worst >= last_row:  # the next step would read past the pre-drawn normals
            return s, -1, -1, worst
        t_start = t0 + (step0 + s) * dt
        row = row0 + s if recording else -1
        any_near = False
        for i in range(n):
            tv[i] = t_start
            oot0[i] = oot[i]
            near[i] = n_sub > 1 and _may_touch(x, i, feet, gz, r_max, dt)
            any_near |= near[i]
            for j in range(3):
                pos0[i, j] = x[i, j]
                vel0[i, j] = x[i, 3 + j]
        worst = wind_kernel(tv, pos0, vel0, dt, gz_wind, steady, g_start, g_dur, g_hold,
                            g_peak, w20, v_floor, h_floor, wz, noise, cursor, wind, turb)
        actuator_step(defl, cmd_s, dt, fault, act, defl)
        throttle_lag_step(thr, cmd_t, dt, eng, thr)
        for i in range(n):
            a = b = 0.0
            for j in range(n_prop):
                a += w_mean[j] * thr[i, j]
                b += w_diff[j] * thr[i, j]
            th[i], td[i] = a, b
        # one RK4 step of dt for all (the vehicles near the ground are redone below)
        _stage_loads(x, wind, th, td, defl, rpm, oot, origin_alt, rho0_inv, tables, ground,
                     mom_per, var, rb, scr, lk, k1)
        if recording:
            for i in range(n):
                for j in range(3):
                    log_f[row, i, j] = fa[i, j]
                    log_m[row, i, j] = ma[i, j]
        for stage in range(3):
            rk4_stage(x, ks[stage], dt if stage == 2 else half, xs)
            i, j = _check_rows(xs, near)
            if i >= 0:
                return s, i, j, worst
            _stage_loads(xs, wind, th, td, defl, rpm, oot, origin_alt, rho0_inv, tables,
                         ground, mom_per, var, rb, scr, lk, ks[stage + 1])
        rk4_combine(x, k1, k2, k3, k4, dt, xn)
        i, j = _check_rows(xn, near)
        if i >= 0:
            return s, i, j, worst
        for i in range(n):
            if not near[i]:
                _normalize_row(xn, i, I_QUAT)
        i, j = _check_rows(xn, near)
        if i >= 0:
            return s, i, j, worst
        if any_near:
            for i in range(n):
                if near[i]:
                    oot[i] = oot0[i]
                    j = _vehicle_step(x, i, dt, n_sub, wind, th, td, defl, rpm, oot,
                                      origin_alt, rho0_inv, tables, ground, mom_per, var, rb,
                                      scr, ks, log_f, log_m, row)
                    if j >= 0:
                        return s, i, j, worst
        x[:, :] = xn
        if recording:
            for i in range(n):
                log_t[row, i] = t_start + dt
                log_oot[row, i] = oot[i] - oot0[i]
                for j in range(STATE_SIZE):
                    log_x[row, i, j] = x[i, j]
                for j in range(n_prop):
                    log_rpm[row, i, j] = rpm[i, j]
                    log_thr[row, i, j] = thr[i, j]
                    log_ct[row, i, j] = cmd_t[i, j]
                for j in range(defl.shape[1]):
                    log_defl[row, i, j] = defl[i, j]
                    log_cs[row, i, j] = cmd_s[i, j]
                for j in range(3):
                    log_w[row, i, j] = wind[i, j]
    return n_steps, -1, -1, worst


@nb.njit(cache=True, parallel=True)
def _run_parallel(n_chunks, n_steps, step0, t0, dt, x, thr, defl, rpm, oot, cmd_t, cmd_s, fault,
                  rb, eng, mom_per, var, act, tables, w_mean, w_diff, rho0_inv, origin_alt, ground,
                  wind_p, wind_s, logs, row0, result):
    """``_run_kernel`` on ``n_chunks`` contiguous groups of vehicles in parallel (the same
    per-vehicle arithmetic, so the same results bit for bit), all for the same number of
    steps (limited to what the turbulence block holds); ``result`` (n_chunks, 4) gets each
    group's return value (vehicle index in the whole batch)."""
    n = x.shape[0]
    steady, g_start, g_dur, g_hold, g_peak, w20, v_floor, h_floor, gz_wind = wind_p
    wz, noise, cursor, turb = wind_s
    l0, l1, l2, l3, l4, l5, l6, l7, l8, l9, l10 = logs
    worst = 0
    for i in range(n):
        worst = max(worst, cursor[i, 0])
    n_steps = max(0, min(n_steps, noise.shape[2] - 1 - worst))
    for c in nb.prange(n_chunks):
        a, b = c * n // n_chunks, (c + 1) * n // n_chunks
        wp = (steady[a:b], g_start[a:b], g_dur[a:b], g_hold[a:b], g_peak[a:b], w20[a:b],
              v_floor, h_floor, gz_wind)
        ws = (wz[a:b], noise[a:b], cursor[a:b], turb[a:b])
        lg = (l0[:, a:b], l1[:, a:b], l2[:, a:b], l3[:, a:b], l4[:, a:b], l5[:, a:b],
              l6[:, a:b], l7[:, a:b], l8[:, a:b], l9[:, a:b], l10[:, a:b])
        steps, i, j, w = _run_kernel(n_steps, step0, t0, dt, x[a:b], thr[a:b], defl[a:b],
                                     rpm[a:b], oot[a:b], cmd_t[a:b], cmd_s[a:b], fault[a:b],
                                     rb, eng, mom_per, var[a:b], act, tables, w_mean, w_diff,
                                     rho0_inv, origin_alt, ground, wp, ws,
                                     _scratch(b - a, thr.shape[1], ground[0].shape[0]), lg,
                                     row0)
        result[c, 0] = steps
        result[c, 1] = i + a if i >= 0 else -1
        result[c, 2] = j
        result[c, 3] = w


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
# The serial kernel's arguments that stay the same from call to call (the simulator's state
# arrays, updated in place, its parameters, the database, the scratch, the current log
# block), held once on the compiled side: a call then unboxes one object (~0.2 us) where the
# ~60 arrays and scalars of ``_run_kernel``'s nested tuples took ~3 us, and allocates nothing.
KERNEL_ARGS = ("t0", "dt", "x", "thr", "defl", "rpm", "oot", "cmd_t", "cmd_s", "fault", "rb",
               "eng", "mom_per", "var", "act", "tables", "w_mean", "w_diff", "rho0_inv",
               "origin_alt", "ground", "wind_p", "wind_s", "scratch", "logs")


@structref.register
class KernelArgsType(types.StructRef):
    """numba type of ``KernelArgs`` (fields: ``KERNEL_ARGS``, types from the values)."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class KernelArgs(structref.StructRefProxy):
    """``_run_kernel``'s arguments after (n_steps, step0), without ``row0``, held by
    reference (the arrays are shared with the caller, not copied): build with
    ``make_kernel_args``, point at a log block with ``set_kernel_logs``, run with
    ``run_kernel_args``."""


structref.define_proxy(KernelArgs, KernelArgsType, list(KERNEL_ARGS))


@nb.njit(cache=True)
def make_kernel_args(t0, dt, x, thr, defl, rpm, oot, cmd_t, cmd_s, fault, rb, eng, mom_per,
                     var, act, tables, w_mean, w_diff, rho0_inv, origin_alt, ground, wind_p,
                     wind_s, logs):
    """A ``KernelArgs`` of these (``_run_kernel``'s arguments) with its own scratch."""
    scratch = _scratch(x.shape[0], thr.shape[1], ground[0].shape[0])
    return KernelArgs(t0, dt, x, thr, defl, rpm, oot, cmd_t, cmd_s, fault, rb, eng, mom_per,
                      var, act, tables, w_mean, w_diff, rho0_inv, origin_alt, ground, wind_p,
                      wind_s, scratch, logs)


@nb.njit(cache=True)
def set_kernel_logs(args, logs):
    """Log rows of later ``run_kernel_args`` calls go to the block ``logs`` (an empty block
    turns recording off)."""
    args.logs = logs


@nb.njit(cache=True)
def run_kernel_args(n_steps, step0, args, row0):
    """``_run_kernel(n_steps, step0, <args>, row0)``: same arithmetic, same results."""
    a = args
    return _run_kernel(n_steps, step0, a.t0, a.dt, a.x, a.thr, a.defl, a.rpm, a.oot, a.cmd_t,
                       a.cmd_s, a.fault, a.rb, a.eng, a.mom_per, a.var, a.act, a.tables,
                       a.w_mean, a.w_diff, a.rho0_inv, a.origin_alt, a.ground, a.wind_p,
                       a.wind_s, a.scratch, a.logs, row0)


@nb.njit(cache=True)
def _throttle_mix(thr, w_mean, w_diff, th, td):
    """The lookup's mean and differential throttle (N,) of the effective throttles ``thr``
    (N, n_prop), as the step forms them."""
    for i in range(thr.shape[0]):
        a = b = 0.0
        for j in range(thr.shape[1]):
            a += w_mean[j] * thr[i, j]
            b += w_diff[j] * thr[i, j]
        th[i], td[i] = a, b


@nb.njit(cache=True)
def stage_derivative(args, xs, wind, thr, defl, var):
    """d(state)/dt (M, 13) of the state rows ``xs`` (M, 13) by the step's own stage
    evaluation (``_stage_loads``: air data, one lookup, ground, rotor momentum, variation
    and CG offset, rigid body), with the parameters, database and ground of ``args`` (a
    ``KernelArgs``; its state arrays are not read) and, per row, the wind ``wind`` (M, 3)
    NED m/s held, effective throttle ``thr`` (M, n_prop) after the lag, deflections
    ``defl`` (M, n_surf) rad and variation ``var`` (M, 5) (a row of ``Simulator.variation``).
    Returns (derivative, rpm (M, n_prop), out-of-table lookups (M,))."""
    n, n_prop = xs.shape[0], thr.shape[1]
    scr, _, lk, s1, _, _, _, _, _ = _scratch(n, n_prop, args.ground[0].shape[0])
    th, td = s1[7], s1[8]
    _throttle_mix(thr, args.w_mean, args.w_diff, th, td)
    rpm, oot, k = np.empty((n, n_prop)), np.zeros(n, np.int64), np.empty((n, STATE_SIZE))
    _stage_loads(xs, wind, th, td, defl, rpm, oot, args.origin_alt, args.rho0_inv, args.tables,
                 args.ground, args.mom_per, var, args.rb, scr, lk, k)
    return k, rpm, oot
