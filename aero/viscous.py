"""Strip-wise 2-D viscous corrections of the panel loads (paper Sec. III, Fig. 13, Eq. 6).

For each chordwise strip and load case (vectorised over K cases and S strips):

1. Section velocity V: the mean onset (freestream + rates + slipstream, no induced part) over
   the strip's bound-segment midpoints, less its component along ``strip_span_dir``;
   q = rho |V|^2 / 2, A = chord x width, e_D = V/|V|, e_L = V x s/|V| (the direction of the
   Kutta-Joukowski force of a positive ring strength: a flat plate at alpha > 0 lifts along
   e_L, -Z on a horizontal surface). Strips with |V| < ``STILL_AIR_MPS`` get no correction,
   zero coefficients, zero directions and zero extra force.
2. C_l,i = (sum of the strip's panel forces) . e_L / (q A).
3. delta = strip_control_weight @ deflection; C_l0,i = a0 tau(c_f/c) delta (thin-airfoil
   flap theory), section slope a0 = 2 pi cos(sweep) (simple sweep theory for a swept fin,
   ``strip_sweep_rad``; 2 pi on every shipped surface); x = (C_l,i - C_l0,i)/a0 is Eq. 6's
   alpha_eff. No camber term: the panels of ``aero.mesh`` are flat, so a strip's inviscid
   zero-lift angle is set by its flap alone and a cambered section's camber enters through
   its table at alpha_eff (the geometric-equivalent angle). Adding C_l0 = -a0 alpha_L0(table)
   here would cancel the camber; do that only if cambered panels are ever meshed.
   ``inversion="linear"`` uses alpha_eff = x literally (the paper). The default,
   ``"full_circle"``, uses alpha_eff = atan2(x, cos alpha_geo), alpha_geo the strip's
   geometric angle (e_D against ``strip_chord_dir``): the panel method imposes the exact
   boundary condition, so its 2-D inviscid lift is 2 pi sin(alpha) and this inverts it
   exactly in 2-D (atan2(sin a, cos a) = a), equals Eq. 6 to O(alpha^3) below stall, keeps
   the induced-angle reduction and is continuous over the whole circle. The literal form
   maps 90 deg to ~(C_l,i/2 pi) rad ~ 52-57 deg (lift ~1 left at 90 deg, the cause of the
   paper's residual C_L ~ 0.55, Sec. V) and reversed flow to forward-flow angles.
   alpha_eff is wrapped to [-pi, pi).
4. C_l,v = c_l(alpha_eff, Re) + dCl, C_d,v = c_d(alpha_eff, Re) + dcd0(delta) (Mach 0,
   Re = rho |V| c / mu); dCl = dcl0(delta) between the base stall angles (``stall_angles``,
   interpolated in log10 Re), ramping linearly over ``STALL_RAMP_RAD`` beyond either stall
   angle to the DATCOM dclmax(delta), then held out to +-180 deg (flap effectiveness
   saturates: flap stall shows in the results).
5. Extra strip force (C_l,v - C_l,i) q A e_L + (C_d,v - w C_d,i) q A e_D: in attached flow (w =
   0) the inviscid force along e_D, the induced drag, is kept; past stall (w ramping to 1 over
   ``STALL_RAMP_RAD`` beyond the stall angle, as the flap increment) the section's drag replaces
   the inviscid strip drag, since the 2-D data already hold the whole separated-flow drag
   (without this a plate at 90 deg would carry the panel method's spurious KJ force along the
   flow on top of c_d(90) = 1.8). Shared among the strip's panels as their inviscid loads along
   e_L (the paper's simpler option), blended toward panel-chord shares as the strip's lift
   vanishes: share_p = beta F_p.e_L/L + (1 - beta) c_p/c, with beta = |L| / max(sum_p |F_p.e_L|,
   1e-3 q A), so shares stay bounded when panel loads cancel, all shares are inviscid when the
   panel loads have one sign and the strip lift is not ~0, and all are chord shares at zero
   lift.

``body_parasite_drag``: the fuselage's frontal-area (and cross-flow) drag, Hoerner-style.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba as nb
import numpy as np
import scipy.sparse

from aero.airfoil import (
    flap_increments,
    load_section,
    section_coefficients,
    stall_angles,
    thin_airfoil_flap_effectiveness,
)
from aero.geometry import Body
from aero.kernel_cache import JIT
from aero.mesh import Mesh
from aero.vec import cross

MU_AIR_PAS = 1.7894e-5  # sea-level ISA dynamic viscosity
STILL_AIR_MPS = 1e-6  # strips slower than this get no correction
STALL_RAMP_RAD = np.radians(5.0)  # dcl0 -> dclmax ramp beyond the base stall angles
LIFT_FLOOR = 1e-3  # C_l scale below which the extra load goes by chord shares
#: Cross-flow drag coefficients on the body side area (length x width), Hoerner, Fluid-Dynamic
#: Drag (1965), Ch. 3: circular cylinder 1.2 (subcritical, infinite), ~1.1 at finite length;
#: square/diamond sections 1.5-2.0 (corner vs face first): 1.5 taken for the diamond body.
CD_CROSSFLOW_ROUND = 1.1
CD_CROSSFLOW_DIAMOND = 1.5


@dataclass(frozen=True, eq=False)
class ViscousResult:
    """Corrected loads. Panel arrays (K, P, 3), N; strip arrays (K, S) or (K, S, 3).

    Attributes:
        panel_force_N: corrected total force on each panel = inviscid + extra.
        extra_force_N: the viscous extra load on each panel.
        cl_inviscid, cl_viscous, cd_viscous: C_l,i, C_l,v, C_d,v (0 in still air).
        alpha_eff_rad: effective section angle of attack, [-pi, pi).
        q_local_Pa: strip dynamic pressure.
        lift_dir, drag_dir: unit e_L, e_D (zero in still air).
    """

    panel_force_N: np.ndarray
    extra_force_N: np.ndarray
    cl_inviscid: np.ndarray
    cl_viscous: np.ndarray
    cd_viscous: np.ndarray
    alpha_eff_rad: np.ndarray
    q_local_Pa: np.ndarray
    lift_dir: np.ndarray
    drag_dir: np.ndarray


@functools.lru_cache(maxsize=16)
def _section_data(name: str):
    table = load_section(name)
    a_pos, a_neg, _, _ = stall_angles(table)
    return table, np.log10(table.reynolds), a_pos, a_neg


_FLAP_MEMO: dict = {}  # the last few (c_f/c, deflections) -> FlapIncrements
_FLAP_MEMO_SIZE = 4


def _flap_increments(chord_fraction: np.ndarray, delta: np.ndarray):
    """``flap_increments`` memoised on the exact values: the strips' c_f/c and the cases'
    deflections (K, S) are the same for every condition that shares a mesh, and the ~40
    small array operations of the correlations cost more than the look-up. Read-only."""
    key = (chord_fraction.shape, delta.shape, chord_fraction.tobytes(), delta.tobytes())
    hit = _FLAP_MEMO.get(key)
    if hit is None:
        hit = _FLAP_MEMO[key] = flap_increments(chord_fraction, delta)
        while len(_FLAP_MEMO) > _FLAP_MEMO_SIZE:
            _FLAP_MEMO.pop(next(iter(_FLAP_MEMO)), None)
    return hit


def _strip_matrix(mesh: Mesh):
    """How to sum panel values into their strips: the first panel of each strip when the
    strips' panels are contiguous and in strip order (as ``aero.mesh`` builds them), else a
    sparse (S, P) 0/1 matrix."""
    strip = mesh.strip
    starts = np.flatnonzero(np.r_[True, strip[1:] != strip[:-1]])
    if 0 < starts.size == mesh.n_strips and np.array_equal(strip[starts], np.arange(mesh.n_strips)):
        return starts
    p, s = mesh.n_panels, mesh.n_strips
    return scipy.sparse.csr_matrix((np.ones(p), (strip, np.arange(p))), shape=(s, p))


def _strip_sum(mat, x: np.ndarray) -> np.ndarray:
    """(K, P, ...) -> (K, S, ...) sums over each strip's panels."""
    if isinstance(mat, np.ndarray):
        return np.add.reduceat(x, mat, axis=1)
    k, p = x.shape[:2]
    flat = np.moveaxis(x, 1, 0).reshape(p, -1)
    out = np.asarray(mat @ flat).reshape((mat.shape[0], k) + x.shape[2:])
    return np.moveaxis(out, 0, 1)


@nb.njit(**JIT)
def _along_strip_dirs(f_inv, e_l, e_d, strip):
    """(F_p . e_L, F_p . e_D) (K, P) of the panel forces on their strips' directions (K, S, 3),
    with the bits of ``np.einsum("kpc,kpc->kp", f_inv, e[:, strip])``: that adds the
    products as 0 + ((x_0 + x_2) + x_1)."""
    k, n = f_inv.shape[:2]
    fl = np.empty((k, n))
    fd = np.empty((k, n))
    for i in range(k):
        for p in range(n):
            s = strip[p]
            f0, f1, f2 = f_inv[i, p, 0], f_inv[i, p, 1], f_inv[i, p, 2]
            fl[i, p] = 0.0 + ((f0 * e_l[i, s, 0] + f2 * e_l[i, s, 2]) + f1 * e_l[i, s, 1])
            fd[i, p] = 0.0 + ((f0 * e_d[i, s, 0] + f2 * e_d[i, s, 2]) + f1 * e_d[i, s, 1])
    return fl, fd


@nb.njit(**JIT)
def _shared_extra(f_inv, fl_p, sign_l, denom, one_less_beta, chord_share, f_strip, strip):
    """Step 5's panel shares of the strip loads, fused: share = sign(L) F.e_L / denom +
    (1 - beta) c_p/c, extra = share f_strip, total = f_inv + extra (K, P, 3), each value by
    the numpy form's operations in its order (strict IEEE)."""
    k, n = fl_p.shape
    extra = np.empty((k, n, 3))
    total = np.empty((k, n, 3))
    for i in range(k):
        for p in range(n):
            s = strip[p]
            share = sign_l[i, s] * fl_p[i, p] / denom[i, s] + one_less_beta[i, s] * chord_share[p]
            for c in range(3):
                x = share * f_strip[i, s, c]
                extra[i, p, c] = x
                total[i, p, c] = f_inv[i, p, c] + x
    return extra, total


def viscous_correction(mesh: Mesh, inviscid_force_N, onset_mid_mps, deflection_rad,
                       density_kgpm3, viscosity_Pas: float = MU_AIR_PAS,
                       inversion: str = "full_circle", onset_case=None) -> ViscousResult:
    """Strip-wise 2-D corrections (module docstring, steps 1-5) of K load cases.

    Args:
        mesh: the panels.
        inviscid_force_N: (K, P, 3) Kutta-Joukowski panel forces (``PanelSystem.bound_loads``).
        onset_mid_mps: (K, P, 3) onset velocity of the air relative to the vehicle at each
            bound-segment midpoint (freestream + rates + slipstream, no induced part).
        deflection_rad: (K, n_controls) or (n_controls,) control deflections.
        density_kgpm3: scalar or (K,).
        viscosity_Pas: dynamic viscosity for the strip Reynolds number.
        inversion: ``"full_circle"`` (default) or ``"linear"`` (Eq. 6 literally).
        onset_case: (K,) row of ``onset_mid_mps`` (then (F, P, 3), its distinct rows) that
            each case uses: the section velocities, directions and dynamic pressures of
            cases with one onset (the control cases share the fundamental one) are made
            once; the same bits either way.
    """
    if inversion not in ("full_circle", "linear"):
        raise ValueError(f"inversion {inversion!r}: expected 'full_circle' or 'linear'")
    f_inv = np.asarray(inviscid_force_N, dtype=float)
    k = f_inv.shape[0]
    onset = np.asarray(onset_mid_mps, dtype=float)
    if onset_case is None:
        onset, rows = np.broadcast_to(onset, f_inv.shape), slice(None)
    else:
        rows = np.asarray(onset_case)
    nc = mesh.strip_control_weight.shape[1]
    defl = np.broadcast_to(np.atleast_2d(np.asarray(deflection_rad, dtype=float)), (k, nc))
    rho = np.asarray(density_kgpm3, dtype=float)
    rho = rho.reshape(-1, 1) if rho.ndim else rho
    mat = _strip_matrix(mesh)
    strip = mesh.strip
    n_pan = np.maximum(np.bincount(strip, minlength=mesh.n_strips), 1)

    # 1. section velocity, directions, dynamic pressure (per distinct onset row)
    span = mesh.strip_span_dir[None]
    v = _strip_sum(mat, onset) / n_pan[None, :, None]
    v = v - np.sum(v * span, axis=-1, keepdims=True) * span
    speed = np.linalg.norm(v, axis=-1)
    moving = speed >= STILL_AIR_MPS
    inv_speed = np.where(moving, 1.0 / np.where(moving, speed, 1.0), 0.0)
    e_d = v * inv_speed[..., None]
    e_l = (cross(v, span) * inv_speed[..., None])[rows]
    cos_geo = np.sum(e_d * mesh.strip_chord_dir[None], axis=-1)[rows]
    e_d, speed, moving = e_d[rows], speed[rows], moving[rows]
    q = np.where(moving, 0.5 * rho * speed**2, 0.0)
    qa = q * (mesh.strip_chord_m * mesh.strip_width_m)[None]
    qa_safe = np.where(moving & (qa > 0), qa, 1.0)

    # 2. inviscid strip lift coefficient (and the panels' inviscid drag, for step 5)
    fl_p, fd_p = _along_strip_dirs(f_inv, e_l, e_d, strip)
    l_row = _strip_sum(mat, fl_p)
    cl_i = np.where(moving, l_row / qa_safe, 0.0)

    # 3. deflection, inviscid zero-lift offset and the effective angle
    delta = defl @ mesh.strip_control_weight.T
    cf = mesh.strip_flap_chord_fraction[None]
    slope = 2.0 * np.pi * np.cos(mesh.strip_sweep_rad)[None]
    reynolds = np.broadcast_to(rho * speed * mesh.strip_chord_m[None] / viscosity_Pas,
                               speed.shape)
    tau_delta = thin_airfoil_flap_effectiveness(cf) * delta
    inc = _flap_increments(cf, delta)

    cl_v, cd_v, alpha, separated = (np.zeros(speed.shape) for _ in range(4))
    names = np.array(mesh.strip_section, dtype=object)
    for name in dict.fromkeys(mesh.strip_section):  # distinct section names only
        cols = np.flatnonzero(names == name)
        table, log_re, a_pos, a_neg = _section_data(name)
        re = reynolds[:, cols]
        x_re = np.log10(np.clip(re, table.reynolds[0], table.reynolds[-1]))
        x = cl_i[:, cols] / slope[:, cols] - tau_delta[:, cols]  # (C_l,i - C_l0,i) / a0
        a = x if inversion == "linear" else np.arctan2(x, cos_geo[:, cols])
        a = np.where(moving[:, cols], np.mod(a + np.pi, 2.0 * np.pi) - np.pi, 0.0)
        # 4. section coefficients with the flap increments and the flap-stall ramp
        cl_b, cd_b = section_coefficients(table, a, re, 0.0)
        over = np.maximum(a - np.interp(x_re, log_re, a_pos), np.interp(x_re, log_re, a_neg) - a)
        w = np.clip(over / STALL_RAMP_RAD, 0.0, 1.0)
        dcl0, dclmax = inc.dcl0[:, cols], inc.dclmax[:, cols]
        alpha[:, cols] = a
        separated[:, cols] = w
        cl_v[:, cols] = cl_b + dcl0 + w * (dclmax - dcl0)
        cd_v[:, cols] = cd_b + inc.dcd0[:, cols]
    cl_v = np.where(moving, cl_v, 0.0)
    cd_v = np.where(moving, cd_v, 0.0)

    # 5. extra strip load, shared among the strip's panels; past stall the section drag
    # replaces the inviscid strip drag (the 2-D data hold the whole separated-flow drag)
    cd_i = np.where(moving, _strip_sum(mat, fd_p) / qa_safe, 0.0)
    cd_extra = cd_v - separated * cd_i
    f_strip = ((cl_v - cl_i) * qa)[..., None] * e_l + (cd_extra * qa)[..., None] * e_d
    ring = mesh.ring_m
    c_p = np.linalg.norm(ring[:, 3] - ring[:, 0], axis=1)
    chord_share = c_p / np.maximum(np.bincount(strip, c_p, minlength=mesh.n_strips), 1e-300)[strip]
    denom = np.maximum(_strip_sum(mat, np.abs(fl_p)), LIFT_FLOOR * qa)
    denom_safe = np.where(denom > 0, denom, 1.0)
    beta = np.where(denom > 0, np.abs(l_row) / denom_safe, 0.0)
    extra, total = _shared_extra(f_inv, fl_p, np.sign(l_row), denom_safe, 1.0 - beta,
                                 chord_share, f_strip, strip)
    return ViscousResult(panel_force_N=total, extra_force_N=extra, cl_inviscid=cl_i,
                         cl_viscous=cl_v, cd_viscous=cd_v, alpha_eff_rad=alpha, q_local_Pa=q,
                         lift_dir=e_l, drag_dir=e_d)


def body_parasite_drag(body: Body | None, air_velocity_mps, density_kgpm3,
                       cd_crossflow: float | None = None) -> np.ndarray:
    """Fuselage drag (K, 3), N, body FRD, from the air velocity relative to the vehicle.

    Cross-flow principle (Hoerner, Fluid-Dynamic Drag, 1965, Ch. 3 and 13; Allen & Perkins,
    NACA TR 1048): the axial and normal velocity components act independently,
    F = 1/2 rho S_f C_Df |u| u e_x + 1/2 rho S_side C_Dc |v_n| v_n, u = V . e_x, v_n = V - u e_x,
    i.e. magnitudes q S_f C_Df cos^2(phi) axially and q S_side C_Dc sin^2(phi) normally (phi
    the angle between V and the body axis), each along its own velocity component, so the sum
    is along V only at phi = 0 or 90 deg. S_f, C_Df: ``body.frontal_area_m2``, ``cd_frontal``
    (Hoerner frontal-area coefficient, skin friction included); S_side = length x width;
    C_Dc: ``cd_crossflow``, default ``CD_CROSSFLOW_DIAMOND`` when the cruciform is as wide as
    the body (the diamond fuselage, ``aero.geometry.Body``) else ``CD_CROSSFLOW_ROUND``.
    Caveat: the cruciform plates of the mesh get strip corrections too (c_d(90 deg) ~ 1.8 on
    length x cruciform width), so adding this cross-flow term to them counts the body's
    cross-flow drag twice; pass ``cd_crossflow=0`` to keep only the frontal part.
    """
    v = np.atleast_2d(np.asarray(air_velocity_mps, dtype=float))
    if body is None:
        return np.zeros_like(v)
    rho = np.asarray(density_kgpm3, dtype=float)
    rho = rho.reshape(-1, 1) if rho.ndim else rho
    if cd_crossflow is None:
        diamond = body.cruciform_width_m >= 0.99 * body.width_m
        cd_crossflow = CD_CROSSFLOW_DIAMOND if diamond else CD_CROSSFLOW_ROUND
    axial = np.zeros_like(v)
    axial[:, 0] = v[:, 0]
    normal = v - axial
    s_side = body.length_m * body.width_m
    return 0.5 * rho * (body.frontal_area_m2 * body.cd_frontal * np.abs(axial) * axial
                        + s_side * cd_crossflow
                        * np.linalg.norm(normal, axis=1, keepdims=True) * normal)
