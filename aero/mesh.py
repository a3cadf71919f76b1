"""Zoned vortex-ring mesh of the whole vehicle (paper Sec. III, Figs. 11-12, 14).

Every lifting surface (and the cruciform body) is cut spanwise into **zones** whose
boundaries are the surface's root and tip, the body sides and both edges of each contracted
propeller slipstream where it crosses the surface. The number of panels in each zone is
fixed by the grid and a reference slipstream (not by the flight condition), so as V or
throttle move the slipstream edge the panels stretch smoothly instead of jumping. The
canard is zoned like the wing over its span (Fig. 12: panelling constant in the
same spanwise zones: a zone shared with the wing gets the wing's panel count); fins are
zoned at the wing plane and at the slipstream edges.

Chordwise, the wing takes the grid's count and the other surfaces half of it (at least two):
the wing carries the loads that matter in hover, and the influence matrices and the LU cost
grow with the square and cube of the panel count. A surface with trailing-edge controls has a
panel edge on the hinge line
(1 - c_f/c). Each panel holds a vortex ring: the leading segment on the panel's quarter-chord
line, the trailing one on the next panel's quarter-chord line (a quarter panel behind the
trailing edge for the last panel), the control point at three-quarter chord.

All coordinates are body FRD, m. The fins of the shipped vehicles are unswept already; a
swept fin is unswept here (its leading edge moved to the root's x at every station, chord
kept) and the sweep angle is returned per strip so the panel loads can be corrected
(``Mesh.strip_sweep_rad``: lift-curve slope x cos(sweep) in ``aero.viscous``).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import numpy as np

from aero.geometry import AeroGeometry, LiftingSurface, SurfaceKind

#: Named grids: (spanwise panels per wing semispan, chordwise panels) (paper, Table 3).
NAMED_GRIDS = {"coarse": (18, 3), "medium": (32, 6), "fine": (62, 12)}


@dataclass(frozen=True)
class Grid:
    """Panel counts: ``n_span`` per wing semispan, ``n_chord`` per chord."""

    n_span: int
    n_chord: int

    @classmethod
    def parse(cls, spec: str | Grid) -> Grid:
        """``coarse``, ``medium``, ``fine`` or ``NxM`` (N spanwise per semispan, M chordwise)."""
        if isinstance(spec, Grid):
            return spec
        if spec in NAMED_GRIDS:
            return cls(*NAMED_GRIDS[spec])
        m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(spec))
        if not m or int(m.group(1)) < 2 or int(m.group(2)) < 1:
            raise ValueError(f"grid {spec!r}: expected coarse, medium, fine or NxM "
                             "(N >= 2 spanwise per semispan, M >= 1 chordwise)")
        return cls(int(m.group(1)), int(m.group(2)))


@dataclass(frozen=True)
class SlipstreamEdge:
    """Where a slipstream crosses the surfaces: disc centre (y, z) and edge radius r', m."""

    y_m: float
    z_m: float
    radius_m: float


@dataclass(frozen=True, eq=False)
class Mesh:
    """Panels of the vehicle, P panels in S chordwise strips.

    Panel arrays (P, ...): ``ring_m`` (P, 4, 3) vortex-ring corners A, B (leading segment,
    A -> B along increasing span coordinate), C, D (trailing segment); ``control_point_m``;
    ``normal`` (unit, -Z on horizontal surfaces, +Y on fins); ``strip`` (strip index);
    ``trailing`` (last panel of its strip: its ring is a horseshoe whose legs leave C and D);
    ``hinge_axis`` (unit axis of the control surface through the panel, zero elsewhere);
    ``control_weight`` (P, n_controls): the share of the panel's span on each control surface
    (0 ahead of the hinge).
    Strip arrays (S, ...): ``strip_surface`` (index into ``surfaces``), ``strip_chord_m``,
    ``strip_width_m``, ``strip_section``, ``strip_in_slipstream`` (the strip's centre lies in
    a slipstream zone of a blown surface: the wing or a fin -- the slipstream does not act on
    the canard or the body, the paper's assumption 2), ``strip_chord_dir`` (unit LE -> TE),
    ``strip_sweep_rad``,
    ``strip_span_dir`` (unit, A -> B), ``strip_control_weight`` (S, n_controls: the share of
    the strip's span on each control surface) and ``strip_flap_chord_fraction`` (c_f/c of
    the strip's control surface, 0 without one).
    """

    ring_m: np.ndarray
    control_point_m: np.ndarray
    normal: np.ndarray
    strip: np.ndarray
    trailing: np.ndarray
    hinge_axis: np.ndarray
    control_weight: np.ndarray
    control_names: tuple[str, ...]
    strip_surface: np.ndarray
    strip_chord_m: np.ndarray
    strip_width_m: np.ndarray
    strip_section: tuple[str, ...]
    strip_in_slipstream: np.ndarray
    strip_chord_dir: np.ndarray
    strip_sweep_rad: np.ndarray
    strip_span_dir: np.ndarray
    strip_control_weight: np.ndarray
    strip_flap_chord_fraction: np.ndarray
    surfaces: tuple[str, ...]

    @property
    def n_panels(self) -> int:
        return self.ring_m.shape[0]

    @property
    def n_strips(self) -> int:
        return self.strip_chord_m.shape[0]


def _allocate(widths: np.ndarray, total: int) -> np.ndarray:
    """Split ``total`` panels over zones in proportion to ``widths`` (>= 1 each, largest
    remainder)."""
    widths = np.asarray(widths, dtype=float)
    total = max(total, widths.size)
    share = widths / widths.sum() * (total - widths.size)
    n = np.floor(share).astype(int) + 1
    rest = total - n.sum()
    order = np.argsort(-(share - np.floor(share)), kind="stable")
    n[order[:rest]] += 1
    return n


def _zoned_stations(bounds: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Uniform stations inside each zone [bounds[k], bounds[k+1]] with counts[k] panels."""
    pieces = [np.linspace(bounds[k], bounds[k + 1], counts[k] + 1)[:-1]
              for k in range(len(counts))]
    return np.concatenate(pieces + [bounds[-1:]])


def _chordwise(n_chord: int, hinge: float | None) -> np.ndarray:
    """Chordwise panel edges (fractions of chord), with an edge on the hinge line."""
    if hinge is None or n_chord < 2:
        return np.linspace(0.0, 1.0, n_chord + 1)
    n_aft = min(max(1, round(n_chord * (1.0 - hinge))), n_chord - 1)
    return np.concatenate([np.linspace(0.0, hinge, n_chord - n_aft + 1)[:-1],
                           np.linspace(hinge, 1.0, n_aft + 1)])


def _span_bounds(surface: LiftingSurface, side: int, body_half_width: float,
                 edges: tuple[SlipstreamEdge, ...], planes=((), ())) -> list[float]:
    """Zone boundaries along one copy's span coordinate s in [0, semispan].

    ``planes``: (z of the horizontal surfaces, y of the vertical ones) where surfaces meet.
    """
    b = surface.semispan_m
    pts = {0.0, b}
    if surface.vertical:
        root_z = surface.root_le_m[2]
        pts.update((z - root_z) * surface.span_sign for z in planes[0])
        for e in edges:  # the slipstream edges on a fin
            if abs(side * surface.root_le_m[1] - e.y_m) < e.radius_m:
                for z in (e.z_m, e.z_m - e.radius_m, e.z_m + e.radius_m):
                    pts.add((z - root_z) * surface.span_sign)
    else:
        if surface.kind is not SurfaceKind.BODY:
            pts.add(body_half_width)
        sg = side if side else 1
        pts.update(sg * y - sg * surface.root_le_m[1] for y in planes[1])
        for e in edges:
            for y in (e.y_m - e.radius_m, e.y_m + e.radius_m):
                pts.add(side * y - side * surface.root_le_m[1])
    tol = 1e-3 * b
    out = sorted(p for p in pts if -tol <= p <= b + tol)
    merged = [out[0]]
    for p in out[1:]:
        if p - merged[-1] > tol:
            merged.append(p)
    merged[0], merged[-1] = 0.0, b
    return merged


def _in_slipstream(surface: LiftingSurface, side: int, s_mid: np.ndarray,
                   edges: tuple[SlipstreamEdge, ...]) -> np.ndarray:
    x0, y0, z0 = surface.root_le_m
    if surface.vertical:
        y = np.full_like(s_mid, side * y0 if side else y0)
        z = z0 + surface.span_sign * s_mid
    else:
        y = side * (y0 + s_mid) if side else y0 + s_mid
        z = np.full_like(s_mid, z0)
    inside = np.zeros(s_mid.shape, dtype=bool)
    for e in edges:
        inside |= np.hypot(y - e.y_m, z - e.z_m) < e.radius_m
    return inside


def build_mesh(geometry: AeroGeometry, grid: str | Grid = "medium",
               slipstream: tuple[SlipstreamEdge, ...] = (),
               reference_slipstream: tuple[SlipstreamEdge, ...] | None = None) -> Mesh:
    """Panel the vehicle for a grid and the current slipstream edges.

    ``reference_slipstream`` fixes the panel count of each zone (default: ``slipstream``);
    keep it the same across conditions so the mesh deforms smoothly as the edges move.
    """
    grid = Grid.parse(grid)
    ref = slipstream if reference_slipstream is None else reference_slipstream
    body_hw = 0.5 * geometry.body.cruciform_width_m if geometry.body else 0.0
    wings = [s for s in geometry.surfaces if s.kind is SurfaceKind.WING]
    density = grid.n_span / (wings[0].semispan_m if wings else max(
        (s.semispan_m for s in geometry.surfaces), default=1.0))
    controls = tuple(cs.name for s in geometry.surfaces for cs in s.control_surfaces)
    surfaces = _with_body(geometry)
    planes = (tuple({s.root_le_m[2] for s in surfaces if not s.vertical}),
              tuple({sg * s.root_le_m[1] for s in surfaces if s.vertical
                     for sg in ((1, -1) if s.mirrored else (1,))}))
    # the wing first: its zones' panel counts are reused by any surface sharing a zone
    order = sorted(range(len(surfaces)), key=lambda i: surfaces[i].kind is not SurfaceKind.WING)
    shared: dict[tuple, int] = {}
    built = {}
    for si in order:
        surf = surfaces[si]
        sides = (1, -1) if surf.mirrored else (0,)
        for side in sides:
            bounds_ref = np.array(_span_bounds(surf, side, body_hw, ref, planes))
            bounds = np.array(_span_bounds(surf, side, body_hw, slipstream, planes))
            if len(bounds_ref) != len(bounds):  # zones appeared/vanished: count afresh
                bounds_ref = bounds
            if surf.kind is SurfaceKind.WING:
                counts = _allocate(np.diff(bounds_ref), max(len(bounds) - 1, grid.n_span))
            else:
                counts = np.maximum(1, np.round(density * np.diff(bounds_ref))).astype(int)
            key_off = 0.0 if surf.vertical else surf.root_le_m[1]
            for k in range(len(counts)):
                key = (surf.vertical, side, round(bounds_ref[k] + key_off, 6),
                       round(bounds_ref[k + 1] + key_off, 6))
                if surf.kind is SurfaceKind.WING:
                    shared[key] = counts[k]
                elif key in shared:  # Fig. 12: the same panelling in the same zone
                    counts[k] = shared[key]
            n_chord = grid.n_chord if surf.kind is SurfaceKind.WING else max(
                2, -(-grid.n_chord // 2))  # other surfaces: half the wing's chordwise count
            blown = surf.kind in (SurfaceKind.WING, SurfaceKind.FIN)
            built[(si, side)] = _panel_copy_cached(
                surf, si, side, tuple(_zoned_stations(bounds, counts).tolist()), n_chord,
                controls, slipstream if blown else ())
    parts = [built[(si, side)] for si, surf in enumerate(surfaces)
             for side in ((1, -1) if surf.mirrored else (0,))]
    return _assemble(parts, controls, tuple(s.name for s in surfaces))


def _with_body(geometry: AeroGeometry) -> tuple[LiftingSurface, ...]:
    """The surfaces plus the cruciform body as thin plates: a vertical one over the whole
    length, and horizontal pieces where no wing or canard already crosses the body (the
    wing and canard run through it to the centreline, as in Fig. 11)."""
    if geometry.body is None:
        return geometry.surfaces
    b = geometry.body
    hw = 0.5 * b.cruciform_width_m
    common = dict(kind=SurfaceKind.BODY, section="naca0012")
    tail = b.nose_x_m - b.length_m
    covered = sorted((s.root_le_m[0] - s.root_chord_m, s.root_le_m[0])
                     for s in geometry.surfaces
                     if not s.vertical and abs(s.root_le_m[1]) < hw and abs(s.root_le_m[2]) < hw)
    min_piece = 0.05 * b.length_m  # shorter gaps (a sliver behind the wing) are left open
    pieces, x = [], b.nose_x_m
    for aft, fwd in reversed(covered):
        if fwd < x - min_piece:
            pieces.append((x, max(fwd, tail)))
        x = min(x, aft)
    if x > tail + min_piece:
        pieces.append((x, tail))
    horizontal = tuple(
        LiftingSurface(name=f"body_horizontal_{k}", root_le_m=(fwd, 0.0, 0.0), semispan_m=hw,
                       root_chord_m=fwd - aft, tip_chord_m=fwd - aft, **common)
        for k, (fwd, aft) in enumerate(pieces) if fwd - aft > min_piece)
    vertical = LiftingSurface(name="body_vertical", root_le_m=(b.nose_x_m, 0.0, hw),
                              semispan_m=2 * hw, mirrored=False, vertical=True, span_sign=-1,
                              root_chord_m=b.length_m, tip_chord_m=b.length_m, **common)
    return (*geometry.surfaces, *horizontal, vertical)


@functools.lru_cache(maxsize=256)
def _panel_copy_cached(surf, si, side, stations: tuple, n_chord, controls, slipstream):
    """``_panel_copy`` memoised on its (hashable) inputs: the surfaces that the slipstream
    edges do not move (canard, body) are panelled once; read-only results."""
    return _panel_copy(surf, si, side, np.array(stations), n_chord, controls, slipstream)


def _panel_copy(surf, si, side, stations, n_chord, controls, slipstream):
    """Panels of one copy (side) of a surface on the given span stations."""
    hinges = [1.0 - cs.chord_fraction for cs in surf.control_surfaces
              if cs.side in (side, 0) or not surf.mirrored]
    xi = _chordwise(n_chord, hinges[0] if hinges else None)
    s = np.asarray(stations, dtype=float)
    x0, y0, z0 = surf.root_le_m
    frac = s / surf.semispan_m
    chord = surf.root_chord_m + (surf.tip_chord_m - surf.root_chord_m) * frac
    ci, si_ = np.cos(surf.incidence_rad), np.sin(surf.incidence_rad)
    if surf.vertical:
        le = np.stack([np.full_like(s, x0), np.full_like(s, side * y0 if side else y0),
                       z0 + surf.span_sign * s], -1)
        cdir = np.array([-1.0, 0.0, 0.0])
        sweep = surf.sweep_le_rad  # unswept in the mesh; corrected in the loads
    else:
        sgn = side if side else 1
        cg, sg = np.cos(surf.dihedral_rad), np.sin(surf.dihedral_rad)
        le = np.stack([x0 - s * np.tan(surf.sweep_le_rad),
                       sgn * (abs(y0) + s * cg) if side else y0 + s * cg,
                       z0 - s * sg], -1)
        cdir = np.array([-ci, 0.0, si_])
        sweep = 0.0
    # order the stations so that A -> B runs toward +Y on horizontal surfaces (normal -Z)
    if not surf.vertical and side == -1:
        le, chord, s = le[::-1], chord[::-1], s[::-1]
    dxi = np.diff(xi)
    q_front = xi[:-1] + 0.25 * dxi
    q_rear = np.append(xi[1:-1] + 0.25 * dxi[1:], 1.0 + 0.25 * dxi[-1])
    cp_frac = xi[:-1] + 0.75 * dxi

    def at(fr):  # (station, fraction, 3): points at chord fractions fr on every station
        return le[:, None, :] + (chord[:, None] * fr[None, :])[..., None] * cdir

    n_st = len(s) - 1
    front, rear = at(q_front), at(q_rear)
    a, b, c, d = front[:-1], front[1:], rear[1:], rear[:-1]  # (strip, chordwise, 3)
    corners = [b, a, d, c] if surf.vertical and surf.span_sign == -1 else [a, b, c, d]
    ring = np.stack(corners, 2).reshape(-1, 4, 3)  # [b, a, d, c]: keep the normal along +Y
    mid = at(cp_frac)
    cps = (0.5 * (mid[:-1] + mid[1:])).reshape(-1, 3)
    s_mid = np.abs(0.5 * (s[:-1] + s[1:]))
    width = np.abs(np.diff(s))
    # control-surface weights: span overlap of each strip with each control surface
    w = np.zeros((n_st, len(controls)))
    hinge_axis = np.zeros((n_st, 3))
    for cs in surf.control_surfaces:
        if surf.mirrored and cs.side not in (side, 0):
            continue
        k = controls.index(cs.name)
        lo, hi = cs.span_start * surf.semispan_m, cs.span_end * surf.semispan_m
        s_lo, s_hi = np.minimum(s[:-1], s[1:]), np.maximum(s[:-1], s[1:])
        w[:, k] = np.clip(np.minimum(hi, s_hi) - np.maximum(lo, s_lo), 0, None) / width
    return dict(ring=ring, cp=cps, n_st=n_st, nc=len(xi) - 1, w=w,
                cf=np.where(w.sum(axis=1) > 0, 1.0 - hinges[0], 0.0) if hinges else
                np.zeros(n_st),
                aft=cp_frac > (hinges[0] if hinges else 2.0), surface=si,
                chord=0.5 * (chord[:-1] + chord[1:]), width=width, section=surf.section,
                slip=_in_slipstream(surf, side, s_mid, slipstream) if surf.kind in (
                    SurfaceKind.WING, SurfaceKind.FIN) else np.zeros(n_st, dtype=bool),
                cdir=cdir, sweep=sweep,
                span_dir=_span_dir(ring), hinge_axis=hinge_axis)


def _span_dir(ring: np.ndarray) -> np.ndarray:
    d = ring[:, 1] - ring[:, 0]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _assemble(parts, controls, names) -> Mesh:
    ring = np.concatenate([p["ring"] for p in parts])
    diag = np.cross(ring[:, 2] - ring[:, 0], ring[:, 1] - ring[:, 3])
    normal = diag / np.linalg.norm(diag, axis=1, keepdims=True)
    strip, trailing, weight, hinge = [], [], [], []
    s0 = 0
    for p in parts:
        nc, ns = p["nc"], p["n_st"]
        strip.append(np.repeat(np.arange(ns) + s0, nc))
        trailing.append(np.tile(np.arange(nc) == nc - 1, ns))
        aft = np.tile(p["aft"], ns)
        weight.append(np.repeat(p["w"], nc, axis=0) * aft[:, None])
        hinge.append(np.where(aft[:, None], p["span_dir"], 0.0))
        s0 += ns
    n_strips = s0
    return Mesh(
        ring_m=ring, control_point_m=np.concatenate([p["cp"] for p in parts]), normal=normal,
        strip=np.concatenate(strip), trailing=np.concatenate(trailing),
        hinge_axis=np.concatenate(hinge), control_weight=np.concatenate(weight),
        control_names=controls,
        strip_surface=np.concatenate([np.full(p["n_st"], p["surface"]) for p in parts]),
        strip_chord_m=np.concatenate([p["chord"] for p in parts]),
        strip_width_m=np.concatenate([p["width"] for p in parts]),
        strip_section=tuple(sec for p in parts for sec in [p["section"]] * p["n_st"]),
        strip_in_slipstream=np.concatenate([p["slip"] for p in parts]),
        strip_chord_dir=np.concatenate([np.tile(p["cdir"], (p["n_st"], 1)) for p in parts]),
        strip_sweep_rad=np.concatenate([np.full(p["n_st"], p["sweep"]) for p in parts]),
        strip_span_dir=np.concatenate([p["span_dir"][::p["nc"]] for p in parts]),
        strip_control_weight=np.concatenate([p["w"] for p in parts]),
        strip_flap_chord_fraction=np.concatenate([p["cf"] for p in parts]),
        surfaces=names,
    ) if n_strips else _empty_mesh(controls, names)


def _empty_mesh(controls, names) -> Mesh:
    z3 = np.zeros((0, 3))
    nc = len(controls)
    return Mesh(np.zeros((0, 4, 3)), z3, z3, np.zeros(0, int), np.zeros(0, bool), z3,
                np.zeros((0, nc)), controls, np.zeros(0, int), np.zeros(0), np.zeros(0), (),
                np.zeros(0, bool), z3, np.zeros(0), z3, np.zeros((0, nc)), np.zeros(0), names)
