"""Aerodynamic database lookup: multilinear interpolation of forces, moments and derivatives.

``AeroTables.load(path)`` reads a database file (``docs/database_schema.md``); loads of N
vehicles (body FRD, about the CG) come from ``AeroTables.forces`` or the compiled kernels
``lookup_kernel[_into]`` (numba, callable from ``njit`` code, ``AeroTables.kernel_tables``
first) and ``lookup_kernel_parallel_into`` (all threads, for large batches).

Flight condition (docs/conventions.md): V signed so alpha, beta stay within +-90 deg, body relative
wind u = V cos a cos b, v = V sin b, w = V sin a cos b. Inverse used here: s = -1 if u < 0
else +1, V = s |(u, v, w)|, alpha = atan2(s w, |u|), beta = atan2(s v, hypot(u, w)); so u = 0
gives V >= 0 (alpha = +-90 deg if w != 0), and V = 0 gives alpha = beta = 0 (the stored loads
at V = 0 do not depend on the angles, so any choice is continuous; 0 is a node of both axes).

Per vehicle, with x = (V, alpha, beta, mean throttle) and e = (p, q, r, throttle_diff)::

    F = rho/rho0 * [ F0(x) + sum_k e_k dF_k(x) + sum_c I_c(x, delta_c) ]    (same for M)

F0 the viscous base, dF_k the rate derivatives, I_c the control increments; all multilinear
in x, I_c linear in the deflection between tabulated deflections and clamped at the extreme
ones. rho0 is the file's ``density_kgpm3``. Propeller rpm is interpolated and not scaled (the
table's sea-level rpm at that throttle); propeller power is scaled by rho/rho0 (absorbed power
~ rho n^3 D^5 at the tabulated rpm).

Regimes: V <= V_top (top of the low table, 70 ft/s) uses the low table, V > V_top the high
one. Both tables hold the V_top plane, but their grids on it may differ (alpha, beta or
throttle nodes of one grid only), so the two interpolate differently there; the difference
on the plane is blended out linearly over the high table's first speed cell (see
``_lookup_one``), which makes the lookup continuous across the plane everywhere.

Clamping: V (over both regimes), alpha, beta, throttle (within the selected regime) and each
deflection are clamped to the table's range; a vehicle with any clamped axis has its
``out_of_table`` counter incremented by one per call. A NaN axis value is clamped to the axis
minimum and counted. Rates and throttle_diff act through linear derivatives, unclamped.
"""

from __future__ import annotations

import math
import types
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numba as nb
import numpy as np
from numba import types as nb_types
from numba.experimental import structref

from aero.kernel_cache import JIT, JIT_INNER
from twing_sim.database.borrow import INNER, NO_NRT, field
from twing_sim.database.record_box import RecordBox
from twing_sim.database.simd import WIDTH, weighted_rows8, weighted_rows12, weighted_rows16
from twing_sim.database.structrefs import define_proxy

__all__ = ["FORMAT", "FORMAT_VERSION", "RATE_CASES", "AeroLoads", "AeroTables",
           "BodyAirInputs", "LookupInputs", "LookupPoint", "LookupScratch", "LookupTables",
           "TableGrid", "flight_condition", "lookup_kernel", "lookup_kernel_into",
           "lookup_kernel_parallel_into", "velocity_from_flight_condition"]

FORMAT = "twing-sim-aero-db"
FORMAT_VERSION = 1
RATE_CASES = ("p", "q", "r", "throttle_diff")
REGIMES = ("low", "high")
# Channel layout of the packed node array, per grid node (all float64, contiguous): [0:6] base
# force xyz, moment xyz; [6:30] rate case k at 6 + 6k (force xyz, moment xyz); [30:30+np] rpm,
# [30+np:30+2np] power; then control c, deflection j at 30 + 2np + 6 (c nd + j). The parts
# every lookup reads lead, and both bracketing deflections of a control are adjacent. Rows
# are padded with zeros to a multiple of 8 channels (the lookup reads the leading parts in
# whole 8-channel groups, a control's two deflections as their 12 channels) and start on
# 64-byte cache lines.
_C_PROP = 30
_CHUNKS = 64  # work items of the parallel kernels (a constant: keeps them disk-cacheable)
_COUNT_MAX = 48  # _locate counts nodes (no branches) on axes up to this length
PARALLEL_MIN_BATCH = 512  # AeroTables.forces uses all numba threads from this batch size on
_AXIS_UNITS = {"V": ("m/s", "m s-1"), "alpha": ("rad", "radian", "radians"),
               "beta": ("rad", "radian", "radians"), "throttle": ("1", "", "-")}
_VARS = ("force_viscous", "moment_viscous", "rate_dforce", "rate_dmoment", "control_dforce",
         "control_dmoment", "prop_rpm", "prop_power")


class AeroLoads(NamedTuple):
    """Loads of a batch of N vehicles (body FRD, about the CG)."""

    force_body_N: np.ndarray  # (N, 3)
    moment_body_Nm: np.ndarray  # (N, 3)
    rpm: np.ndarray  # (N, n_prop), rev/min, not density scaled
    power_W: np.ndarray  # (N, n_prop), scaled by rho/rho0
    out_of_table: np.ndarray  # (N,) int64: counter, +1 per call with any axis clamped


@nb.njit(**INNER)
def _flight_condition_one(u, v, w):
    s = -1.0 if u < 0.0 else 1.0
    speed = math.sqrt(u * u + v * v + w * w)  # V = 0: atan2(0, 0) = 0, so alpha = beta = 0
    return s * speed, math.atan2(s * w, abs(u)), math.atan2(s * v, math.hypot(u, w))


@nb.njit(**JIT)
def _flight_condition_batch(vel):
    n = vel.shape[0]
    out = np.empty((3, n))
    for i in range(n):
        out[0, i], out[1, i], out[2, i] = _flight_condition_one(vel[i, 0], vel[i, 1], vel[i, 2])
    return out


@nb.njit(**NO_NRT)
def _locate(x, axis):
    """(i0, i1, fraction, clamped) of x in the sorted axis; x clamped to the axis range.

    Inside the range i0 = the number of interior nodes <= x, counted without branches on
    axes of up to ``_COUNT_MAX`` nodes (a binary search's branches mispredict on scattered
    inputs and cost more there), by bisection on longer ones; both give the same i0."""
    n = axis.shape[0]
    if n == 1:
        return 0, 0, 0.0, x != axis[0]
    if not x > axis[0]:  # below, equal, or NaN
        return 0, 1, 0.0, not x == axis[0]
    if x >= axis[n - 1]:
        return n - 2, n - 1, 1.0, x > axis[n - 1]
    if n <= _COUNT_MAX:  # axis[lo] <= x < axis[lo + 1]
        lo = 0
        for j in range(1, n - 1):
            lo += axis[j] <= x
        hi = lo + 1
    else:
        lo, hi = 0, n - 1  # axis[lo] < x < axis[hi]
        while hi - lo > 1:
            mid = (lo + hi) >> 1
            lo, hi = (mid, hi) if axis[mid] <= x else (lo, mid)
    return lo, hi, (x - axis[lo]) / (axis[hi] - axis[lo]), False


class TableGrid(NamedTuple):
    """One regime's (V, alpha, beta, throttle) axes (m/s, rad, rad, 1) and the merged row of
    its first node."""

    V: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    throttle: np.ndarray
    first_row: int


@structref.register
class LookupTablesType(nb_types.StructRef):
    """numba type of ``LookupTables`` (fields: ``LOOKUP_TABLES_FIELDS``)."""

    def preprocess_fields(self, fields):
        return tuple((name, nb_types.unliteral(typ)) for name, typ in fields)


class LookupTables(structref.StructRefProxy):
    """The database as the compiled lookup takes it (``AeroTables.kernel_tables``): ``low``,
    ``high`` (``TableGrid``), ``rows`` (the packed node rows, low then high; layout at
    ``_C_PROP``), ``deflection_rad``, ``n_prop`` and the throttle mixing weights
    ``throttle_mean_weights``, ``throttle_diff_weights`` (mean throttle = sum w_mean
    throttle, throttle_diff = sum w_diff throttle). A structref: one reference however many
    arrays it holds (kernels take it at the cost of one pointer)."""


LOOKUP_TABLES_FIELDS = ("low", "high", "rows", "deflection_rad", "n_prop",
                        "throttle_mean_weights", "throttle_diff_weights")
define_proxy(LookupTables, LookupTablesType, list(LOOKUP_TABLES_FIELDS))


@nb.njit(**JIT)
def make_lookup_tables(low, high, rows, deflection_rad, n_prop, throttle_mean_weights,
                       throttle_diff_weights):
    """A ``LookupTables`` of these fields (the arrays shared, not copied). Compiled and cached:
    the proxy's own constructor, called from Python, compiles afresh in every process."""
    return LookupTables(low, high, rows, deflection_rad, n_prop, throttle_mean_weights,
                        throttle_diff_weights)


class TableView(NamedTuple):
    """``LookupTables``' arrays as a plain record (``table_view``), what the per-vehicle lookup
    (``_lookup_one``) reads: a structref's field reads need numba's reference counting, a
    tuple's do not, so the lookup of a vehicle compiles without any (``_nrt=False``)."""

    low: TableGrid
    high: TableGrid
    rows: np.ndarray
    deflection_rad: np.ndarray
    n_prop: int


@nb.njit(inline="always")
def table_view(tables):
    """The ``TableView`` of ``tables`` (a ``LookupTables``; the same arrays, not copies).
    Inlined into its callers, with or without reference counting (``borrow.field``)."""
    return TableView(field(tables, "low"), field(tables, "high"), field(tables, "rows"),
                     field(tables, "deflection_rad"), field(tables, "n_prop"))


class LookupPoint(NamedTuple):
    """One vehicle's lookup coordinates: V (m/s), alpha, beta (rad), mean throttle, body
    rates p, q, r (rad/s), throttle_diff, density ratio rho / rho0."""

    V: float
    alpha: float
    beta: float
    throttle: float
    p: float
    q: float
    r: float
    throttle_diff: float
    density_ratio: float


class LookupInputs(NamedTuple):
    """Batched lookup coordinates: the ``LookupPoint`` fields as (N,) arrays, and the
    deflections (N, n_controls) rad in the file's control order."""

    V: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    throttle: np.ndarray
    p: np.ndarray
    q: np.ndarray
    r: np.ndarray
    throttle_diff: np.ndarray
    density_ratio: np.ndarray
    deflection_rad: np.ndarray


class LookupScratch(NamedTuple):
    """``_lookup_one``'s scratch (``lookup_scratch``): the 16 cell corners (merged rows) and
    their weights, the 6 loads then the channel sums (``_accumulate``)."""

    nodes: np.ndarray
    weights: np.ndarray
    sums: np.ndarray


class BodyAirInputs(NamedTuple):
    """``AeroTables.forces``' inputs: body air velocity (N, 3), rates (N, 3), throttle per
    engine (N, n_prop), deflections (N, n_controls), density ratio (1,) or (N,)."""

    velocity_body_mps: np.ndarray
    omega_body_radps: np.ndarray
    throttle: np.ndarray
    deflection_rad: np.ndarray
    density_ratio: np.ndarray


@nb.njit(**INNER)
def _plane_cell(grid, pt):
    """The (alpha, beta, throttle) cell of ``pt`` in the regime ``grid``: ((ia0, ia1, fa, ib0,
    ib1, fb, it0, it1, ft), clamped), each axis as ``_locate`` gives it."""
    ia0, ia1, fa, c1 = _locate(pt.alpha, grid.alpha)
    ib0, ib1, fb, c2 = _locate(pt.beta, grid.beta)
    it0, it1, ft, c3 = _locate(pt.throttle, grid.throttle)
    return (ia0, ia1, fa, ib0, ib1, fb, it0, it1, ft), c1 or c2 or c3


@nb.njit(**INNER)
def _plane_corners(grid, iv, scale, cell, scr, k0):
    """Fill scr.nodes[k0:k0+8], scr.weights[k0:k0+8]: the corners of the (alpha, beta,
    throttle) cell ``cell`` (``_plane_cell``) on speed node ``iv`` of the regime ``grid``,
    each weight times ``scale``. Called with int64 ``iv`` and ``k0`` (``np.int64(8)``, not
    ``8``: numba compiles a function once more for each int literal it is called with)."""
    ia0, ia1, fa, ib0, ib1, fb, it0, it1, ft = cell
    nodes, weights, first_row = scr.nodes, scr.weights, grid.first_row
    na, nb_, nt = grid.alpha.shape[0], grid.beta.shape[0], grid.throttle.shape[0]
    k = k0
    for ja in range(2):
        ia, wa = (ia1, scale * fa) if ja else (ia0, scale * (1.0 - fa))
        for jb in range(2):
            ib, wb = (ib1, wa * fb) if jb else (ib0, wa * (1.0 - fb))
            for jt in range(2):
                nodes[k] = first_row + ((iv * na + ia) * nb_ + ib) * nt + (it1 if jt else it0)
                weights[k] = wb * ft if jt else wb * (1.0 - ft)
                k += 1


@nb.njit(**INNER)
def _corners(grid, pt, scr):
    """Fill scr.nodes[0:16], scr.weights[0:16] (the 4-D cell's corners of ``pt`` in the
    regime ``grid``; both speed planes share one located (alpha, beta, throttle) cell); True
    if any axis was clamped."""
    iv0, iv1, fv, c0 = _locate(pt.V, grid.V)
    cell, c1 = _plane_cell(grid, pt)
    _plane_corners(grid, iv0, 1.0 - fv, cell, scr, np.int64(0))  # int64: see _plane_corners
    _plane_corners(grid, iv1, fv, cell, scr, np.int64(8))
    return c0 or c1


def new_lookup_scratch(n_prop):
    """A ``LookupScratch`` for ``n_prop`` propellers. Plain Python that numba also compiles
    (``lookup_scratch``, for compiled callers): Python callers allocate without a compile."""
    channels = (_C_PROP + 2 * n_prop + WIDTH - 1) // WIDTH * WIDTH  # whole 8-channel groups
    return LookupScratch(np.empty(16, np.uint64), np.empty(16),
                         np.empty(6 + max(channels, 2 * WIDTH)))


#: ``new_lookup_scratch`` compiled (for compiled callers).
lookup_scratch = nb.njit(**JIT_INNER)(new_lookup_scratch)


@nb.njit(**INNER)
def _accumulate(data, defl_axis, n_prop, scr, pt, defl, rpm, power):
    """Loads at the 16 corners ``scr.nodes`` weighted by ``scr.weights``: scr.sums[0:6] force
    and moment, rpm/power (n_prop,); not density-scaled; ``defl`` (n_controls,) rad; the
    table's rows ``data``, deflection axis and propeller count (``TableView``'s: a call
    passes every array of a record word by word, the whole view would be ~75 words a vehicle
    and stage). True if a deflection was clamped.

    scr.sums[6:] holds the channel sums sum_k w_k row_k[c] over the 16 corners, 16 channels
    at a time (``simd.weighted_rows16``, ``weighted_rows8`` for a last 8; each channel's sum
    in corner order): the base, rate and propeller channels once, then per control the 12
    channels of its two bracketing deflections (``weighted_rows12``); the rates,
    throttle_diff and deflection fractions weight those sums afterwards, once instead of at
    every corner (the same multilinear value).
    """
    nodes, w, out = scr.nodes, scr.weights, scr.sums
    p, q, r, tdiff = pt.p, pt.q, pt.r, pt.throttle_diff
    clamped = False
    nd = defl_axis.shape[0]
    c_ctrl = _C_PROP + 2 * n_prop
    acc = out[6:]
    c0 = 0  # the base, rate and propeller channels: 16 at a time, then 8
    while c0 + WIDTH < c_ctrl:
        weighted_rows16(data, nodes, w, c0, acc, c0)  # pyright: ignore[reportCallIssue]
        c0 += 2 * WIDTH
    if c0 < c_ctrl:
        weighted_rows8(data, nodes, w, c0, acc, c0)  # pyright: ignore[reportCallIssue]
    f0 = acc[0] + p * acc[6] + q * acc[12] + r * acc[18] + tdiff * acc[24]
    f1 = acc[1] + p * acc[7] + q * acc[13] + r * acc[19] + tdiff * acc[25]
    f2 = acc[2] + p * acc[8] + q * acc[14] + r * acc[20] + tdiff * acc[26]
    m0 = acc[3] + p * acc[9] + q * acc[15] + r * acc[21] + tdiff * acc[27]
    m1 = acc[4] + p * acc[10] + q * acc[16] + r * acc[22] + tdiff * acc[28]
    m2 = acc[5] + p * acc[11] + q * acc[17] + r * acc[23] + tdiff * acc[29]
    for j in range(n_prop):
        rpm[j] = acc[_C_PROP + j]
        power[j] = acc[_C_PROP + n_prop + j]
    for ci in range(defl.shape[0]):
        j0, j1, fd, cd = _locate(defl[ci], defl_axis)  # j1 = j0 + 1: both in 12 channels
        clamped |= cd
        o = c_ctrl + 6 * (ci * nd + j0)
        weighted_rows12(data, nodes, w, o, acc, 0)  # pyright: ignore[reportCallIssue]
        a = 1.0 - fd
        f0 += a * acc[0] + fd * acc[6]
        f1 += a * acc[1] + fd * acc[7]
        f2 += a * acc[2] + fd * acc[8]
        m0 += a * acc[3] + fd * acc[9]
        m1 += a * acc[4] + fd * acc[10]
        m2 += a * acc[5] + fd * acc[11]
    out[0], out[1], out[2], out[3], out[4], out[5] = f0, f1, f2, m0, m1, m2
    return clamped


@nb.njit(**INNER)
def _lookup_one(tables, i, pt, defl, out, scr):
    """Loads of one vehicle at ``pt`` (a ``LookupPoint``) with deflections ``defl[i]`` into
    row i of ``out`` (an ``AeroLoads``; its counter is not touched); True if any axis was
    clamped. ``tables`` a ``TableView`` (``table_view``), ``scr`` a ``LookupScratch``.

    In the high table's first speed cell (V_top, V_high[1]) the difference between the two
    tables on the shared plane V_top is blended out linearly: value = high(V) + (1 - s)
    (low(V_top) - high(V_top)), s = (V - V_top) / (V_high[1] - V_top), which is
    s high(V_high[1]) + (1 - s) low(V_top) (high(V) is linear in V there with fraction s):
    one 16-corner sum over the low table's top plane and the high table's second plane. The
    lookup is continuous across the regime plane for every alpha, beta and throttle, even
    where the two grids have different nodes on it.
    """
    low, high, n_prop = tables.low, tables.high, tables.n_prop
    force, moment, rpm, power = out.force_body_N, out.moment_body_Nm, out.rpm, out.power_W
    V, ratio = pt.V, pt.density_ratio
    vl, vh = low.V, high.V
    v_top = vl[vl.shape[0] - 1]
    if V <= v_top or V != V:
        clamped = _corners(low, pt, scr)
    elif vh.shape[0] > 1 and V < vh[1]:
        s = (V - v_top) / (vh[1] - v_top)
        cell_low, _ = _plane_cell(low, pt)
        cell_high, clamped = _plane_cell(high, pt)
        _plane_corners(low, vl.shape[0] - 1, 1.0 - s, cell_low, scr, np.int64(0))
        _plane_corners(high, np.int64(1), s, cell_high, scr, np.int64(8))  # speed node 1
    else:
        clamped = _corners(high, pt, scr)
    clamped |= _accumulate(tables.rows, tables.deflection_rad, n_prop, scr, pt, defl[i],
                           rpm[i], power[i])
    sums = scr.sums
    force[i, 0], force[i, 1], force[i, 2] = ratio * sums[0], ratio * sums[1], ratio * sums[2]
    moment[i, 0], moment[i, 1], moment[i, 2] = ratio * sums[3], ratio * sums[4], ratio * sums[5]
    for j in range(n_prop):
        power[i, j] *= ratio
    return clamped


@nb.njit(**INNER)
def _point(inputs, i):
    """The ``LookupPoint`` of row i of ``inputs`` (a ``LookupInputs``)."""
    return LookupPoint(inputs.V[i], inputs.alpha[i], inputs.beta[i], inputs.throttle[i],
                       inputs.p[i], inputs.q[i], inputs.r[i], inputs.throttle_diff[i],
                       inputs.density_ratio[i])


@nb.njit(**JIT_INNER)
def _lookup_range(tables, inputs, out, start, stop):
    _lookup_rows(table_view(tables), inputs, out, lookup_scratch(tables.n_prop), start, stop)


@nb.njit(**INNER)
def _lookup_rows(tables, inputs, out, scr, start, stop):
    """Rows start..stop-1 of the batched lookup (``tables`` a ``TableView``): compiled
    without reference counting, like the simulator's step (``twing_sim.sim.kernel``)."""
    for i in range(start, stop):
        if _lookup_one(tables, i, _point(inputs, i), inputs.deflection_rad, out, scr):
            out.out_of_table[i] += 1


@nb.njit(**JIT)
def lookup_kernel_into(tables, inputs, out):
    """Compiled batched lookup writing into preallocated outputs (one thread).

    tables: ``AeroTables.kernel_tables``; inputs: a ``LookupInputs`` of N vehicles; out: an
    ``AeroLoads`` (force, moment (N, 3); rpm, power (N, n_prop); out_of_table (N,) int64,
    incremented where any axis was clamped).
    """
    _lookup_range(tables, inputs, out, np.int64(0), inputs.V.shape[0])


@nb.njit(**JIT, parallel=True)
def lookup_kernel_parallel_into(tables, inputs, out):
    """As ``lookup_kernel_into`` on all numba threads (same results, bit for bit); for large
    batches called from Python or serial compiled code (not from inside another prange)."""
    n = inputs.V.shape[0]
    chunks = min(n, _CHUNKS)
    box = RecordBox(tables)  # the nested record passes into the parallel loop boxed
    for c in nb.prange(chunks):
        _lookup_range(box.value, inputs, out, c * n // chunks, (c + 1) * n // chunks)


@nb.njit(**JIT)
def lookup_kernel(tables, inputs, out_of_table):
    """As ``lookup_kernel_into`` into new arrays; returns (force (N, 3), moment (N, 3), rpm,
    power) and increments ``out_of_table`` (N,) int64."""
    n = inputs.V.shape[0]
    out = AeroLoads(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, tables.n_prop)),
                    np.empty((n, tables.n_prop)), out_of_table)
    lookup_kernel_into(tables, inputs, out)
    return out.force_body_N, out.moment_body_Nm, out.rpm, out.power_W


@nb.njit(**JIT)
def _forces_range(tables, body, out, scr, start, stop):
    """Rows start..stop-1 of ``AeroTables.forces`` on the scratch ``scr``
    (``new_lookup_scratch``)."""
    _forces_rows(table_view(tables), tables.throttle_mean_weights, tables.throttle_diff_weights,
                 body, out, scr, start, stop)


@nb.njit(**INNER)
def throttle_mix_row(throttle, i, w_mean, w_diff):
    """The lookup's mean and differential (starboard - port) throttle of row i of the
    throttles ``throttle`` (N, n_prop), by the tables' weights (n_prop,)
    (``LookupTables.throttle_mean_weights``, ``throttle_diff_weights``)."""
    th = td = 0.0
    for j in range(throttle.shape[1]):
        th += w_mean[j] * throttle[i, j]
        td += w_diff[j] * throttle[i, j]
    return th, td


@nb.njit(**INNER)
def _forces_rows(view, w_mean, w_diff, body, out, scr, start, stop):
    """Rows start..stop-1 of ``AeroTables.forces`` (``view`` a ``TableView``, the throttle
    mixing weights ``w_mean``, ``w_diff``), without reference counting."""
    vel, omega, throttle, ratio = body.velocity_body_mps, body.omega_body_radps, \
        body.throttle, body.density_ratio
    for i in range(start, stop):
        V, al, be = _flight_condition_one(vel[i, 0], vel[i, 1], vel[i, 2])
        th, td = throttle_mix_row(throttle, i, w_mean, w_diff)
        rho = ratio[0] if ratio.shape[0] == 1 else ratio[i]
        pt = LookupPoint(V, al, be, th, omega[i, 0], omega[i, 1], omega[i, 2], td, rho)
        if _lookup_one(view, i, pt, body.deflection_rad, out, scr):
            out.out_of_table[i] += 1


@nb.njit(**JIT, parallel=True)
def _forces_parallel(tables, body, out, start, stop):
    n = stop - start
    chunks = min(n, _CHUNKS)
    box = RecordBox(tables)
    for c in nb.prange(chunks):
        whole = box.value
        _forces_range(whole, body, out, lookup_scratch(whole.n_prop),
                      start + c * n // chunks, start + (c + 1) * n // chunks)


def flight_condition(velocity_body_mps):
    """(N, 3) body velocity through the air (u, v, w) -> signed (V, alpha, beta), each (N,)."""
    V, alpha, beta = _flight_condition_batch(_arg(velocity_body_mps, None, 3, "velocity_body_mps"))
    return V, alpha, beta


def velocity_from_flight_condition(V, alpha, beta):
    """Inverse of ``flight_condition``: (N,) V, alpha, beta -> (N, 3) (u, v, w)."""
    V, alpha, beta = (np.asarray(x, dtype=np.float64) for x in (V, alpha, beta))
    cb = np.cos(beta)
    return np.stack([V * np.cos(alpha) * cb, V * np.sin(beta), V * np.sin(alpha) * cb], -1)


def _ro(a):
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def _padded_rows(parts, line_bytes: int = 64) -> np.ndarray:
    """[(n_k, c)] -> one read-only (sum n_k, c') array of all parts' rows, zero-padded: c' is the
    multiple of 8 >= c (the lookup's 8-channel reads of the leading parts stay inside a row),
    the first row on a cache-line boundary (c' x 8 bytes is a whole number of lines: so are
    all rows)."""
    c = parts[0].shape[1]
    n = sum(part.shape[0] for part in parts)
    width = (c + WIDTH - 1) // WIDTH * WIDTH
    buf = np.zeros(n * width + line_bytes // 8)
    skip = (-buf.ctypes.data % line_bytes) // 8
    rows = buf[skip:skip + n * width].reshape(n, width)
    rows[:, :c] = np.concatenate(parts)
    rows.flags.writeable = False
    return rows


@dataclass(frozen=True, eq=False, repr=False)
class AeroTables:
    """An aerodynamic database in memory, packed for the compiled lookup.

    ``axes[regime]`` holds the (V, alpha, beta, throttle) axes (m/s, rad, rad, 1);
    ``data[regime]`` the packed node array (n_nodes, n_channels + padding) described at
    ``_C_PROP`` (both regimes are views of one array: low rows, then high rows);
    ``kernel_tables`` is the ``LookupTables`` record the kernels take (rows = the low rows,
    then the high ones).
    """

    controls: tuple[str, ...]
    propellers: tuple[str, ...]
    propeller_y_m: np.ndarray
    deflection_rad: np.ndarray
    axes: Mapping[str, tuple[np.ndarray, ...]]
    data: Mapping[str, np.ndarray]
    density_kgpm3: float
    attrs: Mapping[str, object]
    kernel_tables: LookupTables
    throttle_mean_weights: np.ndarray  # (n_prop,): mean throttle = w . throttle
    throttle_diff_weights: np.ndarray  # (n_prop,): throttle_diff = w . throttle

    @property
    def V_top_low_mps(self) -> float:
        """Top speed of the low regime (the plane shared by both regimes)."""
        return float(self.axes["low"][0][-1])

    @classmethod
    def load(cls, path) -> AeroTables:
        """Read and validate a database file (NetCDF4, through h5netcdf by
        ``aero.netcdf.read_netcdf``: the same values as xarray reads, without its ~2 s import)."""
        from aero.netcdf import read_netcdf

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"aero database {path} does not exist")
        try:
            stored = read_netcdf(path)
        except Exception as exc:
            raise ValueError(f"{path}: not a readable NetCDF aero database ({exc})") from exc
        return cls.from_stored(stored, source=str(path))

    @classmethod
    def from_dataset(cls, ds, source="<dataset>") -> AeroTables:
        """Build from an ``xarray.Dataset`` in the database schema (see ``load``)."""
        from aero.netcdf import StoredFile

        return cls.from_stored(StoredFile.from_dataset(ds), source)

    @classmethod
    def from_stored(cls, ds, source="<dataset>") -> AeroTables:
        """Build from an ``aero.netcdf.StoredFile`` in the database schema (see ``load``)."""

        def check(ok, msg):
            if not ok:
                raise ValueError(f"{source}: {msg} (see docs/database_schema.md)")

        at = ds.attrs
        check(at.get("format") == FORMAT, f"format = {at.get('format')!r}, expected {FORMAT!r}")
        check(str(at.get("format_version")) == str(FORMAT_VERSION),
              f"format_version = {at.get('format_version')!r}, supported: {FORMAT_VERSION}")
        rho0 = float(at.get("density_kgpm3", "nan"))
        check(rho0 > 0.0, f"density_kgpm3 = {at.get('density_kgpm3')!r} must be > 0")
        need = ["control", "propeller", "propeller_y_m", "deflection", "rate_case", "axis"]
        need += [f"{v}_{reg}" for reg in REGIMES for v in (*_AXIS_UNITS, *_VARS)]
        missing = [n for n in need if n not in ds.variables]
        check(not missing, f"missing variables {missing}")
        check([str(a) for a in ds["axis"].values] == ["x", "y", "z"], "axis must be x, y, z")
        check(set(RATE_CASES) <= {str(c) for c in ds["rate_case"].values},
              f"rate_case must hold {list(RATE_CASES)}")
        controls = tuple(str(c) for c in ds["control"].values)
        props = tuple(str(c) for c in ds["propeller"].values)
        prop_y = np.asarray(ds["propeller_y_m"].values, dtype=np.float64).reshape(-1)
        check(prop_y.shape == (len(props),) and np.all(np.isfinite(prop_y)),
              f"propeller_y_m must be finite, one per propeller, got {prop_y}")
        defl = np.asarray(ds["deflection"].values, dtype=np.float64).reshape(-1)
        check(defl.size >= 2 and np.all(np.diff(defl) > 0) and np.any(defl == 0.0)
              and np.all(np.abs(defl) <= np.pi / 2),
              f"deflection must be >= 2 increasing values in rad including 0, got {defl}")
        axes, data = {}, {}
        for reg in REGIMES:
            ax = []
            for a, units in _AXIS_UNITS.items():
                name = f"{a}_{reg}"
                u = ds[name].attrs.get("units")
                check(u is None or str(u) in units, f"{name} units {u!r}, expected {units}")
                x = np.array(ds[name].values, dtype=np.float64).reshape(-1)
                check(x.size > 0 and np.all(np.isfinite(x)) and np.all(np.diff(x) > 0),
                      f"{name} must be finite and strictly increasing, got {x}")
                check(a not in ("alpha", "beta") or np.all(np.abs(x) <= np.pi / 2 + 1e-9),
                      f"{name} must be in rad within +-pi/2, got {x}")
                ax.append(x)
            axes[reg] = ax
            data[reg] = cls._pack(ds, reg, check)
        v_lo, v_hi = axes["low"][0], axes["high"][0]
        check(abs(v_hi[0] - v_lo[-1]) <= 1e-6,
              f"V_high starts at {v_hi[0]} m/s, not at the top of V_low {v_lo[-1]} m/s")
        v_hi[0] = v_lo[-1]  # snap the shared plane (< 1 um/s) so no gap counts as clamped
        axes = {reg: tuple(_ro(x) for x in ax) for reg, ax in axes.items()}
        w_mean = np.full(len(props), 1.0 / max(len(props), 1))
        stbd, port = prop_y > 0.0, prop_y < 0.0
        w_diff = np.zeros(len(props))
        if stbd.any() and port.any():
            w_diff[stbd], w_diff[port] = 1.0 / stbd.sum(), -1.0 / port.sum()
        defl = _ro(defl)
        rows = _padded_rows([data["low"], data["high"]])  # the kernels read this one array
        first_high = data["low"].shape[0]
        data = {"low": rows[:first_high], "high": rows[first_high:]}
        fields: dict[str, Any] = dict(
            low=TableGrid._make((*axes["low"], 0)),
            high=TableGrid._make((*axes["high"], first_high)),
            rows=rows, deflection_rad=defl, n_prop=len(props),
            throttle_mean_weights=_ro(w_mean), throttle_diff_weights=_ro(w_diff))
        tables = make_lookup_tables(*(fields[name] for name in LOOKUP_TABLES_FIELDS))
        attrs = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in at.items()}
        mp = types.MappingProxyType
        return cls(controls, props, _ro(prop_y), defl, mp(axes), mp(data), rho0, mp(attrs),
                   tables, fields["throttle_mean_weights"], fields["throttle_diff_weights"])

    @staticmethod
    def _pack(ds, reg, check):
        """Stored variables of one regime -> (n_nodes, n_channels), layout at ``_C_PROP``."""
        grid = tuple(f"{a}_{reg}" for a in _AXIS_UNITS)
        cases = [str(c) for c in ds["rate_case"].values]

        def get(name, lead, comp=("axis",)):  # -> (*grid, *lead, *comp) flattened after grid
            var = ds[f"{name}_{reg}"]
            dims = (*grid, *lead, *comp)
            check(set(var.dims) == set(dims), f"{name}_{reg} dims {var.dims}, expected {dims}")
            pick = {"rate_case": [cases.index(c) for c in RATE_CASES]} if "rate_case" in lead \
                else None
            arr = np.asarray(var.ordered(dims, pick), dtype=np.float64)
            check(np.all(np.isfinite(arr)), f"{name}_{reg} holds NaN or Inf")
            return arr.reshape(*arr.shape[:4], -1, 3 if comp else 1)

        def loads(kind, lead):  # force and moment side by side: (*grid, k, 6)
            return np.concatenate([get(f"{kind[0]}force{kind[1]}", lead),
                                   get(f"{kind[0]}moment{kind[1]}", lead)], -1)

        parts = [loads(("", "_viscous"), ()), loads(("rate_d", ""), ("rate_case",)),
                 get("prop_rpm", ("propeller",), ()), get("prop_power", ("propeller",), ()),
                 loads(("control_d", ""), ("control", "deflection"))]
        packed = np.concatenate([x.reshape(*x.shape[:4], -1) for x in parts], -1)
        return packed.reshape(-1, packed.shape[-1])

    def forces(self, velocity_body_mps, omega_body_radps, throttle, deflection_rad,
               density_kgpm3=1.225, out_of_table=None) -> AeroLoads:
        """Loads of N vehicles.

        velocity_body_mps (N, 3): body velocity through the air (u, v, w); omega_body_radps
        (N, 3): p, q, r; throttle (N, n_prop) per engine: the lookup uses their mean and
        throttle_diff = mean(starboard) - mean(port) (propellers split by the sign of
        ``propeller_y_m``; for the twin throttle[stbd] - throttle[port]); deflection_rad
        (N, n_controls) in ``controls`` order; density_kgpm3 scalar or (N,). 1-D inputs are
        one vehicle (N = 1). out_of_table: an (N,) int64 counter to increment in place (a
        new zero counter if None), returned in the result.
        """
        vel = _arg(velocity_body_mps, None, 3, "velocity_body_mps")
        n = vel.shape[0]
        om = _arg(omega_body_radps, n, 3, "omega_body_radps")
        th = _arg(throttle, n, len(self.propellers), "throttle")
        de = _arg(deflection_rad, n, len(self.controls), "deflection_rad")
        ratio = np.ascontiguousarray(density_kgpm3, dtype=np.float64).reshape(-1)
        if ratio.shape[0] not in (1, n):
            raise ValueError(f"density_kgpm3 must be a scalar or ({n},), got {ratio.shape}")
        if out_of_table is None:
            out_of_table = np.zeros(n, np.int64)
        elif out_of_table.shape != (n,) or out_of_table.dtype != np.int64:
            raise ValueError(f"out_of_table must be an ({n},) int64 array")
        n_prop = len(self.propellers)
        out = AeroLoads(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, n_prop)),
                        np.empty((n, n_prop)), out_of_table)
        body = BodyAirInputs(vel, om, th, de, ratio / self.density_kgpm3)
        if n >= PARALLEL_MIN_BATCH:
            _forces_parallel(self.kernel_tables, body, out, 0, n)
        else:  # the scratch allocated here: no compile of its allocation on this path
            _forces_range(self.kernel_tables, body, out, new_lookup_scratch(n_prop), 0, n)
        return out


def _arg(x, n, k, name):
    """x as a C-contiguous float64 (n, k) array; a 1-D (k,) array is one vehicle."""
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim == 1 and a.shape[0] == k:
        a = a.reshape(1, k)
    if a.ndim != 2 or a.shape[1] != k or (n is not None and a.shape[0] != n):
        raise ValueError(f"{name} must be ({'N' if n is None else n}, {k}), got {a.shape}")
    return a
