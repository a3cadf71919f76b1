"""Zoned mesh of the whole vehicle (paper Sec. III, Figs. 11-12)."""

from __future__ import annotations

import numpy as np
import pytest

from aero.geometry import SurfaceKind
from aero.mesh import NAMED_GRIDS, Grid, SlipstreamEdge, build_mesh
from twing_sim.vehicle.model import load_vehicle


def _edges(radius):
    return (SlipstreamEdge(0.607, 0.0, radius), SlipstreamEdge(-0.607, 0.0, radius))


def _wing_strips(mesh):
    s = np.flatnonzero(mesh.strip_surface == mesh.surfaces.index("wing"))
    ring = mesh.ring_m[np.isin(mesh.strip, s) & mesh.trailing]
    return np.sort(np.r_[ring[:, 0, 1], ring[:, 1, 1]])


@pytest.mark.parametrize("name", ["coarse", "medium", "fine"])
def test_named_grids(twing, name):
    n_span, n_chord = NAMED_GRIDS[name]  # paper, Table 3: 18x3, 32x6, 62x12 per semispan
    mesh = build_mesh(twing.aero, name, _edges(0.236))
    wing = mesh.strip_surface == mesh.surfaces.index("wing")
    assert wing.sum() == 2 * n_span
    assert np.all(np.bincount(mesh.strip)[np.flatnonzero(wing)] == n_chord)
    np.testing.assert_allclose(np.linalg.norm(mesh.normal, axis=1), 1.0)
    assert set(mesh.surfaces) >= {"wing", "canard", "fin", "body_vertical"}


def test_grid_spec_parsing():
    assert Grid.parse("24x5") == Grid(24, 5)
    assert Grid.parse("medium") == Grid(32, 6)
    with pytest.raises(ValueError, match="NxM"):
        Grid.parse("dense")


def test_zone_boundaries_follow_the_slipstream_edges(twing):
    """Panel edges sit on both slipstream edges, the body sides and the tips; the panel
    count per zone is fixed by the reference, so moving the edge only stretches panels."""
    ref = _edges(0.236)
    a = build_mesh(twing.aero, "medium", _edges(0.236), ref)
    b = build_mesh(twing.aero, "medium", _edges(0.260), ref)
    assert a.n_panels == b.n_panels
    for mesh, r in ((a, 0.236), (b, 0.260)):
        y = _wing_strips(mesh)
        for edge in (0.607 - r, 0.607 + r, -0.607 - r, -0.607 + r, 0.1, -0.1, 1.0885):
            assert np.min(np.abs(y - edge)) < 1e-9
    moved = np.abs(a.control_point_m - b.control_point_m).max()
    assert 0.0 < moved < 0.03  # a small, smooth deformation


def test_canard_stations_are_the_wings(twing):
    mesh = build_mesh(twing.aero, "medium", _edges(0.236))
    canard = np.flatnonzero(mesh.strip_surface == mesh.surfaces.index("canard"))
    ring = mesh.ring_m[np.isin(mesh.strip, canard) & mesh.trailing]
    y_canard = np.unique(np.round(np.r_[ring[:, 0, 1], ring[:, 1, 1]], 12))
    y_wing = _wing_strips(mesh)
    inner = y_canard[np.abs(y_canard) < 0.3745 - 1e-9]
    assert all(np.min(np.abs(y_wing - y)) < 1e-9 for y in inner)


def test_control_surfaces_flagged_behind_the_hinge(twing):
    mesh = build_mesh(twing.aero, "medium", _edges(0.236))
    k = mesh.control_names.index("elevon_starboard")
    flagged = mesh.control_weight[:, k] > 0
    assert flagged.any()
    assert np.all(mesh.control_point_m[flagged, 1] > 0)  # starboard only
    x_hinge = -0.7 * 0.336  # 30 % chord elevon: hinge at 70 % chord
    assert np.all(mesh.control_point_m[flagged, 0] < x_hinge)
    assert np.all((mesh.control_weight >= 0) & (mesh.control_weight <= 1 + 1e-12))
    # a panel edge on the hinge line
    wing = mesh.strip_surface[mesh.strip] == mesh.surfaces.index("wing")
    lead = mesh.ring_m[wing, 0, 0]
    quarter_behind_hinge = x_hinge - 0.25 * (0.3 * 0.336 / 2)  # 2 of 6 panels on the elevon
    assert np.min(np.abs(lead - quarter_behind_hinge)) < 1e-9


def test_nofins_vehicle_and_wing_alone(twing):
    nofins = load_vehicle("twing-nofins")
    mesh = build_mesh(nofins.aero, "coarse")
    assert "fin" not in mesh.surfaces
    kinds = {s.kind for s in nofins.aero.surfaces}
    assert SurfaceKind.FIN not in kinds
    full = build_mesh(twing.aero, "coarse")
    assert full.n_panels > mesh.n_panels
