"""Figures of the propeller solution (the paper's Figs. 5, 6, 8 and 9), written as PNG files.

matplotlib is imported inside the functions (``import aero.plotting.propeller`` stays cheap) and the
figures are built on :class:`matplotlib.figure.Figure` objects, never on pyplot's global
state; if no backend was chosen, the non-interactive Agg backend is selected. Every file is
written to a temporary name in its folder and renamed when complete, so a figure is never
half-written. SI units in every label.

Disc view ("view looking forward", as the paper's Figs. 5-6): the observer stands behind the
disc and looks forward along the thrust axis, with the vehicle's top (body -Z, or for a
thrust axis along Z the body +X) upward on the page. For a thrust axis along body +X that
puts body +Y (starboard) on the observer's right and body -Z at the top; a right-handed
rotor then turns clockwise on the page, a left-handed one counter-clockwise.
"""

from __future__ import annotations

import os
import secrets
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from aero.propeller import PropellerSolution, disc_stations, solve
from aero.slipstream import SlipstreamProfile

__all__ = [
    "axial_reference_solution",
    "plot_inplane_loads",
    "plot_slipstream_profiles",
    "plot_thrust_difference",
]

_DPI = 120


# --------------------------------------------------------------------------- helpers
def _figure(width_in: float, height_in: float):
    """A pyplot-free Figure (Agg canvas); selects Agg only if no backend has been chosen."""
    import matplotlib  # noqa: PLC0415 (lazy: keep ``import aero.plotting.propeller`` cheap)

    get = getattr(matplotlib.rcParams, "_get_backend_or_none", None)
    if get is not None and get() is None and "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=(width_in, height_in), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save_png(fig, path) -> Path:
    """Write ``fig`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    folder = path.parent
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with open(tmp, "xb") as fh:  # mode from the umask, like any new file
            fig.savefig(fh, format="png", dpi=_DPI)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _view_axes(frame: np.ndarray) -> tuple[np.ndarray, np.ndarray, str, str]:
    """Page axes of the "view looking forward": (right, up) unit vectors in body FRD, labels.

    Looking along the thrust axis e1 with "up" the vehicle's top (body -Z projected into the
    disc; body +X if the thrust axis is along Z): right = e1 x up.
    """
    e1 = frame[0]
    up_ref = np.array([0.0, 0.0, -1.0]) if abs(e1[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    up = up_ref - np.dot(up_ref, e1) * e1
    up /= np.linalg.norm(up)
    right = np.cross(e1, up)
    names = ("+X", "+Y (starboard)", "+Z")

    def label(vec: np.ndarray) -> str:
        i = int(np.argmax(np.abs(vec)))
        if abs(vec[i]) > 0.999:
            name = names[i] if vec[i] > 0 else names[i].replace("+", "-").replace(
                "(starboard)", "(port)")
            if i == 2:
                name = "+Z (down)" if vec[i] > 0 else "-Z (up)"
            return f"body {name}"
        return "in-disc direction " + np.array2string(vec, precision=2)

    return right, up, label(right), label(up)


def _disc_grid(solution: PropellerSolution):
    """Page coordinates of the element corners (n_r+1, n_psi+1) and centres (n_r, n_psi)."""
    m = solution.model
    r_edges, _, _ = disc_stations(solution)
    dpsi = 2.0 * np.pi / m.n_azimuth
    psi_edges = np.concatenate([m.psi_rad - 0.5 * dpsi, [m.psi_rad[-1] + 0.5 * dpsi]])
    right, up, xlabel, ylabel = _view_axes(m.frame)
    e2, e3 = m.frame[1], m.frame[2]

    def page(r, psi):
        er = np.cos(psi)[..., None] * e2 + np.sin(psi)[..., None] * e3
        return r * (er @ right), r * (er @ up)

    rr, pp = np.meshgrid(r_edges, psi_edges, indexing="ij")
    xc, yc = page(rr, pp)
    rm, pm = np.meshgrid(m.r_m, m.psi_rad, indexing="ij")
    xm, ym = page(rm, pm)
    return (xc, yc), (xm, ym, rm, pm), (right, up), (xlabel, ylabel)


def _rotation_note(solution: PropellerSolution, right: np.ndarray, up: np.ndarray) -> str:
    """'clockwise' / 'counter-clockwise' on the page for this rotor in this view."""
    m = solution.model
    # blade at psi = 0 (along e2) moves along e_psi(0) = sign * e3
    e_r, e_psi = m.frame[1], m.propeller.rotation.sign * m.frame[2]
    cross = (e_r @ right) * (e_psi @ up) - (e_r @ up) * (e_psi @ right)
    return "counter-clockwise" if cross > 0 else "clockwise"


def _decorate_disc(ax, solution, right, up, labels) -> None:
    m = solution.model
    radius = m.propeller.radius_m
    t = np.linspace(0.0, 2.0 * np.pi, 181)
    for rad in (radius, m.propeller.hub_radius_m):
        ax.plot(rad * np.cos(t), rad * np.sin(t), color="0.3", lw=0.8)
    ax.set_aspect("equal")
    lim = 1.12 * radius
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel(f"{labels[0]} [m]  (viewer's right)")
    ax.set_ylabel(f"{labels[1]} [m]")
    turn = _rotation_note(solution, right, up)
    ax.annotate(f"rotation: {turn}\n({m.propeller.rotation.value}-handed about thrust axis)",
                xy=(0.01, 0.01), xycoords="axes fraction", fontsize=8, va="bottom")


def _condition_text(solution: PropellerSolution, index: int) -> str:
    return (f"{solution.rpm[index]:.0f} rev/min, axial inflow "
            f"{solution.axial_inflow_mps[index]:.2f} m/s, in-plane inflow "
            f"{solution.inplane_inflow_mps[index]:.2f} m/s")


def _need_elements(solution: PropellerSolution, what: str) -> None:
    if solution.dT_dr_Npm is None or solution.dFip_dr_Npm is None:
        raise ValueError(f"{what} needs a solution solved with store_elements=True")


# --------------------------------------------------------------------------- Fig. 5
def axial_reference_solution(solution: PropellerSolution) -> PropellerSolution:
    """The non-azimuthal reference of Fig. 5: the same propeller at the same rpm and the same
    axial inflow at the disc centre, with the in-plane flow (and body rates) removed."""
    m = solution.model
    velocity = solution.axial_inflow_mps[:, None] * m.frame[0][None, :]
    return solve(m, velocity, rpm=solution.rpm, cg_m=m.propeller.position_m,
                 density_kgpm3=solution.density_kgpm3, store_elements=True)


def plot_thrust_difference(solution: PropellerSolution,
                           axial_solution: PropellerSolution | None, path,
                           *, index: int = 0, title: str | None = None) -> Path:
    """Fig. 5: dT/dr of the full-azimuth solution minus the non-azimuthal one, on the disc.

    ``axial_solution`` is the same propeller solved at the same rpm with the velocity
    projected onto the thrust axis (store_elements=True); None computes it
    (:func:`axial_reference_solution`). ``index`` picks the condition. Returns the PNG path.
    """
    _need_elements(solution, "plot_thrust_difference")
    if axial_solution is None:
        axial_solution = axial_reference_solution(solution)
    _need_elements(axial_solution, "plot_thrust_difference (axial solution)")
    full = solution.dT_dr_Npm[index]
    ref = axial_solution.dT_dr_Npm[min(index, axial_solution.dT_dr_Npm.shape[0] - 1)]
    diff = full - ref.mean(axis=1, keepdims=True)
    (xc, yc), _, (right, up), labels = _disc_grid(solution)
    fig = _figure(7.0, 6.0)
    ax = fig.add_subplot()
    lim = float(np.max(np.abs(diff))) or 1.0
    mesh = ax.pcolormesh(xc, yc, diff, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="flat")
    cbar = fig.colorbar(mesh, ax=ax, shrink=0.85)
    cbar.set_label("dT/dr (azimuthal) - dT/dr (non-azimuthal) [N/m], all blades")
    _decorate_disc(ax, solution, right, up, labels)
    name = solution.model.propeller.name
    ax.set_title(title or (
        f"Fig. 5: thrust around the disc, azimuthal - non-azimuthal, {name}\n"
        f"view looking forward (from behind the disc)\n{_condition_text(solution, index)}"),
        fontsize=9)
    return _save_png(fig, path)


# --------------------------------------------------------------------------- Fig. 6
def plot_inplane_loads(solution: PropellerSolution, path, *, index: int = 0,
                       title: str | None = None) -> Path:
    """Fig. 6: in-plane load per unit radius (all blades) around the disc, colour map plus
    arrows along the local load direction (tangential, opposing the rotation)."""
    _need_elements(solution, "plot_inplane_loads")
    m = solution.model
    load = solution.dFip_dr_Npm[index]
    (xc, yc), (xm, ym, _rm, pm), (right, up), labels = _disc_grid(solution)
    fig = _figure(7.0, 6.0)
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(xc, yc, load, cmap="viridis", shading="flat")
    cbar = fig.colorbar(mesh, ax=ax, shrink=0.85)
    cbar.set_label("in-plane load per unit radius [N/m], all blades")
    # direction opposing the rotation: -e_psi = -sign (cos psi e3 - sin psi e2)
    sign = m.propeller.rotation.sign
    e2, e3 = m.frame[1], m.frame[2]
    d = -sign * (np.cos(pm)[..., None] * e3 - np.sin(pm)[..., None] * e2)
    u, v = (d @ right) * load, (d @ up) * load
    step_r = max(1, m.n_radial // 6)
    step_p = max(1, m.n_azimuth // 18)
    sel = (slice(step_r // 2, None, step_r), slice(0, None, step_p))
    ax.quiver(xm[sel], ym[sel], u[sel], v[sel], color="white", edgecolor="black",
              linewidth=0.3, pivot="mid", angles="xy", width=0.004)
    _decorate_disc(ax, solution, right, up, labels)
    ax.set_title(title or (
        f"Fig. 6: in-plane loads around the disc, {m.propeller.name}\n"
        "view looking forward (from behind the disc); arrows oppose the rotation\n"
        f"{_condition_text(solution, index)}"), fontsize=9)
    return _save_png(fig, path)


# --------------------------------------------------------------------------- Figs. 8-9
def _row(a, index: int) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a if a.ndim == 1 else a[index]


def plot_slipstream_profiles(profiles: Sequence[SlipstreamProfile | None],
                             labels: Sequence[str], path, *,
                             solutions: Sequence[PropellerSolution] | None = None,
                             index: int = 0, title: str | None = None) -> list[Path]:
    """Figs. 8-9: slipstream axial v'_ia and tangential v'_it velocity against the contracted
    radius r' (solid), with the at-disc v_ia(r), v_it(r) (dashed) when ``solutions`` (one per
    profile) are given. A profile may be None (only the disc curve is drawn).

    ``path``: one path (one figure, two panels) or a pair (axial figure, tangential figure).
    ``index`` picks the condition of batched profiles. Returns the written paths.
    """
    if len(labels) != len(profiles):
        raise ValueError(f"{len(profiles)} profiles but {len(labels)} labels")
    if solutions is not None and len(solutions) != len(profiles):
        raise ValueError(f"{len(profiles)} profiles but {len(solutions)} solutions")
    paths = [path] if isinstance(path, (str, os.PathLike)) else list(path)
    if len(paths) not in (1, 2):
        raise ValueError("path must be one file or a pair (axial, tangential)")
    panels = [("axial", "v'_ia", "v_ia", "slipstream axial induced velocity [m/s]"),
              ("tangential", "v'_it", "v_it",
               "slipstream tangential induced velocity [m/s]\n(positive with the rotation)")]
    if len(paths) == 1:
        fig = _figure(11.0, 4.8)
        figs = [fig]
        axes = list(fig.subplots(1, 2))
    else:
        figs = [_figure(7.0, 5.0), _figure(7.0, 5.0)]
        axes = [f.add_subplot() for f in figs]
    styles = ["-", "--", "-.", ":"]
    for k, (prof, label) in enumerate(zip(profiles, labels, strict=True)):
        colour = f"C{k % 10}"
        marker = "o" if k % 2 == 0 else "x"
        disc = None
        if solutions is not None:
            r, va, vt = disc_stations(solutions[k])
            disc = (r, va[index], vt[index])
        for p, ax in enumerate(axes):
            if prof is not None:
                rp = _row(prof.r_prime_m, index)
                vp = _row(prof.v_ia_prime if p == 0 else prof.v_it_prime, index)
                ax.plot(rp, vp, styles[0], color=colour, marker=marker, ms=3, lw=1.4,
                        label=f"{label}: {panels[p][1]}(r') slipstream")
            if disc is not None:
                ax.plot(disc[0], disc[1 + p], styles[1 + (k % 3)], color=colour, lw=1.0,
                        alpha=0.8, label=f"{label}: {panels[p][2]}(r) at the disc")
    for p, ax in enumerate(axes):
        ax.set_xlabel("radius r' (slipstream) or r (disc) [m]")
        ax.set_ylabel(panels[p][3])
        ax.grid(True, alpha=0.3)
        ax.set_xlim(left=0.0)
        ax.legend(fontsize=7, loc="best")
        fig_no = 8 + p
        ax.set_title(title or f"Fig. {fig_no}: propeller slipstream {panels[p][0]} "
                     "induced velocity", fontsize=9)
    if len(paths) == 1:
        return [_save_png(figs[0], paths[0])]
    return [_save_png(f, q) for f, q in zip(figs, paths, strict=True)]
