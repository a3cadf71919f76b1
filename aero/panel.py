"""Fixed-wake vortex-ring panel method (paper Sec. III; Katz & Plotkin, Low-Speed
Aerodynamics, 2nd ed., Sec. 12.3).

Each panel of ``aero.mesh.Mesh`` carries a vortex ring; the last ring of every chordwise strip
is a horseshoe whose two legs leave its rear corners for infinity along the strip's wake
direction -- parallel to the chord inside the slipstream zones and to the local freestream
outside (``wake_directions``). Biot-Savart segments are regularised with a vortex core
(``CORE_FRACTION`` of the smallest panel dimension). Neighbouring rings share their edges,
so every segment is evaluated once per point (``segment_table``) and the rings summed from
them. The influence matrix of the control points is built by a compiled kernel (no Python
loop over panels); only the columns of the rings with a wake depend on the wake direction,
so the rest is factored once per mesh (``MeshInfluence``) and each wake geometry adds a
small Schur complement (``PanelSystem``, block elimination); every load case is then a
right-hand side.

Boundary condition: no flow through the panel at its control point,
(V_onset + V_induced) . n = 0. A control deflection delta rotates the panel normal about the
hinge axis h, n' = n cos(delta) + (h x n) sin(delta) (the onset flow is rotated, the panels
do not move). Loads: Kutta-Joukowski F = rho Gamma_b (V_local x l) on each panel's leading
(bound) segment, Gamma_b = Gamma_i - Gamma_upstream, V_local the full local velocity at the
segment midpoint (onset: freestream + rates + slipstream, plus induced).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np
import scipy.linalg

from aero.kernel_cache import JIT
from aero.mesh import Mesh
from aero.vec import cross

#: Vortex-core radius as a fraction of the smallest panel chord or span.
CORE_FRACTION = 0.05
_FOUR_PI = 4.0 * math.pi


@dataclass(frozen=True, eq=False)
class SegmentTable:
    """The mesh's vortex segments, each stored once (neighbouring rings share their edges).

    ``seg_a``/``seg_b`` (S, 3) finite segments with ``seg_core2`` (S,) squared core radii;
    ``leg_p``/``leg_d`` (L, 3) semi-infinite legs (start point, unit direction), ``leg_core2``;
    ``ring_seg`` (P, 4) indices of each ring's segments (-1: none) with orientation signs
    ``ring_sign``; ``ring_leg`` (P, 2) and ``ring_leg_sign`` for the horseshoe legs. A shared
    segment takes the smaller core of the rings that share it.
    """

    seg_a: np.ndarray
    seg_b: np.ndarray
    seg_core2: np.ndarray
    leg_p: np.ndarray
    leg_d: np.ndarray
    leg_core2: np.ndarray
    ring_seg: np.ndarray
    ring_sign: np.ndarray
    ring_leg: np.ndarray
    ring_leg_sign: np.ndarray


def _dedupe(keys: np.ndarray):
    """Unique rows of an integer key array: (index of first occurrence, inverse), rows in
    lexicographic order (a stable lexsort, so "first" is the lowest index)."""
    order = np.lexsort(keys.T[::-1])
    srt = keys[order]
    new = np.r_[True, np.any(srt[1:] != srt[:-1], axis=1)]
    group = np.cumsum(new) - 1
    inverse = np.empty(keys.shape[0], dtype=np.int64)
    inverse[order] = group
    return order[new], inverse


@dataclass(frozen=True, eq=False)
class RingSegments:
    """The finite part of a ``SegmentTable``: it depends on the mesh alone (not on the wake
    direction), so the systems of one mesh share it (``MeshInfluence``). ``core`` (P,) is
    ``panel_core_radius(mesh)``."""

    core: np.ndarray
    seg_a: np.ndarray
    seg_b: np.ndarray
    seg_core2: np.ndarray
    ring_seg: np.ndarray
    ring_sign: np.ndarray


def _nm(x: np.ndarray) -> np.ndarray:
    """Integer nanometre coordinates, for matching shared end points exactly."""
    return np.round(x * 1e9).astype(np.int64)


def ring_segments(mesh: Mesh, core: np.ndarray | None = None) -> RingSegments:
    """Each finite vortex segment of the mesh once, with the rings' incidence."""
    core = panel_core_radius(mesh) if core is None else core
    ring = mesh.ring_m
    n = ring.shape[0]
    corner = [(0, 1), (1, 2), (2, 3), (3, 0)]  # A->B, B->C, C->D, D->A
    starts = np.concatenate([ring[:, i] for i, _ in corner])
    ends = np.concatenate([ring[:, j] for _, j in corner])
    owner = np.tile(np.arange(n), 4)
    slot = np.repeat(np.arange(4), n)
    keep = ~((slot == 2) & np.tile(mesh.trailing, 4))  # a horseshoe has no C->D segment
    starts, ends, owner, slot = starts[keep], ends[keep], owner[keep], slot[keep]
    ks, ke = _nm(starts), _nm(ends)
    forward = np.all(ks == ke, axis=1) | _lexless(ks, ke)
    lo = np.where(forward[:, None], ks, ke)
    hi = np.where(forward[:, None], ke, ks)
    first, inv = _dedupe(np.concatenate([lo, hi], 1))
    seg_a = np.where(forward[:, None], starts, ends)[first]
    seg_b = np.where(forward[:, None], ends, starts)[first]
    seg_core2 = np.full(first.size, np.inf)
    np.minimum.at(seg_core2, inv, core[owner] ** 2)
    ring_seg = -np.ones((n, 4), dtype=np.int64)
    ring_sign = np.zeros((n, 4))
    ring_seg[owner, slot] = inv
    ring_sign[owner, slot] = np.where(forward, 1.0, -1.0)
    return RingSegments(core, seg_a, seg_b, seg_core2, ring_seg, ring_sign)


def segment_table(mesh: Mesh, wake_dir: np.ndarray, core: np.ndarray,
                  rings: RingSegments | None = None) -> SegmentTable:
    """Each vortex segment of the mesh once, with the rings' incidence (see ``SegmentTable``);
    ``rings``: the mesh's ``ring_segments`` when already made (same ``core``)."""
    rings = ring_segments(mesh, core) if rings is None else rings
    ring = mesh.ring_m
    n = ring.shape[0]
    # horseshoe legs: from C (+) and from D (-), along the ring's wake direction
    te = np.flatnonzero(mesh.trailing)
    pts = np.concatenate([ring[te, 2], ring[te, 3]])
    dirs = np.concatenate([wake_dir[te], wake_dir[te]])
    first_l, inv_l = _dedupe(np.concatenate([_nm(pts), _nm(dirs)], 1))
    leg_core2 = np.full(first_l.size, np.inf)
    np.minimum.at(leg_core2, inv_l, np.concatenate([core[te], core[te]]) ** 2)
    ring_leg = -np.ones((n, 2), dtype=np.int64)
    ring_leg_sign = np.zeros((n, 2))
    ring_leg[te, 0], ring_leg[te, 1] = inv_l[:te.size], inv_l[te.size:]
    ring_leg_sign[te, 0], ring_leg_sign[te, 1] = 1.0, -1.0
    return SegmentTable(rings.seg_a, rings.seg_b, rings.seg_core2, pts[first_l], dirs[first_l],
                        leg_core2, rings.ring_seg, rings.ring_sign, ring_leg, ring_leg_sign)


def _lexless(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise lexicographic a < b for integer (N, 3) arrays."""
    out = np.zeros(a.shape[0], dtype=bool)
    decided = np.zeros(a.shape[0], dtype=bool)
    for c in range(a.shape[1]):
        lt, gt = a[:, c] < b[:, c], a[:, c] > b[:, c]
        out |= ~decided & lt
        decided |= lt | gt
    return out


class Filaments(NamedTuple):
    """Vortex filaments as structure-of-arrays (F,) each: start point a, m, vector l and core
    term. A finite segment from a to b: l = b - a, ``core2`` = core^2 |l|^2 (m^4); a
    semi-infinite leg from a: l its unit direction, ``core2`` = core^2 (m^2)."""

    ax: np.ndarray
    ay: np.ndarray
    az: np.ndarray
    lx: np.ndarray
    ly: np.ndarray
    lz: np.ndarray
    core2: np.ndarray


class Filament(NamedTuple):
    """One row of ``Filaments`` (scalars)."""

    ax: float
    ay: float
    az: float
    lx: float
    ly: float
    lz: float
    core2: float


class Point(NamedTuple):
    """A field point, m (body axes)."""

    x: float
    y: float
    z: float


class RingTerms(NamedTuple):
    """The ``SegmentTable`` as the influence kernel takes it: the finite segments ``seg`` and
    legs ``leg`` (``Filaments``), and each ring's six terms: indices ``idx`` (P, 6) into
    [segments, legs, a zero slot] and weights ``wgt`` (P, 6) = orientation sign / 4 pi (0 for
    an unused slot)."""

    seg: Filaments
    leg: Filaments
    idx: np.ndarray
    wgt: np.ndarray


def _filaments(a, l_vec, core2) -> Filaments:
    """``Filaments`` of start points a (F, 3), vectors l (F, 3) and core terms (F,)."""
    c = np.ascontiguousarray
    return Filaments(c(a[:, 0]), c(a[:, 1]), c(a[:, 2]), c(l_vec[:, 0]), c(l_vec[:, 1]),
                     c(l_vec[:, 2]), c(core2))


def _packed(table: SegmentTable) -> RingTerms:
    """The table as the compiled kernels take it (``RingTerms``)."""
    a, b = table.seg_a, table.seg_b
    ln = b - a
    seg = _filaments(a, ln, table.seg_core2 * np.sum(ln * ln, axis=1))
    leg = _filaments(table.leg_p, table.leg_d, table.leg_core2)
    n_seg, zero = a.shape[0], a.shape[0] + table.leg_p.shape[0]
    idx = np.concatenate([table.ring_seg, np.where(table.ring_leg >= 0, table.ring_leg + n_seg,
                                                   -1)], axis=1)
    wgt = np.concatenate([table.ring_sign, table.ring_leg_sign], axis=1) / _FOUR_PI
    wgt = np.where(idx >= 0, wgt, 0.0)
    return RingTerms(seg, leg, np.where(idx >= 0, idx, zero), np.ascontiguousarray(wgt))


@nb.njit(**JIT, inline="always", fastmath=True)
def _segment_term(x, s):
    """4 pi x velocity at point x of the unit segment s (a ``Filament``) from a to a + l with
    squared core radius core2 / |l|^2: the vector c = l x (x - a) and the factor k, velocity
    = c k / 4 pi (Katz & Plotkin Eq. 10.115 with a core, written branch-free)."""
    lx, ly, lz, lc2 = s.lx, s.ly, s.lz, s.core2
    r0, r1, r2 = x.x - s.ax, x.y - s.ay, x.z - s.az
    q0, q1, q2 = r0 - lx, r1 - ly, r2 - lz  # x - b
    c0 = ly * r2 - lz * r1
    c1 = lz * r0 - lx * r2
    c2 = lx * r1 - ly * r0
    n1 = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    n2 = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    # l.(r/|r| - q/|q|) / (|c|^2 + lc2) with one division
    k = ((lx * r0 + ly * r1 + lz * r2) * n2 - (lx * q0 + ly * q1 + lz * q2) * n1) / max(
        n1 * n2 * (c0 * c0 + c1 * c1 + c2 * c2 + lc2), 1e-300)
    return c0, c1, c2, k * ((n1 >= 1e-12) * (n2 >= 1e-12))  # on an end point: nothing


@nb.njit(**JIT, inline="always", fastmath=True)
def _leg_term(x, s):
    """4 pi x velocity at point x of the unit semi-infinite leg s (a ``Filament``) from p = a
    along the unit d = l: c = d x (x - p), k = (1 + (x - p).d / |x - p|) / (|c|^2 + core^2)."""
    dx, dy, dz, core2 = s.lx, s.ly, s.lz, s.core2
    r0, r1, r2 = x.x - s.ax, x.y - s.ay, x.z - s.az
    c0 = dy * r2 - dz * r1
    c1 = dz * r0 - dx * r2
    c2 = dx * r1 - dy * r0
    nr = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    k = (1.0 + (r0 * dx + r1 * dy + r2 * dz) / max(nr, 1e-12)) / (
        c0 * c0 + c1 * c1 + c2 * c2 + core2)
    return c0, c1, c2, k * (nr >= 1e-12)


@nb.njit(**JIT, inline="always", fastmath=True)
def _term(is_leg, x, s):
    """``_leg_term`` or ``_segment_term`` at point x for the filament s."""
    if is_leg:
        return _leg_term(x, s)
    return _segment_term(x, s)


@nb.njit(**JIT, inline="always", fastmath=True)
def _along(c0, c1, c2, dl, d, ii):
    """c . (direction d of block point ii)."""
    return c0 * dl[d, 0, ii] + c1 * dl[d, 1, ii] + c2 * dl[d, 2, ii]


_BLOCK = 32  # points per block of the influence kernel (its buffers stay in cache)


class Block(NamedTuple):
    """One block of the influence kernel's points: coordinates x0, x1, x2 (n,), their
    directions ``dl`` (D, 3, _BLOCK) and the count n."""

    x0: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    dl: np.ndarray
    n: int


@nb.njit(**JIT, inline="always", fastmath=True)
def _fill_row(buf, s, is_leg, row, blk):
    """buf[:, s, :n]: the filament ``row`` (a leg or a segment: ``is_leg``, a constant at
    each call, so the loops have no branch) at the block's points, projected on their 1, 2
    or 3 directions (``buf.shape[0]``; a loop of its own for each count, which the compiler
    vectorises: a loop over the directions gave other last bits compiled in the process than
    loaded from numba's cache)."""
    x0, x1, x2, dl, n = blk.x0, blk.x1, blk.x2, blk.dl, blk.n
    n_dir = buf.shape[0]
    if n_dir == 1:
        for ii in range(n):
            c0, c1, c2, k = _term(is_leg, Point(x0[ii], x1[ii], x2[ii]), row)
            buf[0, s, ii] = k * _along(c0, c1, c2, dl, 0, ii)
    elif n_dir == 2:
        for ii in range(n):
            c0, c1, c2, k = _term(is_leg, Point(x0[ii], x1[ii], x2[ii]), row)
            buf[0, s, ii] = k * _along(c0, c1, c2, dl, 0, ii)
            buf[1, s, ii] = k * _along(c0, c1, c2, dl, 1, ii)
    else:
        for ii in range(n):
            c0, c1, c2, k = _term(is_leg, Point(x0[ii], x1[ii], x2[ii]), row)
            buf[0, s, ii] = k * _along(c0, c1, c2, dl, 0, ii)
            buf[1, s, ii] = k * _along(c0, c1, c2, dl, 1, ii)
            buf[2, s, ii] = k * _along(c0, c1, c2, dl, 2, ii)


@nb.njit(**JIT, parallel=True, fastmath=True)
def projected_influence(points, dirs, seg, leg, idx, wgt):
    """(P, D, M): the velocity induced by each unit ring (+ its wake) of a ``RingTerms``
    (``seg``, ``leg``, ``idx``, ``wgt``: its fields, as records may not nest in a parallel
    loop's inputs) at each of M points ``points`` (3, M), projected on D = 1, 2 or 3 unit
    directions per point, ``dirs`` (D, 3, M) (``ring_influence`` checks D) -- ring-major,
    i.e. the transpose of the influence matrix per direction.

    Blocks of points: every unique segment and leg is evaluated once per point, vectorised
    over the block (structure-of-arrays points) and projected in the same loop (each count
    of directions has a loop of its own, which the compiler vectorises); then each ring's
    row is the weighted sum of its six segment/leg rows (contiguous).
    """
    n_dir, m = dirs.shape[0], points.shape[1]
    n_seg, n_leg, n_ring = seg.ax.shape[0], leg.ax.shape[0], idx.shape[0]
    out = np.empty((n_ring, n_dir, m))
    for b in nb.prange((m + _BLOCK - 1) // _BLOCK):
        i0 = b * _BLOCK
        n = min(m, i0 + _BLOCK) - i0
        x0, x1, x2 = points[0, i0:i0 + n], points[1, i0:i0 + n], points[2, i0:i0 + n]
        buf = np.empty((n_dir, n_seg + n_leg + 1, _BLOCK))
        buf[:, n_seg + n_leg] = 0.0  # the slot of unused ring terms
        dl = np.empty((n_dir, 3, _BLOCK))  # this block's directions, contiguous
        for d in range(n_dir):
            for c in range(3):
                for ii in range(n):
                    dl[d, c, ii] = dirs[d, c, i0 + ii]
        for s in range(n_seg):  # the segments, then the legs: each loop branch-free
            _fill_row(buf, s, False, Filament(seg.ax[s], seg.ay[s], seg.az[s], seg.lx[s],
                                              seg.ly[s], seg.lz[s], seg.core2[s]),
                      Block(x0, x1, x2, dl, n))
        for t in range(n_leg):
            _fill_row(buf, n_seg + t, True, Filament(leg.ax[t], leg.ay[t], leg.az[t],
                                                     leg.lx[t], leg.ly[t], leg.lz[t],
                                                     leg.core2[t]),
                      Block(x0, x1, x2, dl, n))
        for d in range(n_dir):
            for j in range(n_ring):  # four segments and two legs (or the zero slot) a ring
                w0, w1, w2, w3, w4, w5 = wgt[j, 0], wgt[j, 1], wgt[j, 2], wgt[j, 3], wgt[j, 4], \
                    wgt[j, 5]
                b0, b1, b2 = buf[d, idx[j, 0]], buf[d, idx[j, 1]], buf[d, idx[j, 2]]
                b3, b4, b5 = buf[d, idx[j, 3]], buf[d, idx[j, 4]], buf[d, idx[j, 5]]
                row = out[j, d]
                for ii in range(n):
                    row[i0 + ii] = (w0 * b0[ii] + w1 * b1[ii] + w2 * b2[ii] + w3 * b3[ii]
                                    + w4 * b4[ii] + w5 * b5[ii])
    return out


def ring_influence(points, dirs, terms: RingTerms) -> np.ndarray:
    """``projected_influence`` of the rings ``terms`` at ``points`` (3, M) on ``dirs`` (D, 3,
    M), D = 1, 2 or 3 directions per point."""
    if not 1 <= dirs.shape[0] <= 3:
        raise ValueError(f"ring_influence: {dirs.shape[0]} directions per point; the kernel "
                         "projects on 1, 2 or 3")
    return projected_influence(points, dirs, terms.seg, terms.leg, terms.idx, terms.wgt)


def induced_velocity(system: PanelSystem, gamma, points_m) -> np.ndarray:
    """Velocity (K, M, 3), m/s, that the rings of ``system`` (with their horseshoe legs along
    its wake) of strengths ``gamma`` (K, P) induce at M field points ``points_m`` (M, 3): the
    Biot-Savart sum of ``projected_influence`` on the three body axes."""
    terms = system.terms
    pts = np.ascontiguousarray(np.atleast_2d(np.asarray(points_m, dtype=float)).T)
    m = pts.shape[1]
    dirs = np.ascontiguousarray(np.broadcast_to(np.eye(3)[:, :, None], (3, 3, m)))
    per_ring = ring_influence(pts, dirs, terms)  # (P, 3, M)
    return np.einsum("kp,pcm->kmc", np.atleast_2d(gamma), per_ring)


def wake_directions(mesh: Mesh, freestream_dir) -> np.ndarray:
    """Unit wake direction of every panel's horseshoe legs (P, 3).

    Inside the slipstream zones: the chord direction (LE -> TE). Outside: the direction of
    the air's velocity relative to the vehicle, ``freestream_dir`` (unit, or zero in still
    air, where the chord direction is used too). Flow coming from behind the trailing edge
    also falls back to the chord direction, so the wake never runs across the surface.
    """
    f = np.asarray(freestream_dir, dtype=float)
    chord = mesh.strip_chord_dir[mesh.strip]
    along = chord @ f
    use_free = (~mesh.strip_in_slipstream[mesh.strip]) & (np.linalg.norm(f) > 0.5) & (
        along >= -1e-9)
    d = np.where(use_free[:, None], f[None, :], chord)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def panel_core_radius(mesh: Mesh) -> np.ndarray:
    """Core radius of each panel: ``CORE_FRACTION`` of its smallest side, m."""
    r = mesh.ring_m
    span = np.linalg.norm(r[:, 1] - r[:, 0], axis=1)
    chord = np.linalg.norm(r[:, 3] - r[:, 0], axis=1)
    return CORE_FRACTION * np.minimum(span, chord)


def deflected_normals(mesh: Mesh, deflection_rad) -> np.ndarray:
    """Panel normals with the control deflections applied, (P, 3) for ``deflection_rad`` with
    one value per control surface (positive: trailing edge down / to port), or (K, P, 3) for
    K such rows (K, n_controls)."""
    delta = np.asarray(deflection_rad, dtype=float) @ mesh.control_weight.T
    return rotated_normals(mesh.normal, mesh.hinge_axis, delta)


def rotated_normals(normal, hinge_axis, delta_rad) -> np.ndarray:
    """n' = n cos(delta) + (h x n) sin(delta): unit normals (..., 3) turned about their hinge
    axes by delta (...)."""
    d = np.asarray(delta_rad, dtype=float)[..., None]
    return normal * np.cos(d) + cross(hinge_axis, normal) * np.sin(d)


def _bound_frames(mesh: Mesh) -> tuple:
    """Midpoint and vector A -> B of each bound segment, and the unit vectors u (the panel
    normal made normal to the segment) and w = l x u / |l| across it (``PanelSystem``)."""
    mid = 0.5 * (mesh.ring_m[:, 0] + mesh.ring_m[:, 1])
    vec = mesh.ring_m[:, 1] - mesh.ring_m[:, 0]
    along = vec / np.linalg.norm(vec, axis=1, keepdims=True)
    u = mesh.normal - np.sum(mesh.normal * along, axis=1, keepdims=True) * along
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return mid, vec, u, cross(along, u)


def _ring_rows(packed: RingTerms, rows: np.ndarray, legs: bool = True) -> RingTerms:
    """``_packed`` restricted to the rings ``rows``: only the segments they use (renumbered),
    every leg (none with ``legs`` False: for rings without a wake), their index and weight
    rows. Each term is the same function of its own segment, so the kernel gives these
    rings' rows bit for bit as with the whole table."""
    seg, leg = packed.seg, packed.leg
    n_seg, n_leg = seg.ax.shape[0], leg.ax.shape[0]
    sub = packed.idx[rows]
    used = np.unique(sub[sub < n_seg])
    new = np.empty(n_seg + n_leg + 1, dtype=np.int64)
    new[used] = np.arange(used.size)
    kept = n_leg if legs else 0
    new[n_seg:] = used.size + np.r_[np.arange(kept), np.full(n_leg + 1 - kept, kept)]
    if not legs:
        if np.any((sub >= n_seg) & (sub < n_seg + n_leg)):
            raise ValueError("_ring_rows(legs=False): a ring of these rows has a wake")
        leg = Filaments(*(x[:0] for x in leg))
    return RingTerms(Filaments(*(np.ascontiguousarray(x[used]) for x in seg)), leg,
                     np.ascontiguousarray(new[sub]), np.ascontiguousarray(packed.wgt[rows]))


def _lu(matrix: np.ndarray) -> tuple:
    """scipy LU factors of a square matrix (a 0 x 0 one: empty factors)."""
    if matrix.shape[0] == 0:
        return np.zeros((0, 0)), np.zeros(0, dtype=np.int32)
    return scipy.linalg.lu_factor(matrix, overwrite_a=True, check_finite=False)


def _lu_solve(lu: tuple, rhs: np.ndarray, trans: int = 0) -> np.ndarray:
    """``scipy.linalg.lu_solve`` of (n, K) right-hand sides (n = 0: nothing to solve)."""
    if lu[0].shape[0] == 0:
        return np.zeros(rhs.shape)
    return scipy.linalg.lu_solve(lu, rhs, trans=trans, check_finite=False)


@dataclass(frozen=True, eq=False)
class MeshInfluence:
    """What the panel systems of one mesh share, whatever their wake directions.

    Only the last ring of each strip has horseshoe legs (the ``wake`` rings, T), so only
    the columns of the normal-wash matrix A (control points x rings) and the rows of the
    bound-midpoint velocities that belong to them change with the wake. With the unknowns
    split into the other rings F and T (and the control points alike),

        [A_FF A_FT] [g_F]   [b_F]
        [A_TF A_TT] [g_T] = [b_T],

    A_FF and A_TF are the mesh's: A_FF is LU-factored once here, with the coupling
    W = A_TF A_FF^-1; a wake then needs only its T columns and the (T x T) Schur complement
    S = A_TT - W A_FT (``PanelSystem``), and every case is
    g_T = S^-1 (b_T - W b_F), g_F = A_FF^-1 (b_F - A_FT g_T) (block elimination; Golub &
    Van Loan, Matrix Computations, 4th ed., Sec. 3.2.10).

    Attributes:
        rings: the ring segments (``ring_segments``).
        free, wake: (F,) and (T,) indices of the rings without and with horseshoe legs.
        lu_free: LU factors of A_FF; coupling: W (T, F).
        bound_free_t: (F, 2 P) induced velocity at the bound midpoints per unit strength of
            each ring of ``free`` (as ``PanelSystem.v_bound_t``).
        bound_mid_m, bound_vec_m, bound_u, bound_w: the bound segments (``_bound_frames``).
    """

    rings: RingSegments
    free: np.ndarray
    wake: np.ndarray
    lu_free: tuple
    coupling: np.ndarray
    bound_free_t: np.ndarray
    bound_mid_m: np.ndarray
    bound_vec_m: np.ndarray
    bound_u: np.ndarray
    bound_w: np.ndarray

    @classmethod
    def of(cls, mesh: Mesh) -> MeshInfluence:
        """The wake-independent influence of ``mesh``: ring segments, the F rings' rows,
        the LU of A_FF and the coupling W."""
        rings = ring_segments(mesh)
        mid, vec, u, w = _bound_frames(mesh)
        free, wake = np.flatnonzero(~mesh.trailing), np.flatnonzero(mesh.trailing)
        # the legs' direction is immaterial here: the F rings have none
        packed = _ring_rows(_packed(segment_table(mesh, mesh.strip_chord_dir[mesh.strip],
                                                  rings.core, rings)), free, legs=False)
        a_free = ring_influence(*_normal_points(mesh), packed)[:, 0]  # (F, P): A[:, F]^T
        v_free = ring_influence(*_bound_points(mid, u, w), packed)
        lu_free = _lu(np.ascontiguousarray(a_free[:, free].T))
        # W^T = A_FF^-T A_TF^T
        coupling = _lu_solve(lu_free, np.ascontiguousarray(a_free[:, wake]), trans=1).T
        return cls(rings, free, wake, lu_free, np.ascontiguousarray(coupling),
                   v_free.reshape(free.size, 2 * mesh.n_panels), mid, vec, u, w)

    @property
    def nbytes(self) -> int:
        """Memory of the arrays kept, bytes."""
        return self.lu_free[0].nbytes + self.coupling.nbytes + self.bound_free_t.nbytes


def _normal_points(mesh: Mesh) -> tuple:
    """(points (3, P), directions (1, 3, P)): the control points and their normals."""
    return (np.ascontiguousarray(mesh.control_point_m.T),
            np.ascontiguousarray(mesh.normal.T)[None])


def _bound_points(mid, u, w) -> tuple:
    """(points (3, P), directions (2, 3, P)): the bound midpoints and their u, w."""
    return np.ascontiguousarray(mid.T), np.ascontiguousarray(np.stack([u.T, w.T]))


@dataclass(frozen=True, eq=False)
class PanelSystem:
    """The factorised influence system of a mesh with one wake geometry (block elimination
    on the mesh's ``MeshInfluence``: see there).

    Attributes:
        mesh: the panels.
        wake_dir: (P, 3) horseshoe-leg directions.
        shared: the mesh's ``MeshInfluence`` (A_FF, W, the F rings' bound velocities).
        wake_cols: (P, T) the columns A[:, T] of the normal-wash matrix A_ij = V_ij . n_i.
        lu_schur: LU factors of the Schur complement S = A_TT - W A_FT (T, T).
        bound_wake_t: (T, 2 P) induced velocity at the bound midpoints per unit strength of
            each wake ring (as ``v_bound_t``).
        terms: the rings with this wake as the influence kernel takes them (``RingTerms``).
        bound_u, bound_w: (P, 3) unit vectors across each bound segment (u: the panel normal
            made normal to the segment; w = l x u / |l|): only the velocity components along
            them enter the Kutta-Joukowski force, V x l = |l| ((V . w) u - (V . u) w).
        bound_mid_m, bound_vec_m: (P, 3) midpoint and vector A -> B of each bound segment.
        upstream: (P,) index of the panel ahead in the same strip (-1 for the first).
    """

    mesh: Mesh
    wake_dir: np.ndarray
    shared: MeshInfluence
    wake_cols: np.ndarray
    lu_schur: tuple
    bound_wake_t: np.ndarray
    terms: RingTerms
    bound_u: np.ndarray
    bound_w: np.ndarray
    bound_mid_m: np.ndarray
    bound_vec_m: np.ndarray
    upstream: np.ndarray

    @classmethod
    def build(cls, mesh: Mesh, freestream_dir, shared: MeshInfluence | None = None
              ) -> PanelSystem:
        """The wake rings' influence and the Schur complement's LU for the wake of
        ``freestream_dir``. ``shared``: the mesh's ``MeshInfluence`` when several wakes are
        solved on it (the same bits as making it here)."""
        wake = wake_directions(mesh, freestream_dir)
        sh = MeshInfluence.of(mesh) if shared is None else shared
        terms = _packed(segment_table(mesh, wake, sh.rings.core, sh.rings))
        part = _ring_rows(terms, sh.wake)
        cols = ring_influence(*_normal_points(mesh), part)[:, 0].T  # (P, T): A[:, T]
        v_wake = ring_influence(*_bound_points(sh.bound_mid_m, sh.bound_u, sh.bound_w), part)
        schur = cols[sh.wake] - sh.coupling @ cols[sh.free]
        first = np.r_[True, mesh.strip[1:] != mesh.strip[:-1]]
        upstream = np.where(first, -1, np.arange(mesh.n_panels) - 1)
        return cls(mesh=mesh, wake_dir=wake, shared=sh, wake_cols=np.ascontiguousarray(cols),
                   lu_schur=_lu(schur),
                   bound_wake_t=v_wake.reshape(sh.wake.size, 2 * mesh.n_panels),
                   terms=terms, bound_u=sh.bound_u, bound_w=sh.bound_w,
                   bound_mid_m=sh.bound_mid_m, bound_vec_m=sh.bound_vec_m, upstream=upstream)

    @property
    def nbytes(self) -> int:
        """Memory of this system's own arrays (not the shared ones), bytes."""
        return self.wake_cols.nbytes + self.lu_schur[0].nbytes + self.bound_wake_t.nbytes

    @property
    def v_bound_t(self) -> np.ndarray:
        """(P, 2 P) induced velocity at each bound-segment midpoint per unit ring strength,
        ring-major: row j = ring j, columns the midpoints' components along ``bound_u`` then
        along ``bound_w`` (assembled from the shared and the wake rows)."""
        sh = self.shared
        out = np.empty((self.mesh.n_panels, self.bound_wake_t.shape[1]))
        out[sh.free], out[sh.wake] = sh.bound_free_t, self.bound_wake_t
        return out

    def circulation(self, onset_cp, normals=None) -> np.ndarray:
        """Ring strengths (K, P) for K onset fields ``onset_cp`` (K, P, 3) at the control
        points, with per-case normals (K, P, 3) or the mesh's; one multi-RHS solve."""
        onset_cp = np.asarray(onset_cp, dtype=float)
        onset_cp = onset_cp if onset_cp.ndim == 3 else onset_cp[None]
        n = self.mesh.normal[None] if normals is None else np.asarray(normals)
        return self.solve(-np.einsum("kpc,kpc->kp", onset_cp, np.broadcast_to(n, onset_cp.shape)))

    def solve(self, rhs) -> np.ndarray:
        """Ring strengths (K, P) for K right-hand sides (K, P), the normal wash to cancel
        -V_onset . n at each control point: block elimination (``MeshInfluence``), each
        step one multi-RHS solve or product."""
        rhs = np.atleast_2d(np.asarray(rhs, dtype=float))
        sh = self.shared
        b_free = np.ascontiguousarray(rhs[:, sh.free].T)  # (F, K)
        g_wake = _lu_solve(self.lu_schur, rhs[:, sh.wake].T - sh.coupling @ b_free)
        g_free = _lu_solve(sh.lu_free, b_free - self.wake_cols[sh.free] @ g_wake)
        out = np.empty(rhs.shape)
        out[:, sh.free], out[:, sh.wake] = g_free.T, g_wake.T
        return out

    def induced_at_bound(self, gamma) -> np.ndarray:
        """(K, 2 P): ``gamma @ v_bound_t``, the induced velocity at the bound midpoints along
        u then w, from the shared and the wake rows (no (P, 2 P) copy)."""
        sh = self.shared
        out = gamma[:, sh.free] @ sh.bound_free_t
        out += gamma[:, sh.wake] @ self.bound_wake_t
        return out

    def bound_loads(self, gamma, onset_mid, density_kgpm3, onset_case=None) -> np.ndarray:
        """Kutta-Joukowski force on each bound segment (K, P, 3), N, for ring strengths
        ``gamma`` (K, P) and the onset at the bound midpoints ``onset_mid``: (K, P, 3) (or
        broadcasting), or (F, P, 3) distinct rows with ``onset_case`` (K,) the row of each
        case (the control cases share the fundamental onset: its projections are made once;
        the same bits either way)."""
        gamma = np.atleast_2d(gamma)
        n = self.mesh.n_panels
        induced = self.induced_at_bound(gamma)  # (K, 2P): along u, then along w
        onset = np.asarray(onset_mid, dtype=float)
        if onset_case is None:
            onset = np.broadcast_to(onset, (gamma.shape[0], n, 3))
            rows = np.arange(gamma.shape[0])
        else:
            rows = np.asarray(onset_case, dtype=np.int64)
        on_u = np.einsum("kpc,pc->kp", onset, self.bound_u)
        on_w = np.einsum("kpc,pc->kp", onset, self.bound_w)
        if np.ndim(density_kgpm3):  # a density per case: the numpy form
            g_up = np.where(self.upstream >= 0, gamma[:, np.maximum(self.upstream, 0)], 0.0)
            scale = density_kgpm3 * (gamma - g_up) * np.linalg.norm(self.bound_vec_m, axis=1)
            along_u, along_w = scale * (on_w[rows] + induced[:, n:]), -scale * (
                on_u[rows] + induced[:, :n])
            return along_u[..., None] * self.bound_u + along_w[..., None] * self.bound_w
        bound = BoundSegments(self.upstream, np.linalg.norm(self.bound_vec_m, axis=1),
                              self.bound_u, self.bound_w)
        return _kutta_joukowski(gamma, induced, BoundOnset(on_u, on_w, rows),
                                float(density_kgpm3), bound)


class BoundSegments(NamedTuple):
    """The bound segments as ``_kutta_joukowski`` takes them: the upstream panel (P,) (-1:
    none), the length |l| (P,), m, and the unit vectors u, w (P, 3) across each."""

    upstream: np.ndarray
    length_m: np.ndarray
    u: np.ndarray
    w: np.ndarray


class BoundOnset(NamedTuple):
    """The onset at the bound midpoints along u and w (F, P), m/s, and each case's row of
    them ``rows`` (K,)."""

    on_u: np.ndarray
    on_w: np.ndarray
    rows: np.ndarray


@nb.njit(**JIT)
def _kutta_joukowski(gamma, induced, onset, rho, bound):
    """``PanelSystem.bound_loads`` after the induced velocities, fused (no temporaries), each
    value by the numpy form's operations in its order (strict IEEE, no contraction):
    g_b = gamma - gamma_upstream (or - 0), s = rho g_b |l|, F = (s v_w) u + (-s v_u) w.

    Parameters: gamma (K, P) ring strengths; induced (K, 2 P) induced velocity along u then
    w; ``onset`` a ``BoundOnset``; rho density, kg/m^3; ``bound`` the ``BoundSegments``."""
    upstream, length, bound_u, bound_w = bound.upstream, bound.length_m, bound.u, bound.w
    on_u, on_w, rows = onset.on_u, onset.on_w, onset.rows
    k, n = gamma.shape
    out = np.empty((k, n, 3))
    for i in range(k):
        r = rows[i]
        for p in range(n):
            up = upstream[p]
            g_b = gamma[i, p] - (gamma[i, up] if up >= 0 else 0.0)
            v_u = on_u[r, p] + induced[i, p]
            v_w = on_w[r, p] + induced[i, n + p]
            s = rho * g_b * length[p]
            a_u = s * v_w
            a_w = -s * v_u
            for c in range(3):
                x = a_u * bound_u[p, c]
                y = a_w * bound_w[p, c]
                out[i, p, c] = x + y
    return out
