"""Tests of aero/slipstream.py: Eqs. 1-5 and 8 of the paper (Sec. II, Sec. IV).

Reference numbers: "paper" = /work/shared/paper/tailsitter-wing-propeller-aero.txt,
"DESIGN" = the reference figures of DESIGN.md.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aero.geometry import Rotation, frd_to_aero_axes
from aero.slipstream import (
    SLIPSTREAM_VALIDITY_LIMIT,
    SlipstreamModel,
    SlipstreamProfile,
    contracted_radii,
    development_factor,
    glauert_induced_velocity,
    glauert_uniform_profile,
    inside_slipstream,
    slipstream_from_disc,
    slipstream_profiles,
    slipstream_valid,
    slipstream_velocity,
    validity_ratio,
)

FT = 0.3048  # m per ft (exact)
IN = 0.0254  # m per in (exact)
LBF = 4.4482216152605  # N per lbf (exact)
R_DEMO = 12.5 * IN  # DESIGN: demonstrator propeller diameter 0.635 m = 25 in
S_DEMO = 1.6 * FT  # DESIGN: disc to wing mid-chord, 1.6 ft


# ------------------------------------------------------------------ Eq. 1
def test_development_factor_limits_and_demonstrator_figure():
    assert development_factor(0.0, 0.3) == pytest.approx(1.0)  # at the disc
    assert development_factor(1e9, 0.3) == pytest.approx(2.0)  # fully developed
    # DESIGN: s = 1.6 ft, R = 12.5 in -> k_d ~ 1.84
    assert development_factor(S_DEMO, R_DEMO) == pytest.approx(1.84, abs=0.005)
    assert development_factor(np.array([0.0, 1e9]), 0.3).shape == (2,)


# ------------------------------------------------------------------ Eq. 2
def _profile(n=12, r_hub=0.04, radius=R_DEMO):
    r = np.linspace(r_hub, radius, n)
    v = 10.0 + 8.0 * np.sin(np.pi * (r - r_hub) / (radius - r_hub))
    return r, v


@pytest.mark.parametrize("v_x", [0.0, 5.0, 30.0])
def test_contraction_conserves_mass_annulus_by_annulus(v_x):
    r, v = _profile()
    kd = 1.84
    con = contracted_radii(r, v, v_x, kd)
    assert not con.guarded
    vbar = 0.5 * (v[1:] + v[:-1])
    disc = np.pi * np.diff(r**2) * (v_x + vbar)
    wing = np.pi * np.diff(con.r_prime_m**2) * (v_x + kd * vbar)
    np.testing.assert_allclose(wing, disc, rtol=1e-9)
    assert con.r_prime_m[0] == r[0]  # r'_1 = nacelle radius


def test_contraction_uniform_hover_analytic():
    r = np.linspace(0.0, 0.3, 9)  # hub radius 0
    for kd in (1.3, 1.84, 2.0):
        con = contracted_radii(r, np.full(9, 12.0), 0.0, kd)
        # mass conservation of the whole tube: R'^2 k_d v = R^2 v -> R' = R / sqrt(k_d)
        assert con.r_prime_m[-1] == pytest.approx(0.3 / np.sqrt(kd), rel=1e-12)


def test_contraction_kd_one_is_none():
    r, v = _profile()
    np.testing.assert_allclose(contracted_radii(r, v, 3.0, 1.0).r_prime_m, r, rtol=1e-12)


def test_contraction_guard_reversed_flow_is_reported_and_finite():
    r, v = _profile()
    # condition 0: hover; 1: vortex-ring descent (2V_x + 2v < 0 < 2V_x + 2 k_d v, K_v < 0);
    # 2: no flow at all (0/0)
    vx = np.array([0.0, -12.0, 0.0])
    vi = np.stack([v, np.full_like(v, 8.0), np.zeros_like(v)])
    con = contracted_radii(r, vi, vx, 1.84)
    assert con.r_prime_m.shape == (3, r.size) and con.k_v.shape == (3, r.size - 1)
    np.testing.assert_array_equal(con.guarded, [False, True, True])
    assert np.all(np.isfinite(con.r_prime_m))
    assert np.all(con.k_v[1:] == 1.0)  # guarded annuli are left uncontracted
    np.testing.assert_allclose(con.r_prime_m[1:], np.broadcast_to(r, (2, r.size)))


def test_contraction_windmilling_expands_and_clips():
    r, _ = _profile()
    con = contracted_radii(r, np.full(r.size, -3.0), 20.0, 1.84)  # K_v > 1: expansion, valid
    assert not con.guarded and con.r_prime_m[-1] > r[-1]
    con = contracted_radii(r, np.full(r.size, -20.0 / 1.84 + 1e-9), 20.0, 1.84)  # den -> 0+
    assert con.guarded and np.all(np.isfinite(con.r_prime_m))


# ------------------------------------------------------------------ Eq. 3
def test_profiles_angular_momentum_and_axial_growth():
    r, v = _profile()
    vt = 0.3 * v
    kd = 1.84
    con = contracted_radii(r, v, 2.0, kd)
    va_p, vt_p = slipstream_profiles(r, con.r_prime_m, v, vt, kd)
    np.testing.assert_allclose(vt_p * con.r_prime_m, 2.0 * vt * r, rtol=1e-12)
    np.testing.assert_allclose(va_p, kd * v, rtol=1e-15)
    # hub radius 0: r/r' taken as 1 at the axis, everything finite
    r0 = np.linspace(0.0, 0.3, 5)
    c0 = contracted_radii(r0, np.full(5, 9.0), 0.0, 2.0)
    _, vt0 = slipstream_profiles(r0, c0.r_prime_m, np.full(5, 9.0), np.full(5, 1.0), 2.0)
    assert np.all(np.isfinite(vt0)) and vt0[0] == 2.0


# ------------------------------------------------------------------ Eq. 4
def _uniform_profile(va=20.0, vt=5.0, edge=0.3, r1=0.03, n=6):
    return np.linspace(r1, edge, n), np.full(n, va), np.full(n, vt)


def test_eq4_signs_literally_in_aero_axes():
    """Paper Eq. 4 in aero axes (x aft, y starboard, z up), theta from +y toward +z.

    The thrust points forward: axis = -x_aero. "Clockwise viewed from the front" = seen by a
    viewer ahead of the vehicle looking aft, i.e. looking along +x_aero; a rotation that looks
    clockwise to a viewer looking along +x is right-handed about +x (thumb away from the eye),
    hence LEFT-handed about the thrust axis -x: Rotation.LEFT (sign -1), matching
    aero.geometry ("RIGHT ... seen from the front turns counter-clockwise"). Its swirl turns
    with the blades: e_theta = (0, -sin, cos), the dominant (upper) signs of Eq. 4.
    """
    rp, va, vt = _uniform_profile()
    theta = np.linspace(0.0, 2.0 * np.pi, 13)
    r = 0.2
    pts = np.stack([np.full_like(theta, 0.4), r * np.cos(theta), r * np.sin(theta)], -1)
    V = np.array([3.0, -1.0, 2.0])
    axis = np.array([-1.0, 0.0, 0.0])
    cw = slipstream_velocity(pts, 0.0, axis, rp, va, vt, Rotation.LEFT.sign, freestream=V)
    np.testing.assert_allclose(cw[:, 0], V[0] + 20.0)  # v_x = V_x + v'_ia
    np.testing.assert_allclose(cw[:, 1], V[1] - 5.0 * np.sin(theta), atol=1e-12)
    np.testing.assert_allclose(cw[:, 2], V[2] + 5.0 * np.cos(theta), atol=1e-12)
    ccw = slipstream_velocity(pts, 0.0, axis, rp, va, vt, Rotation.RIGHT.sign, freestream=V)
    np.testing.assert_allclose(ccw[:, 0], V[0] + 20.0)
    np.testing.assert_allclose(ccw[:, 1], V[1] + 5.0 * np.sin(theta), atol=1e-12)
    np.testing.assert_allclose(ccw[:, 2], V[2] - 5.0 * np.cos(theta), atol=1e-12)


def test_eq4_frame_independent_frd_vs_aero():
    rp, va, vt = _uniform_profile()
    rng = np.random.default_rng(1)
    centre = np.array([0.1, 0.6, 0.0])  # starboard propeller, thrust +X_frd
    pts_frd = centre + rng.uniform(-0.4, 0.4, (50, 3))
    v_frd = slipstream_velocity(pts_frd, centre, [1, 0, 0], rp, va, vt, -1.0)
    v_aero = slipstream_velocity(
        frd_to_aero_axes(pts_frd), frd_to_aero_axes(centre), [-1, 0, 0], rp, va, vt, -1.0
    )
    np.testing.assert_allclose(frd_to_aero_axes(v_frd), v_aero, atol=1e-12)
    assert np.any(np.linalg.norm(v_frd, axis=-1) > 0)


def test_eq4_mirror_edge_nacelle_and_upstream():
    rp, va, vt = _uniform_profile(edge=0.3, r1=0.03)
    axis = np.array([0.0, 0.0, 1.0])
    pts = np.array([[0.2, 0, -0.5], [0.31, 0, -0.5], [0.0, 0, -0.5], [0.015, 0, -0.5],
                    [0.2, 0, 0.5]])  # fmt: skip
    v = slipstream_velocity(pts, 0.0, axis, rp, va, vt, 1.0)
    np.testing.assert_allclose(v[0], [0.0, 5.0, -20.0])  # z x x = +y swirl, axial -axis
    np.testing.assert_array_equal(v[1], 0.0)  # outside the contracted edge
    np.testing.assert_allclose(v[2], [0.0, 0.0, -20.0])  # on the axis: axial only
    np.testing.assert_allclose(v[3], [0.0, 2.5, -20.0])  # solid-body swirl inside r'_1
    np.testing.assert_array_equal(v[4], 0.0)  # ahead of the disc
    # mirror image in the plane x = 0 (contains the axis) with the mirrored rotation
    vm = slipstream_velocity(pts * [-1, 1, 1], 0.0, axis, rp, va, vt, -1.0)
    np.testing.assert_allclose(vm, v * [-1, 1, 1], atol=1e-15)
    np.testing.assert_array_equal(inside_slipstream(pts, 0.0, axis, 0.3), [1, 0, 1, 1, 0])


def test_eq4_batch_shapes():
    B, P, n = 4, 7, 6
    rng = np.random.default_rng(2)
    rp = np.sort(rng.uniform(0.02, 0.3, (B, n)), -1)
    va, vt = rng.uniform(5, 20, (B, n)), rng.uniform(0, 5, (B, n))
    pts = rng.uniform(-0.3, 0.3, (B, P, 3))
    sign = np.array([1.0, -1.0, 1.0, -1.0])[:, None]
    v = slipstream_velocity(pts, 0.0, [-1, 0, 0], rp[:, None], va[:, None], vt[:, None], sign)
    assert v.shape == (B, P, 3)
    for b in range(B):
        vb = slipstream_velocity(pts[b], 0.0, [-1, 0, 0], rp[b], va[b], vt[b], sign[b, 0])
        np.testing.assert_allclose(v[b], vb, atol=1e-14)
    prof = SlipstreamProfile(rp[:, None], va[:, None], vt[:, None], rp[:, -1], np.zeros(B, bool))
    np.testing.assert_array_equal(prof.velocity(pts, 0.0, [-1, 0, 0], sign), v)


# ------------------------------------------------------------------ Eq. 5
def test_validity_ratio():
    kd = development_factor(S_DEMO, R_DEMO)
    vi = 0.5 * 89.5 * FT  # paper Sec. IV: 2 v_ia = 89.5 ft/s in hover
    assert validity_ratio(0.0, 0.0, kd * vi, R_DEMO, S_DEMO) == 0.0
    # DESIGN: hover in a 20 ft/s crosswind normal to the axis (Figs. 8-9) -> valid, ~0.37
    ratio = validity_ratio(20 * FT, 0.0, kd * vi, R_DEMO, S_DEMO)
    assert 0.3 < ratio < 0.45 and slipstream_valid(20 * FT, 0.0, kd * vi, R_DEMO, S_DEMO)
    # paper Sec. IV: the "unflyable" 104.6 ft/s crosswind -> ratio ~ 1.9, invalid
    assert validity_ratio(104.6 * FT, 0.0, kd * vi, R_DEMO, S_DEMO) > 1.5
    assert not slipstream_valid(104.6 * FT, 0.0, kd * vi, R_DEMO, S_DEMO)
    assert validity_ratio(1.0, -30.0, 10.0, R_DEMO, S_DEMO) == np.inf
    assert validity_ratio(np.zeros((3, 2)), 1.0, 2.0, 0.3, 0.5).shape == (3, 2)
    assert SLIPSTREAM_VALIDITY_LIMIT == 0.5


# ------------------------------------------------------------------ Eq. 8
def test_glauert_hover_figure():
    # paper Sec. IV: disc loading 9.53 lb/ft^2, standard sea level -> 2 v_ia = 89.5 ft/s
    disc_loading_pa = 9.53 * LBF / FT**2
    rho = 0.0023769 * 14.593902937 / FT**3  # slug/ft^3 -> kg/m^3 (= 1.2250)
    v = glauert_induced_velocity(disc_loading_pa * 2.0, rho, 2.0, 0.0, 0.0)
    assert 2.0 * v / FT == pytest.approx(89.5, rel=0.005)


def test_glauert_analytic_limits_and_sign():
    T, rho, A = 150.0, 1.225, 0.3167
    w = T / (2 * rho * A)
    V = np.array([0.0, 5.0, 20.0, 60.0])
    axial = glauert_induced_velocity(T, rho, A, V, 0.0)
    np.testing.assert_allclose(axial * (V + axial), w, rtol=1e-12)  # v (V + v) = T/(2 rho A)
    edge = glauert_induced_velocity(T, rho, A, V, np.pi / 2)
    np.testing.assert_allclose(edge**2 * (edge**2 + V**2), w**2, rtol=1e-12)
    np.testing.assert_allclose(glauert_induced_velocity(-T, rho, A, V, 0.0),
                               -glauert_induced_velocity(T, rho, A, -V, 0.0))  # fmt: skip
    assert glauert_induced_velocity(0.0, rho, A, 10.0, 0.3) == 0.0


def test_glauert_descent_and_windmilling_branches():
    T, rho, A = 100.0, 1.225, 0.3167
    vh = glauert_induced_velocity(T, rho, A, 0.0, 0.0)
    assert vh == pytest.approx(np.sqrt(T / (2 * rho * A)), rel=1e-14)
    # axial descent V = -D (momentum theory, e.g. Leishman ch. 2): D = 1.5 v_h lies in the
    # vortex-ring range -> the normal-state continuation u(u - 1.5) = 1, u = 2;
    # D = 2.5 v_h: windmill-brake root u(2.5 - u) = 1, smaller root u = 0.5
    v = glauert_induced_velocity(T, rho, A, np.array([-1.5, -2.5]) * vh, 0.0)
    np.testing.assert_allclose(v / vh, [2.0, 0.5], rtol=1e-12)
    # windmilling in forward flight, small negative thrust: v -> T / (2 rho A V), not -V
    v = glauert_induced_velocity(-1.0, rho, A, 30.0, 0.0)
    assert v == pytest.approx(-1.0 / (2 * rho * A * 30.0), rel=0.01)


@settings(max_examples=300, deadline=None)
@given(st.floats(-500, 500), st.floats(-80, 80), st.floats(0.0, np.pi), st.floats(0.01, 2.0))
def test_glauert_root_property(T, V, a, A):
    v = glauert_induced_velocity(T, 1.225, A, V, a)
    assert np.isfinite(v) and (v == 0.0 or np.sign(v) == np.sign(T))
    w = abs(T) / (2 * 1.225 * A)
    if w < 1e-3:  # tiny thrust in descent: the reference np.roots is ill-conditioned there
        return
    c = np.cos(a) * np.sign(T)
    roots = np.roots([1.0, 2 * V * c, V * V, 0.0, -w * w])
    real = roots[np.abs(roots.imag) <= 1e-6 * np.abs(roots).max()].real
    assert abs(v) == pytest.approx(real[real > 0].min(), rel=1e-6)  # smallest positive root


# ------------------------------------------------------------------ Glauert profile, selection
def test_glauert_uniform_profile_and_selection():
    rp, va, vt = glauert_uniform_profile(0.3 / np.sqrt(2), 12.0, 5)
    assert rp.shape == (5,) and np.all(va == 24.0) and np.all(vt == 0.0)
    r, v = _profile()
    thrust = np.array([100.0, 200.0])
    prof = slipstream_from_disc(
        SlipstreamModel.GLAUERT, r, np.stack([v, v]), 0.0, 0.0, 1.84,
        thrust_N=thrust, density_kgpm3=1.225,
    )  # fmt: skip
    vi = glauert_induced_velocity(thrust, 1.225, np.pi * r[-1] ** 2, 0.0, 0.0)
    np.testing.assert_allclose(prof.edge_radius_m, r[-1] / np.sqrt(2), rtol=1e-12)  # hover
    np.testing.assert_allclose(prof.v_ia_prime, np.broadcast_to(2 * vi[:, None], (2, r.size)))
    assert prof.r_prime_m.shape == (2, r.size) and not prof.guarded.any()
    be = slipstream_from_disc("blade_element", r, v, 0.2 * v, 3.0, 1.84)
    con = contracted_radii(r, v, 3.0, 1.84)
    np.testing.assert_allclose(be.r_prime_m, con.r_prime_m)
    assert be.edge_radius_m == con.r_prime_m[-1] and be.v_it_prime.shape == (r.size,)
    with pytest.raises(ValueError, match="thrust_N"):
        slipstream_from_disc(SlipstreamModel.GLAUERT, r, v, 0.0, 0.0, 1.84)


# ------------------------------------------------------------------ properties
@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-60, 60), min_size=2, max_size=12),
    st.floats(-60, 60),
    st.floats(1.0, 2.0),
    st.floats(0.0, 0.05),
)
def test_contraction_property_finite_monotone(v_list, v_x, kd, r_hub):
    v = np.array(v_list)
    r = np.linspace(r_hub, 0.3, v.size)
    con = contracted_radii(r, v, v_x, kd)
    assert np.all(np.isfinite(con.r_prime_m)) and np.all(np.diff(con.r_prime_m) > 0)
    va, vt = slipstream_profiles(r, con.r_prime_m, v, 0.1 * v, kd)
    assert np.all(np.isfinite(va)) and np.all(np.isfinite(vt))
    pts = np.stack([np.linspace(-0.4, 0.4, 9), np.full(9, 0.05), np.full(9, -0.2)], -1)
    vel = slipstream_velocity(pts, 0.0, [0, 0, 1], con.r_prime_m, va, vt, 1.0)
    assert np.all(np.isfinite(vel))


def test_eq4_shared_frame_gives_the_same_bits():
    """``slipstream_velocity(..., frame=slipstream_frame(...))`` (the frame made once per mesh,
    ``aero.cases``) equals the call that makes it, bit for bit."""
    from aero.slipstream import slipstream_frame

    rng = np.random.default_rng(7)
    pts = rng.normal(size=(1, 200, 3)) * 0.4
    centre, axis = np.array([0.3, 0.25, 0.0]), np.array([1.0, 0.0, 0.05])
    rp = np.sort(rng.uniform(0.02, 0.3, size=(9, 1, 12)), axis=-1)
    va, vt = rng.normal(size=(9, 1, 12)), rng.normal(size=(9, 1, 12))
    want = slipstream_velocity(pts, centre, axis, rp, va, vt, -1.0)
    got = slipstream_velocity(None, None, None, rp, va, vt, -1.0,
                              frame=slipstream_frame(pts, centre, axis))
    assert got.tobytes() == want.tobytes()
