"""A simple software render of the vehicle for ``render_mode="rgb_array"``: two orthographic
views (side: north-up, front: east-up) of the planforms of the lifting surfaces, the body
axis and the reference point, drawn with matplotlib's Agg canvas (no screen)."""

from __future__ import annotations

import numpy as np

from twing_sim.plant.quaternion import quat_to_matrix


def _outlines(vehicle) -> list[np.ndarray]:
    """Body-frame (FRD, m) polygons: each surface's planform (mirrored ones twice) and the
    body axis, as (k, 3) arrays."""
    shapes = []
    for s in vehicle.aero.surfaces:
        le = np.array(s.root_le_m, dtype=float)
        span = np.array([0.0, 0.0, float(s.span_sign)]) if s.vertical \
            else np.array([0.0, 1.0, 0.0])
        sweep = -np.tan(s.sweep_le_rad) * s.semispan_m  # FRD x forward: sweep moves aft
        tip = le + s.semispan_m * span + np.array([sweep, 0.0, 0.0])
        poly = np.array([le, tip, tip - [s.tip_chord_m, 0, 0], le - [s.root_chord_m, 0, 0]])
        shapes.append(poly)
        if s.mirrored and not s.vertical:
            shapes.append(poly * np.array([1.0, -1.0, 1.0]))
    b = vehicle.aero.body
    shapes.append(np.array([[b.nose_x_m, 0.0, 0.0], [b.nose_x_m - b.length_m, 0.0, 0.0]]))
    return shapes


def render_rgb(vehicle, state_row: np.ndarray, reference_ned_m: np.ndarray,
               size_px: tuple[int, int] = (480, 240)) -> np.ndarray:
    """(height, width, 3) uint8 image of the vehicle at ``state_row`` (13,) with the
    reference point marked; views centred on the vehicle, 3 m across."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = size_px
    fig = Figure(figsize=(w / 80, h / 80), dpi=80)
    canvas = FigureCanvasAgg(fig)
    r = quat_to_matrix(np.asarray(state_row[6:10], dtype=float))
    pos = np.asarray(state_row[0:3], dtype=float)
    shapes = [pos + poly @ r.T for poly in _outlines(vehicle)]
    for k, (axis, name) in enumerate(((0, "north"), (1, "east"))):
        ax = fig.add_subplot(1, 2, k + 1)
        for poly in shapes:
            closed = np.vstack([poly, poly[:1]]) if len(poly) > 2 else poly
            ax.plot(closed[:, axis], -closed[:, 2], color="tab:blue", lw=1.5)
        ax.plot(reference_ned_m[axis], -reference_ned_m[2], "x", color="tab:red")
        ax.set_xlim(pos[axis] - 1.5, pos[axis] + 1.5)
        ax.set_ylim(-pos[2] - 1.5, -pos[2] + 1.5)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{name} m", fontsize=7)
        ax.tick_params(labelsize=6)
    ax.set_title(f"height {-pos[2]:.1f} m", fontsize=7)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
