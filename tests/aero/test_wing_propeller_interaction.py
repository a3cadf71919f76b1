"""The wing's vortex system at the propeller discs (issue 15, ``CaseSettings.model``)."""

import math

import numpy as np
import pytest

from aero import propeller as P
from aero.cases import CaseSettings, FlightCondition, solve_condition, wing_induced_inflow
from aero.geometry import (
    AeroGeometry,
    BladeTable,
    EngineCurve,
    LiftingSurface,
    Propeller,
    Rotation,
    SurfaceKind,
)
from aero.mesh import Grid, build_mesh
from aero.panel import PanelSystem, induced_velocity, panel_core_radius


def _segment(p, a, b):
    """Katz & Plotkin (Low-Speed Aerodynamics, 2nd ed., Eq. 10.115): velocity of a unit
    straight vortex segment a -> b at p."""
    r1, r2 = p - a, p - b
    c = np.cross(r1, r2)
    r0 = b - a
    return c / (4 * np.pi * c @ c) * (r0 @ (r1 / np.linalg.norm(r1) - r2 / np.linalg.norm(r2)))


def _semi_infinite(p, a, d):
    """A unit vortex from a to infinity along the unit d (the segment's limit, Eq. 2.68)."""
    r = p - a
    c = np.cross(d, r)
    return c / (4 * np.pi * c @ c) * (1.0 + (r @ d) / np.linalg.norm(r))


def _one_panel_wing():
    wing = LiftingSurface(name="w", kind=SurfaceKind.WING, root_le_m=(0.0, 0.0, 0.0),
                          semispan_m=1.0, root_chord_m=0.2, tip_chord_m=0.2, section="naca0012",
                          mirrored=False)
    return build_mesh(AeroGeometry(surfaces=(wing,)), Grid(1, 1), ())


def test_induced_velocity_is_a_biot_savart_horseshoe():
    mesh = _one_panel_wing()
    assert panel_core_radius(mesh)[0] < 0.02
    system = PanelSystem.build(mesh, np.array([-1.0, 0.0, 0.0]))  # wake aft along -x
    a, b, c, d = mesh.ring_m[0]
    aft = np.array([-1.0, 0.0, 0.0])
    points = np.array([[0.3, 0.5, 0.0], [0.2, 0.2, -0.1], [0.1, 1.4, 0.3], [-0.6, 0.5, 0.2]])
    ours = induced_velocity(system, np.array([[2.0]]), points)[0]
    for p, v in zip(points, ours, strict=True):
        ref = 2.0 * (_segment(p, a, b) + _segment(p, b, c) + _semi_infinite(p, c, aft)
                     - _semi_infinite(p, d, aft) + _segment(p, d, a))
        # the kernel's filament core (CORE_FRACTION of the 0.2 m side) smooths by < 0.3 % here
        np.testing.assert_allclose(v, ref, rtol=5e-3, atol=1e-6)


def test_upwash_ahead_of_a_long_wing_is_the_bound_vortex_s():
    # A wing of aspect ratio 100 at 4 deg: at mid-span, d ahead of the bound vortex, the upwash
    # is that of a 2-D point vortex of the local circulation, Gamma / (2 pi d) (Katz & Plotkin
    # Eq. 2.71); the trailing sheet (~Gamma / (4 b) there) is 0.8 % of it.
    c, semi = 0.2, 10.0
    wing = LiftingSurface(name="w", kind=SurfaceKind.WING, root_le_m=(0.0, 0.0, 0.0),
                          semispan_m=semi, root_chord_m=c, tip_chord_m=c, section="naca0012")
    geom = AeroGeometry(surfaces=(wing,), propellers=(_propeller((0.1, 0.0, 0.0)),))
    mesh = build_mesh(geom, Grid(40, 1), ())
    vel = P.flight_condition_velocity(10.0, math.radians(4.0), 0.0)
    system = PanelSystem.build(mesh, -vel / 10.0)
    gamma = system.circulation(-np.broadcast_to(vel, mesh.control_point_m.shape))
    mid = np.argmin(np.abs(mesh.control_point_m[:, 1]))
    d = 0.1 - mesh.ring_m[mid, 0, 0]  # disc x minus the bound segment's x
    up = -wing_induced_inflow(system, gamma, geom)[0, 0, 2]  # -z is up (FRD)
    assert up == pytest.approx(abs(gamma[0, mid]) / (2 * np.pi * d), rel=0.02)
    assert up > 0.0


def _propeller(position, rpm=9000.0):
    blade = BladeTable(np.array([0.2, 0.5, 0.75, 1.0]), np.array([0.15, 0.15, 0.13, 0.08]),
                       np.radians([45.0, 30.0, 24.0, 18.0]))
    big = 1e6
    gov = EngineCurve("gov", np.array([0.0, rpm * 0.999, rpm * 1.001, 4 * rpm]),
                      np.array([big, big, 0.0, 0.0]), np.array([big, big, 0.0, 0.0]), big)
    return Propeller("p", 0.24, 4, 0.02, Rotation.RIGHT, "naca4406", blade, position,
                     engine=gov)


def _tunnel(models):
    wing = LiftingSurface(name="wing", kind=SurfaceKind.WING, root_le_m=(0.0, 0.0, 0.0),
                          semispan_m=0.7, root_chord_m=0.24, tip_chord_m=0.24, section="naca0015")
    geom = AeroGeometry(surfaces=(wing,), propellers=(_propeller((0.12, 0.3, 0.0)),),
                        reference_area_m2=0.336)
    cond = FlightCondition(40.0, math.radians(6.0), 0.0, 1.0)
    return {m: solve_condition(geom, cond, CaseSettings(grid="coarse", model=m)) for m in models}


def test_default_model_turns_the_propeller_inflow_with_the_wing_upwash():
    r = _tunnel(("paper", "default"))
    paper, default = (r[m].strips["propellers"][0] for m in ("paper", "default"))
    # paper: the free stream's in-plane component V sin(alpha) alone
    assert paper.inplane_inflow_mps[0] == pytest.approx(40.0 * math.sin(math.radians(6.0)),
                                                        rel=1e-9)
    # default: the lifting wing behind adds upwash (a larger in-plane inflow), so the
    # propeller's normal force (its lift, -z) grows
    assert default.inplane_inflow_mps[0] > 1.1 * paper.inplane_inflow_mps[0]
    assert -default.force_body_N[0, 2] > -paper.force_body_N[0, 2]


def test_paper_model_is_the_unchanged_method_without_propellers():
    # no propeller: both models are the same computation, bit for bit
    wing = LiftingSurface(name="wing", kind=SurfaceKind.WING, root_le_m=(0.0, 0.0, 0.0),
                          semispan_m=0.7, root_chord_m=0.24, tip_chord_m=0.24, section="naca0015")
    geom = AeroGeometry(surfaces=(wing,))
    cond = FlightCondition(30.0, math.radians(5.0), 0.0, 0.0)
    a, b = (solve_condition(geom, cond, CaseSettings(grid="coarse", model=m))
            for m in ("paper", "default"))
    np.testing.assert_array_equal(a.viscous_force_N, b.viscous_force_N)


def test_paper_model_reproduces_the_published_method_with_propellers(twing):
    # the twing in cruise (30 m/s, 7.3 deg, throttle 0.137, coarse grid): the loads of the code
    # before CaseSettings.model existed (main at cbaa8d5), to the power match's tolerance (its
    # 1e-7 on the power; solver 0.4.3's match, no longer clamping the power law's exponent at
    # 8, stops elsewhere inside it: 7e-8 relative here, and 0.4.4's) ...
    r = solve_condition(twing.aero, FlightCondition(30.0, math.radians(7.3), 0.0, 0.137),
                        CaseSettings(grid="coarse", model="paper"))
    np.testing.assert_allclose(r.viscous_force_N[0, [0, 2]],
                               [32.31060034287073, -261.38196401828725], rtol=2e-7)
    np.testing.assert_allclose(r.viscous_moment_Nm[0, 1], 6.074239074024972, rtol=2e-7)
    np.testing.assert_allclose(r.propeller_force_N[0, [0, 2]],
                               [16.422754823771342, -2.5545619347795516], rtol=2e-7)
    # ... and solver 0.4.4's own values to the last bits (any change of the paper's model
    # shows here; 0.4.4's seeded and extrapolated match ends moved 0.4.3's by <= 7.1e-11)
    np.testing.assert_allclose(r.viscous_force_N[0, [0, 2]],
                               [32.31060271925152, -261.38196450515704], rtol=1e-12)
    np.testing.assert_allclose(r.viscous_moment_Nm[0, 1], 6.074239040229224, rtol=1e-12)
    np.testing.assert_allclose(r.propeller_force_N[0, [0, 2]],
                               [16.42275720149077, -2.5545619906993573], rtol=1e-12)
    d = solve_condition(twing.aero, FlightCondition(30.0, math.radians(7.3), 0.0, 0.137),
                        CaseSettings(grid="coarse"))
    assert d.propeller_force_N[0, 2] < r.propeller_force_N[0, 2]  # more normal force (up)
