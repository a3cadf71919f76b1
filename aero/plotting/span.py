"""The spanwise-load sheet of one solved flight condition (``twing-sim aero plot --condition``).

Section lift per unit span c_l q c (N/m), inviscid and with the viscous corrections (Eq. 6),
of the lifting surfaces of an :class:`aero.cases.ConditionResult` (its fundamental case by
default): horizontal surfaces (wing, canard) against y (starboard), vertical ones (fins)
against -z (up), one line per side where a surface is mirrored. Drawn with Fig. 22's
``plotting_panel.draw_lift``; same rules as :mod:`aero.plotting.propeller` (matplotlib only when
drawing, atomic writes).

Integrated over the strip widths, a line's lift is the sum of its strips' panel forces along
their lift directions e_L (``ViscousResult.lift_dir``): c_l,i q A by the definition of c_l,i,
and for the viscous loads c_l,v q A because the extra load of a strip lies along e_L and e_D
and its panel shares sum to one (``aero.viscous``, step 5).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aero.mesh import Mesh
from aero.plotting.panel import _strip_centres, draw_lift, section_lift
from aero.plotting.propeller import _figure, _save_png

__all__ = ["SpanwiseLoad", "plot_spanwise_sheet", "spanwise_loads"]

_AXIS_LABELS = {"y": "y (starboard), m", "-z": "-z (up), m"}


@dataclass(frozen=True, eq=False)
class SpanwiseLoad:
    """Section lift along one surface (one side of a mirrored vertical surface).

    ``strips``: mesh strip indices ordered along ``span_m``, the strip centres' coordinate
    ``coordinate`` ("y" or "-z"), m; ``width_m`` the strip widths; lift per unit span, N/m.
    """

    surface: str
    side: str  # "" (one line), "port" or "starboard"
    coordinate: str
    strips: np.ndarray
    span_m: np.ndarray
    width_m: np.ndarray
    lift_inviscid_Npm: np.ndarray
    lift_viscous_Npm: np.ndarray

    @property
    def total_inviscid_N(self) -> float:
        return float(np.sum(self.lift_inviscid_Npm * self.width_m))

    @property
    def total_viscous_N(self) -> float:
        return float(np.sum(self.lift_viscous_Npm * self.width_m))


def spanwise_loads(mesh: Mesh, viscous, surfaces: Sequence[str], case: int = 0
                   ) -> tuple[SpanwiseLoad, ...]:
    """The section lift of each of ``surfaces`` (names in ``mesh.surfaces``) in load case
    ``case`` of ``viscous`` (``ConditionResult.strips["viscous"]``)."""
    centres = _strip_centres(mesh)
    out = []
    for name in surfaces:
        if name not in mesh.surfaces:
            raise ValueError(f"surface {name!r} is not in the mesh (surfaces: "
                             f"{', '.join(mesh.surfaces)})")
        strips = np.flatnonzero(mesh.strip_surface == mesh.surfaces.index(name))
        span_dir = np.abs(mesh.strip_span_dir[strips])
        vertical = bool(np.mean(span_dir[:, 2]) > np.mean(span_dir[:, 1]))
        coord = -centres[:, 2] if vertical else centres[:, 1]
        y = centres[strips, 1]
        if vertical and np.any(y < 0.0) and np.any(y > 0.0):
            groups = [("port", strips[y < 0.0]), ("starboard", strips[y > 0.0])]
        else:
            groups = [("", strips)]
        for side, sel in groups:
            sel = sel[np.argsort(coord[sel], kind="stable")]
            li, lv = section_lift(mesh, viscous, sel, case)
            out.append(SpanwiseLoad(name, side, "-z" if vertical else "y", sel, coord[sel],
                                    mesh.strip_width_m[sel], li, lv))
    return tuple(out)


def plot_spanwise_sheet(mesh: Mesh, loads: Sequence[SpanwiseLoad], path, title: str = ""
                        ) -> Path:
    """One panel per surface of ``loads`` (``spanwise_loads``), written as a PNG to ``path``."""
    names = list(dict.fromkeys(ld.surface for ld in loads))
    if not names:
        raise ValueError("no surface to draw")
    fig = _figure(9.0, 3.2 * len(names) + 0.6)
    axes = fig.subplots(len(names), 1, squeeze=False)[:, 0]
    for ax, name in zip(axes, names, strict=True):
        for ld in (ld for ld in loads if ld.surface == name):
            draw_lift(ax, mesh, ld.strips, ld.span_m, ld.lift_inviscid_Npm, ld.lift_viscous_Npm,
                      xlabel=_AXIS_LABELS[ld.coordinate],
                      label=f"{ld.side} " if ld.side else "")
        ax.set_title(name, fontsize=9)
        ax.legend(title="shaded: slipstream zone", fontsize=7, title_fontsize=7)
    fig.suptitle("Section lift per unit span" + (f"\n{title}" if title else ""), fontsize=10)
    return _save_png(fig, path)
