"""Figures of the panel method (the paper's Figs. 11, 12, 14, 19-22), written as PNG files.

Same rules as :mod:`aero.plotting.propeller` (its pyplot-free figures and atomic writes are reused):
matplotlib is imported inside the functions, SI units in every label. Body FRD coordinates
(x forward, y starboard, z down); top views put starboard to the right and the nose up the
page, front views are seen from behind (starboard right, up = -z at the top).

The mesh stores vortex rings (a quarter panel aft of the panels); ``panel_corners`` recovers
the panel corners exactly: along each strip edge the ring points t_k = 0.75 e_k + 0.25 e_k+1
and the last ring's rear point 1.25 e_n - 0.25 e_n-1 are a square linear system in the panel
edges e_0..e_n.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from aero.mesh import Mesh, SlipstreamEdge
from aero.plotting.propeller import _figure, _save_png

__all__ = ["draw_lift", "panel_corners", "plot_condition", "plot_input_alpha",
           "plot_input_velocity", "plot_lift_distribution", "plot_mesh_3d", "plot_mesh_figures",
           "plot_mesh_front", "plot_mesh_planform", "plot_polar", "section_lift"]

_SLIP_COLOUR = "#cfe3ff"
_BODY_COLOUR = "#d9d9d9"
_CONTROL_COLOURS = ("#e4572e", "#17bebb", "#ffc914", "#76b041", "#8e6c8a", "#f49d6e")


@functools.lru_cache(maxsize=32)
def _edge_solver(n: int) -> np.ndarray:
    """Inverse of the (n+1, n+1) map panel edges -> ring points along one strip edge."""
    m = np.zeros((n + 1, n + 1))
    for k in range(n):
        m[k, k], m[k, k + 1] = 0.75, 0.25
    m[n, n - 1], m[n, n] = -0.25, 1.25
    return np.linalg.inv(m)


def panel_corners(mesh: Mesh) -> np.ndarray:
    """(P, 4, 3) panel corners in ring order (front pair, then rear pair), m."""
    ring = mesh.ring_m
    out = np.empty_like(ring)
    starts = np.flatnonzero(np.r_[True, mesh.strip[1:] != mesh.strip[:-1]])
    ends = np.r_[starts[1:], mesh.n_panels]
    for a, b in zip(starts, ends, strict=True):
        inv = _edge_solver(b - a)
        for front, rear in ((0, 3), (1, 2)):
            edges = inv @ np.vstack([ring[a:b, front], ring[b - 1, rear][None]])
            out[a:b, front], out[a:b, rear] = edges[:-1], edges[1:]
    return out


def _strip_centres(mesh: Mesh) -> np.ndarray:
    """(S, 3) mean control point of each strip."""
    n = np.maximum(np.bincount(mesh.strip, minlength=mesh.n_strips), 1)
    return np.stack([np.bincount(mesh.strip, mesh.control_point_m[:, i],
                                 minlength=mesh.n_strips) for i in range(3)], -1) / n[:, None]


def _wing_strips(mesh: Mesh, surface: int, starboard_only: bool) -> np.ndarray:
    """Strip indices of ``surface`` (starboard copy only if asked), ordered along y."""
    y = _strip_centres(mesh)[:, 1]
    keep = (mesh.strip_surface == surface) & ((y > 0.0) if starboard_only else True)
    idx = np.flatnonzero(keep)
    return idx[np.argsort(y[idx])]


def _shade_slipstream(ax, mesh: Mesh, strips: np.ndarray, y: np.ndarray) -> None:
    """Shade the spanwise extent of the strips in a slipstream zone."""
    half = 0.5 * mesh.strip_width_m[strips]
    for s, yc, h in zip(strips, y, half, strict=True):
        if mesh.strip_in_slipstream[s]:
            ax.axvspan(yc - h, yc + h, color=_SLIP_COLOUR, lw=0, zorder=0)


def _planform(ax, mesh: Mesh, panels: np.ndarray, values, cmap: str, label: str, fig):
    """Top view (y right, x up) of ``panels`` coloured by ``values``, with a colour bar."""
    from matplotlib.collections import PolyCollection  # noqa: PLC0415

    xy = panel_corners(mesh)[panels][:, :, [1, 0]]
    lim = float(np.max(np.abs(values))) or 1.0
    pc = PolyCollection(xy, array=np.asarray(values), cmap=cmap, edgecolors="k",
                        linewidths=0.3)
    if cmap == "RdBu_r":
        pc.set_clim(-lim, lim)
    ax.add_collection(pc)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("y (starboard), m")
    ax.set_ylabel("x (forward), m")
    fig.colorbar(pc, ax=ax, label=label, location="bottom", shrink=0.7, aspect=40)


def _components(mesh: Mesh, onset: np.ndarray, panels: np.ndarray):
    """Chordwise (LE -> TE) and normal components of the onset velocity on ``panels``."""
    chord = np.sum(onset[panels] * mesh.strip_chord_dir[mesh.strip[panels]], -1)
    normal = np.sum(onset[panels] * mesh.normal[panels], -1)
    return chord, normal


def _strip_mean(mesh: Mesh, values: np.ndarray, panels: np.ndarray, strips: np.ndarray):
    sums = np.bincount(mesh.strip[panels], values, minlength=mesh.n_strips)
    n = np.maximum(np.bincount(mesh.strip[panels], minlength=mesh.n_strips), 1)
    return (sums / n)[strips]


# --------------------------------------------------------------------------- Figs. 20-22
def plot_input_velocity(mesh: Mesh, onset_mid: np.ndarray, surface: int, path,
                        title: str = "") -> Path:
    """Fig. 20: the onset velocity (freestream + rates + slipstream) over the starboard
    copy of ``surface`` at the bound-segment midpoints: in-plane arrows over the normal
    component in colour, and the strip means of the chordwise and normal components."""
    strips = _wing_strips(mesh, surface, starboard_only=True)
    panels = np.flatnonzero(np.isin(mesh.strip, strips))
    chord, normal = _components(mesh, onset_mid, panels)
    fig = _figure(9.0, 8.0)
    ax, bx = fig.subplots(2, 1, height_ratios=(1.5, 1.0))
    _planform(ax, mesh, panels, normal, "RdBu_r", "normal component (along the panel "
              "normal), m/s", fig)
    mid = 0.5 * (mesh.ring_m[panels, 0] + mesh.ring_m[panels, 1])
    ax.quiver(mid[:, 1], mid[:, 0], onset_mid[panels, 1], onset_mid[panels, 0], angles="xy",
              scale_units="xy", scale=np.max(np.hypot(onset_mid[panels, 0],
                                                      onset_mid[panels, 1])) / 0.08 or 1.0,
              width=0.003, color="k")
    ax.set_title("Input velocity field, starboard wing (arrows: in-plane velocity of the air)"
                 + (f"\n{title}" if title else ""), fontsize=9)
    y = _strip_centres(mesh)[strips, 1]
    _shade_slipstream(bx, mesh, strips, y)
    bx.plot(y, _strip_mean(mesh, chord, panels, strips), "o-", ms=3,
            label="chordwise (LE to TE)")
    bx.plot(y, _strip_mean(mesh, normal, panels, strips), "s-", ms=3, label="normal")
    bx.set_xlabel("y (starboard), m")
    bx.set_ylabel("strip-mean onset velocity, m/s")
    bx.grid(alpha=0.3)
    bx.legend(title="shaded: slipstream zone", fontsize=8, title_fontsize=8)
    return _save_png(fig, path)


def plot_input_alpha(mesh: Mesh, onset_mid: np.ndarray, viscous, surface: int, path,
                     title: str = "", case: int = 0) -> Path:
    """Fig. 21: the input angle of attack over the starboard copy of ``surface``: the onset
    angle atan2(normal, chordwise) per panel, and per strip with Eq. 6's alpha_eff."""
    strips = _wing_strips(mesh, surface, starboard_only=True)
    panels = np.flatnonzero(np.isin(mesh.strip, strips))
    chord, normal = _components(mesh, onset_mid, panels)
    fig = _figure(9.0, 8.0)
    ax, bx = fig.subplots(2, 1, height_ratios=(1.5, 1.0))
    _planform(ax, mesh, panels, np.degrees(np.arctan2(normal, chord)), "viridis",
              "onset angle of attack, deg", fig)
    ax.set_title("Input angle of attack, starboard wing" + (f"\n{title}" if title else ""),
                 fontsize=9)
    y = _strip_centres(mesh)[strips, 1]
    _shade_slipstream(bx, mesh, strips, y)
    onset_angle = np.arctan2(_strip_mean(mesh, normal, panels, strips),
                             _strip_mean(mesh, chord, panels, strips))
    bx.plot(y, np.degrees(onset_angle), "o-", ms=3, label="onset angle (strip mean)")
    bx.plot(y, np.degrees(viscous.alpha_eff_rad[case, strips]), "s-", ms=3,
            label="effective angle (Eq. 6, induced angle removed)")
    bx.set_xlabel("y (starboard), m")
    bx.set_ylabel("angle of attack, deg")
    bx.grid(alpha=0.3)
    bx.legend(title="shaded: slipstream zone", fontsize=8, title_fontsize=8)
    return _save_png(fig, path)


def section_lift(mesh: Mesh, viscous, strips: np.ndarray, case: int = 0):
    """Section lift per unit span c_l q c of ``strips`` (inviscid, viscous), N/m: integrated
    over the strip widths, the strips' panel forces along their lift directions e_L."""
    qc = viscous.q_local_Pa[case, strips] * mesh.strip_chord_m[strips]
    return viscous.cl_inviscid[case, strips] * qc, viscous.cl_viscous[case, strips] * qc


def draw_lift(ax, mesh: Mesh, strips: np.ndarray, span_m: np.ndarray, lift_inviscid,
              lift_viscous, xlabel: str = "y (starboard), m", label: str = "") -> None:
    """Draw section lift (inviscid dashed, viscous solid, totals in the legend) against the
    span coordinate ``span_m`` of ``strips``, their slipstream zone shaded."""
    w = mesh.strip_width_m[strips]
    _shade_slipstream(ax, mesh, strips, span_m)
    ax.plot(span_m, lift_inviscid, "o--", ms=3,
            label=f"{label}inviscid (total {np.sum(lift_inviscid * w):.1f} N)")
    ax.plot(span_m, lift_viscous, "s-", ms=3,
            label=f"{label}viscous (total {np.sum(lift_viscous * w):.1f} N)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("lift per unit span, N/m")
    ax.grid(alpha=0.3)


def plot_lift_distribution(mesh: Mesh, viscous, surface: int, path, title: str = "",
                           case: int = 0) -> Path:
    """Fig. 22: section lift per unit span c_l q c of ``surface`` (both sides), inviscid
    and with the viscous corrections, N/m."""
    strips = _wing_strips(mesh, surface, starboard_only=False)
    fig = _figure(9.0, 4.8)
    ax = fig.subplots()
    draw_lift(ax, mesh, strips, _strip_centres(mesh)[strips, 1],
              *section_lift(mesh, viscous, strips, case))
    ax.set_title("Section lift along the wing span" + (f"\n{title}" if title else ""),
                 fontsize=9)
    ax.legend(title="shaded: slipstream zone", fontsize=8, title_fontsize=8)
    return _save_png(fig, path)


def plot_condition(mesh: Mesh, onset_mid: np.ndarray, viscous, surface: int, folder,
                   title: str = "", case: int = 0) -> list[Path]:
    """Figs. 20, 21, 22 of one load case into ``folder`` (``fig20_input_velocity.png``,
    ``fig21_input_alpha.png``, ``fig22_lift_distribution.png``)."""
    folder = Path(folder)
    return [plot_input_velocity(mesh, onset_mid, surface, folder / "fig20_input_velocity.png",
                                title),
            plot_input_alpha(mesh, onset_mid, viscous, surface,
                             folder / "fig21_input_alpha.png", title, case),
            plot_lift_distribution(mesh, viscous, surface,
                                   folder / "fig22_lift_distribution.png", title, case)]


# --------------------------------------------------------------------------- Fig. 19
def plot_polar(doc: dict, path, title: str = "") -> Path:
    """Fig. 19: C_L, C_D and C_m against alpha, inviscid and viscous (the polar document of
    ``twing-sim aero polar``)."""
    a = np.asarray(doc["alpha_deg"], dtype=float)
    fig = _figure(12.0, 4.2)
    axes = fig.subplots(1, 3)
    for ax, key, name in zip(axes, ("CL", "CD", "Cm"), ("lift", "drag", "pitching moment"),
                             strict=True):
        for kind, style in (("inviscid", "o--"), ("viscous", "s-")):
            vals = np.array([np.nan if v is None else v for v in doc[f"{key}_{kind}"]], float)
            ax.plot(a, vals, style, ms=3, label="uncorrected (inviscid)" if kind == "inviscid"
                    else "corrected (viscous)")
        ax.set_xlabel("angle of attack alpha, deg")
        ax.set_ylabel(f"{key} ({name} coefficient), -")
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.5)
    axes[0].legend(fontsize=8)
    ref = doc["reference"]
    fig.suptitle(f"Polar {title}: S = {ref['area_m2']:.3f} m^2, c = {ref['chord_m']:.3f} m, "
                 "Cm about the CG", fontsize=10)
    return _save_png(fig, path)


# --------------------------------------------------------------------------- Figs. 11, 12, 14
def plot_mesh_figures(mesh: Mesh, edges: Sequence[SlipstreamEdge], body_half_width: float,
                      disc_radii: Sequence[float], folder, title: str = "") -> list[Path]:
    """Figs. 11, 12, 14 into ``folder`` (``fig11_mesh_3d.png``, ``fig12_mesh_planform.png``,
    ``fig14_mesh_front.png``)."""
    folder = Path(folder)
    return [plot_mesh_3d(mesh, folder / "fig11_mesh_3d.png", title),
            plot_mesh_planform(mesh, edges, body_half_width, folder / "fig12_mesh_planform.png",
                               title),
            plot_mesh_front(mesh, edges, disc_radii, folder / "fig14_mesh_front.png", title)]


def _panel_colours(mesh: Mesh) -> tuple[list, list]:
    """Face colour per panel (control surface, slipstream zone, plain) and legend handles."""
    from matplotlib.patches import Patch  # noqa: PLC0415

    body = np.array([n.startswith("body_") for n in mesh.surfaces])[mesh.strip_surface]
    colours = np.where(mesh.strip_in_slipstream, _SLIP_COLOUR,
                       np.where(body, _BODY_COLOUR, "white"))[mesh.strip].astype(object)
    handles = [Patch(fc="white", ec="k", label="panel"),
               Patch(fc=_BODY_COLOUR, ec="k", label="body plates"),
               Patch(fc=_SLIP_COLOUR, ec="k", label="slipstream zone")]
    for i, name in enumerate(mesh.control_names):
        c = _CONTROL_COLOURS[i % len(_CONTROL_COLOURS)]
        colours[mesh.control_weight[:, i] > 0.0] = c
        handles.append(Patch(fc=c, ec="k", label=name))
    return list(colours), handles


def plot_mesh_3d(mesh: Mesh, path, title: str = "") -> Path:
    """Fig. 11: every panel in 3-D (equal aspect), x forward, y starboard, up = -z."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: PLC0415

    corners = panel_corners(mesh) * np.array([1.0, 1.0, -1.0])
    colours, handles = _panel_colours(mesh)
    fig = _figure(9.0, 7.5)
    ax = fig.add_subplot(projection="3d")
    ax.add_collection3d(Poly3DCollection(corners, facecolors=colours, edgecolors="k",
                                         linewidths=0.25))
    lo, hi = corners.reshape(-1, 3).min(0), corners.reshape(-1, 3).max(0)
    pad = 0.05 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    for setter, a, b in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), lo, hi, strict=True):
        setter(a, b)
    ax.set_box_aspect(tuple(hi - lo))  # equal scale on the three axes
    ax.view_init(elev=30, azim=-60)
    ax.set_xlabel("x (forward), m")
    ax.set_ylabel("y (starboard), m")
    ax.set_zlabel("-z (up), m")
    ax.legend(handles=handles, fontsize=7, loc="upper left")
    ax.set_title(f"Panel mesh ({mesh.n_panels} panels)" + (f"\n{title}" if title else ""),
                 fontsize=9)
    return _save_png(fig, path)


def plot_mesh_planform(mesh: Mesh, edges: Sequence[SlipstreamEdge], body_half_width: float,
                       path, title: str = "") -> Path:
    """Fig. 12: top view of the panels with the zone boundaries (body sides, slipstream
    edges), slipstream zones shaded and control-surface panels coloured."""
    from matplotlib.collections import PolyCollection  # noqa: PLC0415
    from matplotlib.lines import Line2D  # noqa: PLC0415

    corners = panel_corners(mesh)
    colours, handles = _panel_colours(mesh)
    horiz = np.abs(mesh.normal[:, 2]) > 0.5
    fig = _figure(11.0, 6.5)
    ax = fig.subplots()
    ax.add_collection(PolyCollection(corners[horiz][:, :, [1, 0]],
                                     facecolors=np.array(colours, object)[horiz],
                                     edgecolors="k", linewidths=0.3))
    for quad in corners[~horiz]:  # vertical panels: their top-view trace
        ax.plot(quad[[0, 1, 2, 3, 0], 1], quad[[0, 1, 2, 3, 0], 0], color="0.4", lw=0.6)
    bounds = [(y, "tab:red", "slipstream edge") for e in edges
              for y in (e.y_m - e.radius_m, e.y_m + e.radius_m)]
    if body_half_width > 0.0:
        bounds += [(s * body_half_width, "tab:green", "body side") for s in (-1.0, 1.0)]
    for y, colour, _ in bounds:
        ax.axvline(y, color=colour, ls="--", lw=1.0)
    handles += [Line2D([], [], color=c, ls="--", label=lab)
                for lab, c in dict((lab, c) for _, c, lab in bounds).items()]
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("y (starboard), m")
    ax.set_ylabel("x (forward), m")
    ax.legend(handles=handles, fontsize=7, loc="lower right", ncol=2)
    ax.set_title("Planform: spanwise zones and panels" + (f"\n{title}" if title else ""),
                 fontsize=9)
    return _save_png(fig, path)


def plot_mesh_front(mesh: Mesh, edges: Sequence[SlipstreamEdge], disc_radii: Sequence[float],
                    path, title: str = "") -> Path:
    """Fig. 14: the view from behind (starboard right, up = -z) with the propeller discs and
    the slipstream edges at the wing, and the side view of the starboard fins (the vertical
    panels at y > 0) zoned by those edges."""
    from matplotlib.collections import PolyCollection  # noqa: PLC0415
    from matplotlib.patches import Circle  # noqa: PLC0415

    corners = panel_corners(mesh)
    colours, handles = _panel_colours(mesh)
    colours = np.array(colours, object)
    vert = np.abs(mesh.normal[:, 1]) > 0.5
    fig = _figure(12.0, 5.5)
    ax, bx = fig.subplots(1, 2, width_ratios=(1.6, 1.0))
    for quad in corners:  # every panel's trace seen from behind
        ax.plot(quad[[0, 1, 2, 3, 0], 1], -quad[[0, 1, 2, 3, 0], 2], color="0.3", lw=0.8)
    for k, e in enumerate(edges):
        ax.add_patch(Circle((e.y_m, -e.z_m), e.radius_m, fill=False, color="tab:red", ls="--",
                            label="slipstream edge at the wing" if k == 0 else None))
        if k < len(disc_radii):
            ax.add_patch(Circle((e.y_m, -e.z_m), disc_radii[k], fill=False, color="0.5",
                                ls=":", label="propeller disc" if k == 0 else None))
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("y (starboard), m")
    ax.set_ylabel("-z (up), m")
    ax.legend(fontsize=7, loc="upper center", ncol=2)
    ax.set_title("View from behind", fontsize=9)
    fins = vert & (mesh.control_point_m[:, 1] > 1e-6)
    if np.any(fins):
        bx.add_collection(PolyCollection(corners[fins][:, :, [0, 2]] * np.array([1.0, -1.0]),
                                         facecolors=colours[fins], edgecolors="k",
                                         linewidths=0.3))
        y_fin = mesh.control_point_m[fins, 1]
        for e in edges:
            if np.any(np.abs(y_fin - e.y_m) < e.radius_m):
                for z in (e.z_m - e.radius_m, e.z_m + e.radius_m):
                    bx.axhline(-z, color="tab:red", ls="--", lw=1.0)
        bx.autoscale_view()
        bx.set_aspect("equal")
    bx.axhline(0.0, color="tab:green", ls="-.", lw=0.8)
    bx.set_xlabel("x (forward), m")
    bx.set_ylabel("-z (up), m")
    bx.set_title("Starboard fins, side view (red: slipstream edges, green: wing plane)",
                 fontsize=9)
    bx.legend(handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    if title:
        fig.suptitle(title, fontsize=10)
    return _save_png(fig, path)
