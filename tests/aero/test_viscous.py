"""Tests of aero.viscous: the strip-wise 2-D corrections of Eq. 6 and the body drag.

A nearly 2-D wing: rectangular NACA 0015, semispan 10 m, chord 0.5 m (AR 40), full-span 30 %
flaps, 12 x 10 panels per semispan; V = 10 m/s, rho = 1.225 (Re ~ 3.4e5). Section data:
Sheldahl & Klimas (1981), SAND80-2114, NACA 0015 (c_d(90 deg) = 1.8).
"""

from __future__ import annotations

import numpy as np
import pytest

from aero.airfoil import (
    flap_increments,
    load_section,
    section_coefficients,
    thin_airfoil_flap_effectiveness,
)
from aero.geometry import AeroGeometry, Body, ControlSurface, LiftingSurface, SurfaceKind
from aero.mesh import build_mesh
from aero.panel import PanelSystem, deflected_normals
from aero.viscous import (
    CD_CROSSFLOW_DIAMOND,
    CD_CROSSFLOW_ROUND,
    MU_AIR_PAS,
    body_parasite_drag,
    viscous_correction,
)

RHO, SPEED, CHORD, SEMI = 1.225, 10.0, 0.5, 10.0
Q, AREA = 0.5 * RHO * SPEED**2, 2 * SEMI * CHORD
RE = RHO * SPEED * CHORD / MU_AIR_PAS
TAU = float(thin_airfoil_flap_effectiveness(0.3))  # 0.661 (Glauert)


def _mesh(section="naca0015", grid="12x10"):
    flaps = (ControlSurface("flap_r", 0.3, 0.0, 1.0, 1, 0.7),
             ControlSurface("flap_l", 0.3, 0.0, 1.0, -1, 0.7))
    wing = LiftingSurface("wing", SurfaceKind.WING, (0.0, 0.0, 0.0), SEMI, CHORD, CHORD,
                          section, control_surfaces=flaps)
    return build_mesh(AeroGeometry(surfaces=(wing,)), grid)


MESH = _mesh()


def _air(alpha_deg, beta_deg=0.0):
    """Air velocity relative to the vehicle, FRD: body moves along (cos a cos b, sin b,
    sin a cos b)."""
    a, b = np.radians(alpha_deg), np.radians(beta_deg)
    return -SPEED * np.array([np.cos(a) * np.cos(b), np.sin(b), np.sin(a) * np.cos(b)])


def _solve(alpha_deg, deflection_deg=(0.0, 0.0), beta_deg=0.0, mesh=MESH, **kw):
    v = _air(alpha_deg, beta_deg)
    system = PanelSystem.build(mesh, v / SPEED)
    onset = np.broadcast_to(v, (1, mesh.n_panels, 3))
    delta = np.radians(np.atleast_2d(deflection_deg))
    gamma = system.circulation(onset, deflected_normals(mesh, delta[0]))
    force = system.bound_loads(gamma, onset, RHO)
    return force, onset, gamma, viscous_correction(mesh, force, onset, delta, RHO, **kw), v


def _coeffs(force, v):
    """(C_L, C_D) of the summed panel forces: lift along V x Y, drag along V."""
    total = force.sum(axis=(0, 1))
    e_l = np.cross(v, [0.0, 1.0, 0.0]) / SPEED
    return total @ e_l / (Q * AREA), total @ (v / SPEED) / (Q * AREA)


def test_lift_direction_flat_plate():
    force, _, gamma, res, v = _solve(5.0)
    assert np.all(gamma > 0)  # positive alpha -> positive ring strengths
    assert force.sum(axis=(0, 1))[2] < 0  # lift up: -Z in FRD
    assert np.all(res.lift_dir[..., 2] < -0.99) and np.all(res.cl_inviscid > 0)
    np.testing.assert_allclose(res.lift_dir @ v, 0.0, atol=1e-12)
    np.testing.assert_allclose(res.drag_dir, np.broadcast_to(v / SPEED, res.drag_dir.shape))
    np.testing.assert_allclose(res.q_local_Pa, Q)


@pytest.mark.parametrize("alpha_deg", [2.0, 5.0])
def test_small_alpha_changes_lift_little(alpha_deg):
    # S&K NACA 0015 slope 0.55 per 5 deg = 6.30/rad ~ 2 pi: C_l,v = C_l,i within 2 %
    force, _, _, res, v = _solve(alpha_deg)
    cl_i, cd_i = _coeffs(force, v)
    cl_v, cd_v = _coeffs(res.panel_force_N, v)
    assert cl_i == pytest.approx(2 * np.pi * np.radians(alpha_deg) * 40 / 42, rel=0.05)  # AR 40
    assert cl_v == pytest.approx(cl_i, rel=0.02)
    _, cd0 = section_coefficients(load_section("naca0015"), res.alpha_eff_rad, RE)
    np.testing.assert_allclose(res.cd_viscous, cd0)  # ~0.01: profile drag added
    assert cd_v - cd_i == pytest.approx(np.mean(cd0), rel=0.02)


def test_stall_at_30_deg():
    force, _, _, res, v = _solve(30.0)
    cl_i, _ = _coeffs(force, v)
    cl_v, cd_v = _coeffs(res.panel_force_N, v)
    assert cl_i > 2.5 and cl_v < 0.4 * cl_i  # ~2.9 inviscid vs ~0.85 (S&K post-stall)
    assert cd_v > 0.4


def test_90_deg_normal_plate():
    # the paper (Sec. V, Fig. 19): C_L 7.4 uncorrected vs 0.55 corrected, C_D ~ 2.2 at 90 deg
    force, _, _, res, v = _solve(90.0)
    cl_i, cd_i = _coeffs(force, v)
    cl_v, cd_v = _coeffs(res.panel_force_N, v)
    _, cd90 = section_coefficients(load_section("naca0015"), np.pi / 2, RE)
    assert cd90 == pytest.approx(1.8)  # S&K
    np.testing.assert_allclose(res.alpha_eff_rad, np.pi / 2)
    assert cl_i > 5.0 and abs(cl_v) < 0.15  # inviscid ~5.9, corrected c_l(90) = 0.09
    # deep stall: the section drag replaces the inviscid strip drag, so the corrected drag
    # is c_d(90) exactly (the panel method's KJ force along the flow is not kept)
    assert cd_i > 0.1
    assert cd_v == pytest.approx(cd90, rel=1e-6)
    # Eq. 6 literally: alpha_eff = C_l,i/2 pi ~ 53 deg leaves lift ~1 (the paper's residual)
    _, _, _, lin, _ = _solve(90.0, inversion="linear")
    np.testing.assert_allclose(lin.alpha_eff_rad, lin.cl_inviscid / (2 * np.pi))
    assert 0.7 < _coeffs(lin.panel_force_N, v)[0] < 1.2


def test_full_circle_matches_linear_below_stall():
    _, _, _, full, _ = _solve(6.0)
    _, _, _, lin, _ = _solve(6.0, inversion="linear")
    np.testing.assert_allclose(full.alpha_eff_rad, lin.alpha_eff_rad, rtol=0.01)
    with pytest.raises(ValueError):
        _solve(6.0, inversion="cubic")


def test_reversed_flow_uses_back_half_of_table():
    _, _, _, res, _ = _solve(170.0)
    assert np.all(np.degrees(res.alpha_eff_rad) > 160)  # S&K c_l(170) = -0.85
    assert np.all(res.cl_viscous < -0.5)


def test_still_air_no_correction():
    force, onset, _, _, _ = _solve(5.0)
    force2 = np.concatenate([force, np.zeros_like(force)])
    onset2 = np.concatenate([onset, np.zeros_like(onset)])
    res = viscous_correction(MESH, force2, onset2, np.zeros((2, 2)), RHO)
    for name in ("panel_force_N", "extra_force_N", "cl_inviscid", "cl_viscous", "cd_viscous",
                 "alpha_eff_rad", "q_local_Pa", "lift_dir", "drag_dir"):
        arr = getattr(res, name)
        assert np.all(np.isfinite(arr)) and np.all(arr[1] == 0.0), name
    assert np.all(res.cl_viscous[0] > 0)


def test_flap_at_zero_alpha():
    delta = np.radians(10.0)
    force, _, _, res, v = _solve(0.0, (10.0, 10.0))
    cl_thin = 2 * np.pi * TAU * delta  # 0.725
    assert _coeffs(force, v)[0] == pytest.approx(cl_thin, rel=0.15)  # 3-D panel: ~0.90
    # alpha_eff ~ 0: the 3-D induced angle and the flap discretisation leave -0.4..-0.5 deg
    # mid-span (~0.07 tau delta), -1.7 deg at the tip strip (0.26 tau delta)
    assert np.mean(np.abs(res.alpha_eff_rad)) < 0.1 * TAU * delta
    assert np.all(np.abs(res.alpha_eff_rad) < 0.3 * TAU * delta)
    cl_b, _ = section_coefficients(load_section("naca0015"), res.alpha_eff_rad, RE)
    inc = flap_increments(0.3, delta)
    np.testing.assert_allclose(res.cl_viscous, cl_b + inc.dcl0, atol=1e-12)


def test_flap_effectiveness_saturates():
    cl = {d: _coeffs(_solve(0.0, (d, d))[3].panel_force_N, _air(0.0))[0]
          for d in (2.0, 10.0, 30.0, 40.0)}
    per_deg_low = (cl[10.0] - cl[2.0]) / 8.0  # ~0.065 per deg
    per_deg_high = (cl[40.0] - cl[30.0]) / 10.0  # ~0.006 per deg
    assert per_deg_low > 0.05 and per_deg_high < 0.25 * per_deg_low


def test_flap_stall_ramp_to_dclmax():
    _, _, _, res, _ = _solve(30.0, (20.0, 20.0))
    assert np.all(np.degrees(res.alpha_eff_rad) > 11.0 + 5.0)  # beyond stall (11) + ramp
    cl_b, cd_b = section_coefficients(load_section("naca0015"), res.alpha_eff_rad, RE)
    inc = flap_increments(0.3, np.radians(20.0))
    np.testing.assert_allclose(res.cl_viscous - cl_b, inc.dclmax, atol=1e-12)  # 0.556
    np.testing.assert_allclose(res.cd_viscous - cd_b, inc.dcd0, atol=1e-12)


def test_distribution_conserves_strip_load_and_chord_shares():
    for alpha, defl in ((8.0, (5.0, -5.0)), (0.0, (0.0, 0.0))):
        _, _, _, res, _ = _solve(alpha, defl)
        qa = res.q_local_Pa * MESH.strip_chord_m * MESH.strip_width_m
        strip_f = (((res.cl_viscous - res.cl_inviscid) * qa)[..., None] * res.lift_dir
                   + (res.cd_viscous * qa)[..., None] * res.drag_dir)
        per_strip = np.zeros_like(strip_f)
        np.add.at(per_strip, (slice(None), MESH.strip), res.extra_force_N)
        np.testing.assert_allclose(per_strip, strip_f, atol=1e-9)
    # alpha = 0, no flap: zero lift, so drag goes by panel chord (10 equal panels: 1/10 each)
    share = res.extra_force_N[0, :, 0] / strip_f[0, MESH.strip, 0]
    np.testing.assert_allclose(share, 0.1, atol=1e-6)


def test_mirror_symmetry_and_stacked_cases():
    a = _solve(5.0, (10.0, -4.0), beta_deg=6.0)[3]
    b = _solve(5.0, (-4.0, 10.0), beta_deg=-6.0)[3]
    mirror = np.array([1.0, -1.0, 1.0])
    cen = MESH.ring_m.mean(axis=1)
    pair = np.argmin(np.linalg.norm(cen[:, None] - (cen * mirror)[None], axis=2), axis=1)
    np.testing.assert_allclose(b.panel_force_N[0, pair], a.panel_force_N[0] * mirror,
                               rtol=1e-8, atol=1e-9)
    s_pair = MESH.strip[pair][np.r_[True, MESH.strip[1:] != MESH.strip[:-1]]]
    for name in ("cl_inviscid", "cl_viscous", "cd_viscous", "alpha_eff_rad"):
        np.testing.assert_allclose(getattr(b, name)[0, s_pair], getattr(a, name)[0],
                                   rtol=1e-8, atol=1e-12)
    assert np.all(a.cl_viscous[0, MESH.strip_span_dir[:, 1] > 0] != 0)
    # K cases in one call equal the cases one at a time (density per case too)
    f1, on, _, r1, _ = _solve(5.0, (10.0, 10.0))
    f2, _, _, r2, _ = _solve(5.0, (-6.0, 3.0))
    both = viscous_correction(MESH, np.concatenate([f1, f2]), np.concatenate([on, on]),
                              np.radians([[10.0, 10.0], [-6.0, 3.0]]), np.array([RHO, RHO]))
    np.testing.assert_allclose(both.panel_force_N, np.concatenate(
        [r1.panel_force_N, r2.panel_force_N]), rtol=1e-12, atol=1e-12)


def test_cambered_section_keeps_camber():
    mesh = _mesh("naca4412", "coarse")
    force, _, _, res, v = _solve(0.0, mesh=mesh)
    assert abs(_coeffs(force, v)[0]) < 1e-9  # flat panels: no inviscid lift at alpha 0
    cl0, _ = section_coefficients(load_section("naca4412"), 0.0, RE)
    assert cl0 > 0.3  # NACA 4412 c_l(0) ~ 0.45 (Abbott & von Doenhoff: alpha_L0 ~ -4 deg)
    np.testing.assert_allclose(res.cl_viscous, cl0, rtol=1e-6)


def test_body_parasite_drag():
    body = Body(length_m=1.5, width_m=0.2, nose_x_m=0.5, cruciform_width_m=0.2,
                frontal_area_m2=0.02, cd_frontal=0.1)
    v = np.array([[-20.0, 0.0, 0.0], [0.0, 0.0, -20.0], [-10.0, 10.0, 0.0], [0.0, 0.0, 0.0]])
    d = body_parasite_drag(body, v, RHO)
    q = 0.5 * RHO * 400.0
    np.testing.assert_allclose(d[0], [-q * 0.02 * 0.1, 0, 0])  # axial: q S_f C_Df along V
    np.testing.assert_allclose(d[1], [0, 0, -q * 1.5 * 0.2 * CD_CROSSFLOW_DIAMOND])
    # 45 deg: q S_f C_Df cos^2 axially, q S_side C_Dc sin^2 normally
    q45 = q / 2  # |V| = 10 sqrt(2)
    np.testing.assert_allclose(d[2], [-q45 / 2 * 0.002, q45 / 2 * 0.3 * CD_CROSSFLOW_DIAMOND, 0])
    np.testing.assert_array_equal(d[3], 0.0)
    round_body = Body(1.5, 0.2, 0.5, 0.1, 0.0314, 0.1)
    assert body_parasite_drag(round_body, v[1], RHO)[0, 2] == pytest.approx(
        -q * 0.3 * CD_CROSSFLOW_ROUND)
    assert body_parasite_drag(body, v[1], RHO, cd_crossflow=0.0)[0, 2] == 0.0
    np.testing.assert_array_equal(body_parasite_drag(None, v, RHO), 0.0)


def test_shared_onset_rows_give_the_same_bits():
    """Cases that share an onset (the control cases of ``aero.cases``) may pass it once with
    ``onset_case``: the loads and the corrections are the same bits as with a full onset."""
    v = _air(8.0, 3.0)
    system = PanelSystem.build(MESH, v / SPEED)
    rows = np.stack([np.broadcast_to(v, (MESH.n_panels, 3)),
                     np.broadcast_to(_air(12.0), (MESH.n_panels, 3))])
    case = np.array([0, 1, 0, 0, 1])
    delta = np.radians([[0.0, 0.0], [0.0, 0.0], [10.0, 0.0], [0.0, -15.0], [5.0, 5.0]])
    onset = rows[case]
    gamma = system.circulation(onset, deflected_normals(MESH, delta))
    full = system.bound_loads(gamma, onset, RHO)
    shared = system.bound_loads(gamma, rows, RHO, case)
    np.testing.assert_array_equal(shared, full)
    a = viscous_correction(MESH, full, onset, delta, RHO)
    b = viscous_correction(MESH, full, rows, delta, RHO, onset_case=case)
    for name in a.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)


def test_memoised_flap_increments_equal_fresh_ones():
    """The memo of ``aero.viscous`` returns what ``flap_increments`` gives, for the same
    values only (a changed deflection is computed afresh)."""
    from aero.viscous import _flap_increments

    cf = MESH.strip_flap_chord_fraction[None]
    delta = np.radians([[0.0], [5.0], [-25.0]]) * np.ones((1, MESH.n_strips))
    for d in (delta, delta.copy(), delta * 0.5):
        got, fresh = _flap_increments(cf, d), flap_increments(cf, d)
        for name in ("dcl0", "dclmax", "dcd0"):
            np.testing.assert_array_equal(getattr(got, name), getattr(fresh, name))


def test_compiled_strip_steps_are_the_numpy_forms_bit_for_bit():
    """``_along_strip_dirs`` and ``_shared_extra`` (compiled) give the bits of the numpy
    operations they replace (einsum over gathered strip directions; the share formula)."""
    from aero.viscous import _along_strip_dirs, _shared_extra

    rng = np.random.default_rng(9)
    k, n, s = 33, 200, 41
    strip = np.sort(rng.integers(0, s, n))
    f_inv = rng.normal(size=(k, n, 3)) * np.exp(2.0 * rng.normal(size=(k, n, 3)))
    f_inv[:, ::9] = 0.0
    f_inv[:, ::7, 1] = -0.0
    e_l, e_d = rng.normal(size=(k, s, 3)), rng.normal(size=(k, s, 3))
    e_l[:, ::5] = 0.0
    fl, fd = _along_strip_dirs(f_inv, e_l, e_d, strip)
    assert fl.tobytes() == np.einsum("kpc,kpc->kp", f_inv, e_l[:, strip]).tobytes()
    assert fd.tobytes() == np.einsum("kpc,kpc->kp", f_inv, e_d[:, strip]).tobytes()
    sign_l = np.sign(rng.normal(size=(k, s)))
    denom, omb = rng.uniform(0.1, 3.0, (k, s)), rng.uniform(0.0, 1.0, (k, s))
    chord_share, f_strip = rng.uniform(0.0, 1.0, n), rng.normal(size=(k, s, 3))
    extra, total = _shared_extra(f_inv, fl, sign_l, denom, omb, chord_share, f_strip, strip)
    share = sign_l[:, strip] * fl / denom[:, strip] + omb[:, strip] * chord_share[None]
    want = share[..., None] * f_strip[:, strip]
    assert extra.tobytes() == want.tobytes()
    assert total.tobytes() == (f_inv + want).tobytes()
