"""Compiled blade-element / vortex-theory kernels (numba) behind ``aero.propeller``.

One element = one radial station r x one azimuth station psi of the disc, each with its own
streamtube (a sector of the annulus). The external flow at the element, in the blade
section's plane, is V_a (axial, positive flowing aft through the disc) and
U_t0 = Omega r + V_ext.e_psi (tangential, against the blade motion); |V_0| = sqrt(V_a^2 + U_t0^2)
at the angle phi_0 = atan2(V_a, U_t0). As in Goldstein's vortex theory (McCormick,
Aerodynamics of V/STOL Flight, 1967, Ch. 3) the induced velocity w at the blade is normal to
the resultant W, so with the inflow angle phi

    W = |V_0| cos(phi - phi_0),   w = |V_0| sin(phi - phi_0),
    v_a = w cos(phi) (axial),     v_t = w sin(phi) (tangential, in the sense of rotation),

and the circulation of the section, Gamma = W c c_l / 2, equals the vortex-sheet value
4 pi r F v_t / B. Written as a streamtube balance with the mass-flux velocity U_m:

    sigma W^2 c_l = 4 F U_m w,       sigma = B c / (2 pi r)

(for axial flow U_m = W sin(phi) = V_a + v_a and the two forms are identical). F is the
Prandtl tip x hub loss factor (Prandtl's closed form of Goldstein's circulation for B
blades). U_m = sqrt(U_ax^2 + V_ip^2) with the in-plane inflow V_ip (Glauert's momentum in
oblique flow: the translational-lift saving of a rotor in crossflow) and U_ax = |V_a + v_a|,
or, in the vortex-ring / turbulent-wake state where momentum has no solution, the empirical
value of ``vrs_flux_factor``. The residual is solved for phi on a bracket where W > 0
(guaranteed sign change), so the trivial root W = 0 never appears. Blade-element loads keep
the profile drag: dT = q c (c_l cos phi - c_d sin phi), dF_t = q c (c_l sin phi + c_d cos phi).

The kernels take named records (``typing.NamedTuple``, free at run time in numba): the
``Rotor`` and its ``Sections``, the ``Settings``, the batch's ``Conditions``, ``PowerMatch``
and ``EngineTable``, and the ``Outputs`` they write; inside, one ``Element`` with its
``Polar`` and ``Disc``. They are compiled once and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from aero.kernel_cache import JIT, JIT_INNER, JIT_INNER_NO_NRT, NUMPY_ERRORS
from aero.vortex_ring import axial_flux_velocity

_RPM_PER_RADPS = 60.0 / (2.0 * math.pi)


class Disc(NamedTuple):
    """The rotor's scalar constants: blade count, tip and hub radius, m (made from the
    ``Rotor`` in the kernel: a record inside a record cannot enter a parallel loop)."""

    blades: float
    radius_m: float
    hub_radius_m: float


class Rotor(NamedTuple):
    """The discretised rotor in body FRD: thrust axis ``e1`` and ``e2``/``e3`` (3,), the
    disc centre minus the CG ``rel_m`` (3,), m, rotation sign (+1 right-handed), the element
    radii, widths, chords (n_r,), m, blade angles (n_r,), rad, local solidities (n_r,), the
    cosines and sines of the azimuth stations (n_psi,), the blade count and the tip and hub
    radii, m."""

    e1: np.ndarray
    e2: np.ndarray
    e3: np.ndarray
    rel_m: np.ndarray
    sign: float
    r_m: np.ndarray
    dr_m: np.ndarray
    chord_m: np.ndarray
    beta_rad: np.ndarray
    sigma: np.ndarray
    cos_psi: np.ndarray
    sin_psi: np.ndarray
    blades: float
    radius_m: float
    hub_radius_m: float


class Sections(NamedTuple):
    """Blade-section tables: Reynolds numbers (n_re,), c_l and c_d (n_re, n_alpha) on the
    uniform alpha grid alpha0_rad + k dalpha_rad."""

    re: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    alpha0_rad: float
    dalpha_rad: float


class Polar(NamedTuple):
    """One Reynolds number's c_l and c_d rows (n_alpha,) on the uniform alpha grid."""

    cl: np.ndarray
    cd: np.ndarray
    alpha0_rad: float
    dalpha_rad: float


class Settings(NamedTuple):
    """The air's dynamic viscosity, Pa s, 1 / speed of sound, s/m, and the vortex-ring
    table g(z) (``aero.vortex_ring.VRS_G``)."""

    mu_pas: float
    inv_sound_spm: float
    vrs_g: np.ndarray


class Element(NamedTuple):
    """One blade element: radius, m, local solidity, blade angle, rad, and its external
    flow: axial V_a, tangential U_t0 and in-plane speed, m/s."""

    r_m: float
    sigma: float
    beta_rad: float
    va_mps: float
    ut0_mps: float
    vip_mps: float


class Residual(NamedTuple):
    """``_element_residual`` at one inflow angle: the normalised residual, the resultant W,
    m/s, c_l and c_d (compressibility included), the vortex-ring flag and Prandtl's F."""

    value: float
    w_mps: float
    cl: float
    cd: float
    vortex_ring: bool
    loss_factor: float


class ElementSolution(NamedTuple):
    """An element's solution: inflow angle, rad, its sine and cosine, resultant W, induced
    axial and tangential velocities at the blade, m/s, c_l, c_d, the vortex-ring flag,
    convergence, the last dR/dphi (the next element's first step), Prandtl's F and the
    residual evaluations."""

    phi_rad: float
    sin_phi: float
    cos_phi: float
    w_mps: float
    v_axial_mps: float
    v_tangential_mps: float
    cl: float
    cd: float
    vortex_ring: bool
    converged: bool
    slope: float
    loss_factor: float
    evaluations: int


class Conditions(NamedTuple):
    """N flight conditions: shaft speed (or first guess) (N,), rad/s, throttle (N,) 0..1,
    velocity through the air at the CG (N, 3), m/s, body rates (N, 3), rad/s, density (N,),
    kg/m^3."""

    omega_radps: np.ndarray
    throttle: np.ndarray
    vel_mps: np.ndarray
    rates_radps: np.ndarray
    rho_kgpm3: np.ndarray


class EngineTable(NamedTuple):
    """The engine's power curves at full and idle throttle (n,), W, against rpm (n,)."""

    rpm: np.ndarray
    full_W: np.ndarray
    idle_W: np.ndarray


class PowerMatch(NamedTuple):
    """Power matching: on or off (fixed speed), the shaft-speed bracket, rad/s, and whether
    the batch is seeded: each condition starts from a neighbouring problem's solution (its
    shaft speed in ``Conditions.omega_radps``, its absorbed power, exponent and slope in
    ``Outputs.power_W``, ``k``, ``dpdw`` and its elements' inflow angles and slopes in
    ``Outputs.phi`` / ``slope``)."""

    enabled: bool
    omega_min_radps: float
    omega_max_radps: float
    seeded: bool


class PowerModel(NamedTuple):
    """The absorbed power P1 (W) at shaft speed omega1 (rad/s), its power-law exponent k
    and the straight-line slope (W s/rad) used when P1 <= 0."""

    omega1_radps: float
    p1_W: float
    k: float
    linear_slope: float


class Outputs(NamedTuple):
    """What the batch kernel writes, per condition i: totals (force, moment about the CG
    (N, 3); thrust, torque (N,)), the annulus-mean induced velocities (N, n_r), the
    vortex-ring fraction and convergence flag (N,); with ``store`` the element loads and
    induced velocities (N, n_r, n_psi) (else (1, 1, 1) placeholders); the shaft speed, match
    flag, disc-solve and residual-evaluation counts (N,); the inflow angles and last residual
    slopes dR/dphi (N, n_r, n_psi); the absorbed power's power-law exponent ``k`` and slope
    ``dpdw``, dP/domega in W s/rad (nan: none) (N,), read as the first guesses and written
    back; the absorbed power ``power_W`` (N,), W, at the last solve (read as the seed's
    power in a seeded match, ``PowerMatch.seeded``)."""

    store: bool
    force: np.ndarray
    moment: np.ndarray
    thrust: np.ndarray
    torque: np.ndarray
    v_mean: np.ndarray
    vt_mean: np.ndarray
    vrs_frac: np.ndarray
    converged: np.ndarray
    dT: np.ndarray
    dF: np.ndarray
    v: np.ndarray
    vt: np.ndarray
    omega: np.ndarray
    match_ok: np.ndarray
    n_solves: np.ndarray
    n_evals: np.ndarray
    phi: np.ndarray
    slope: np.ndarray
    k: np.ndarray
    dpdw: np.ndarray
    power_W: np.ndarray


@nb.njit(**JIT, **NUMPY_ERRORS, inline="always")
def _section(alpha, polar):
    """(c_l, c_d) of ``polar`` by linear lookup on its uniform alpha grid starting at
    alpha0 (= -pi), wrapped to [-pi, pi)."""
    cl_row, cd_row = polar.cl, polar.cd
    a = alpha - polar.alpha0_rad
    a = a - 2.0 * math.pi * math.floor(a / (2.0 * math.pi))
    s = a / polar.dalpha_rad
    i = int(s)
    n = cl_row.shape[0]
    if i >= n - 1:
        i = n - 2
    w = s - i
    return (1.0 - w) * cl_row[i] + w * cl_row[i + 1], (1.0 - w) * cd_row[i] + w * cd_row[i + 1]


@nb.njit(**JIT, **NUMPY_ERRORS, inline="always")
def _acos_exp(f):
    """acos(exp(-f)) for the loss factor's exponent f: pi/2 where exp(-f) < 2^-57 (f > 40:
    pi/2 to the last bit), the series pi/2 - y - y^3/6 - 3 y^5/40 of y = exp(-f) where
    y < 3.4e-4 (f > 8: within one unit in the last place of ``math.acos``), else acos."""
    if f > 40.0:
        return 0.5 * math.pi
    y = math.exp(-f)
    if f > 8.0:
        return 0.5 * math.pi - (y + y * y * y * (1.0 / 6.0 + 0.075 * y * y))
    return math.acos(min(1.0, y))


@nb.njit(**JIT, **NUMPY_ERRORS, inline="always")
def _loss_factor(disc, r, sphi):
    """Prandtl tip x hub loss F (Prandtl's approximation of Goldstein's solution) at radius
    r, m, and inflow-angle sine sphi."""
    blades, radius, hub_radius = disc.blades, disc.radius_m, disc.hub_radius_m
    s = max(abs(sphi), 1e-6)
    ftip = 0.5 * blades * (radius - r) / (r * s)
    fhub = 0.5 * blades * (r - hub_radius) / (hub_radius * s) if hub_radius > 0.0 else 50.0
    f_t = 2.0 / math.pi * _acos_exp(ftip)
    f_h = 2.0 / math.pi * _acos_exp(fhub)
    return max(f_t * f_h, 1e-4)


@nb.njit(**JIT, **NUMPY_ERRORS, inline="always")
def _coefficients(alpha, w_mps, polar, settings):
    """(c_l, c_d) of ``polar`` at angle of attack alpha, rad, with the Prandtl-Glauert factor
    of the resultant W (Mach number capped at 0.9)."""
    cl, cd = _section(alpha, polar)
    mach = min(w_mps * settings.inv_sound_spm, 0.9)
    comp = 1.0 / math.sqrt(1.0 - mach * mach)
    return cl * comp, cd * comp


@nb.njit(**JIT, **NUMPY_ERRORS, inline="always")
def _element_residual(phi, phi0, v0, el, polar, disc, settings):
    """Normalised residual sigma c_l W/V_0 - 4 F (U_m/W)(w/V_0) of element ``el`` at inflow
    angle phi (its undisturbed angle phi0 and speed v0)."""
    d = phi - phi0
    cw = math.cos(d)
    sw = math.sin(d)
    w_res = v0 * cw
    sphi = math.sin(phi)
    cphi = math.cos(phi)
    v_ax = v0 * sw * cphi
    cl, cd = _coefficients(el.beta_rad - phi, w_res, polar, settings)
    f = _loss_factor(disc, el.r_m, sphi)
    uax, vrs = axial_flux_velocity(v_ax, el.va_mps, settings.vrs_g)
    um = math.sqrt(uax * uax + el.vip_mps * el.vip_mps)
    res = el.sigma * cl * cw - 4.0 * f * (um / max(w_res, 1e-300)) * sw
    return Residual(res, w_res, cl, cd, vrs, f)


@nb.njit(**JIT_INNER_NO_NRT, **NUMPY_ERRORS)
def _solve_element(el, polar, disc, settings, phi_guess, slope_guess):
    """Safeguarded secant on the inflow angle phi of element ``el`` over the branch where
    W > 0.

    The branch is phi in (phi_0, phi_0 + pi/2) for positive lift at phi_0 (w > 0) and
    (phi_0 - pi/2, phi_0) for negative lift; the residual is sigma c_l(beta - phi_0) > 0 (or
    < 0) at phi_0 and tends to -/+ infinity as W -> 0 at the far end, so a root always
    exists. ``phi_guess`` (the neighbouring element's or previous iterate's answer) starts
    the search and ``slope_guess`` (its dR/dphi) gives the first Newton-like step; the
    bracket is kept throughout, and a step that leaves it or does not halve |R| falls back
    to regula falsi (Illinois) or bisection. Converged where a secant step through the last
    two evaluations is below 1e-8 rad: its end is the root to ~|step| |last step| R''/R'
    (~1e-12 rad), where W and F (smooth in phi) are extrapolated linearly from the two and
    c_l, c_d looked up; or where a step is below 1e-12 rad or the bracket below 1e-13 rad (the
    loads of that evaluation). Returns an ``ElementSolution``.
    """
    va, ut0 = el.va_mps, el.ut0_mps
    v0 = math.sqrt(va * va + ut0 * ut0)
    phi0 = math.atan2(va, ut0)
    if v0 < 1e-12:
        return ElementSolution(phi0, math.sin(phi0), math.cos(phi0), 0.0, 0.0, 0.0, 0.0, 0.0,
                               False, True, 0.0, 1.0, 0)
    # residual at phi0 (no induced velocity, W = V_0): sigma c_l(beta - phi0), compressible
    cl0, cd0 = _coefficients(el.beta_rad - phi0, v0, polar, settings)
    r0 = el.sigma * cl0
    if r0 == 0.0:
        return ElementSolution(phi0, va / v0, ut0 / v0, v0, 0.0, 0.0, cl0, cd0, False, True,
                               0.0, 1.0, 0)
    far = phi0 + (0.5 * math.pi - 1e-9 if r0 > 0.0 else -0.5 * math.pi + 1e-9)
    lo, flo = phi0, r0
    hi, fhi = far, 0.0
    have_hi = False
    x = phi_guess
    if not (min(phi0, far) < x < max(phi0, far)):
        x = phi0 + 0.1 * (far - phi0)
        slope_guess = 0.0
    xp, fp = lo, flo
    slope = slope_guess
    converged = False
    f_last = 1e300
    side = 0
    # outputs of the last evaluation, reused when the final step is below tolerance
    ex = x
    w_res = cl = cd = f_loss = 0.0
    w_prev = f_prev = 0.0  # the previous evaluation's W and F (at xp)
    vrs = False
    n_eval = 0
    for _ in range(100):
        n_eval += 1
        ev = _element_residual(x, phi0, v0, el, polar, disc, settings)
        fx, w_res, cl, cd = ev.value, ev.w_mps, ev.cl, ev.cd
        vrs, f_loss = ev.vortex_ring, ev.loss_factor
        ex = x
        if fx == 0.0:
            converged = True
            break
        if (fx > 0.0) == (flo > 0.0):
            lo, flo = x, fx
            if side == -1 and have_hi:
                fhi *= 0.5
            side = -1
        else:
            hi, fhi = x, fx
            have_hi = True
            if side == 1:
                flo *= 0.5
            side = 1
        if abs(hi - lo) < 1e-13:
            converged = True
            break
        secant = False
        if xp != x and fp != fx and not (xp == phi0 and slope != 0.0):
            slope = (fx - fp) / (x - xp)
            secant = n_eval >= 2  # through this solve's last two evaluations
        xn = x - fx / slope if slope != 0.0 else x
        inside = min(lo, hi) < xn < max(lo, hi)
        if secant and inside and abs(xn - x) < 1e-8:
            t = (xn - x) / (x - xp)
            w_res += (w_res - w_prev) * t
            f_loss += (f_loss - f_prev) * t
            cl, cd = _coefficients(el.beta_rad - xn, w_res, polar, settings)
            ex = xn
            converged = True
            break
        if abs(xn - x) < 1e-12 and inside:
            # the next secant step is below 1e-12 rad: converged at x (loads from this
            # evaluation; their error is below 1e-11 relative)
            converged = True
            break
        if not inside or abs(fx) > 0.5 * f_last:
            if have_hi:
                xn = (lo * fhi - hi * flo) / (fhi - flo)
                if not (min(lo, hi) < xn < max(lo, hi)):
                    xn = 0.5 * (lo + hi)
            elif not inside:
                xn = lo + 0.5 * (hi - lo) if abs(xn - lo) > 0.5 * abs(hi - lo) or (
                    (xn - lo) * (hi - lo) <= 0.0) else xn
        f_last = abs(fx)
        xp, fp = x, fx
        w_prev, f_prev = w_res, f_loss
        x = xn
    x = ex  # report the angle whose loads these are
    sx = math.sin(x)
    cx = math.cos(x)
    w_ind = sx * ut0 - cx * va  # V_0 sin(phi - phi0), cos phi0 = U_t0/V_0, sin phi0 = V_a/V_0
    return ElementSolution(x, sx, cx, w_res, w_ind * cx, w_ind * sx, cl, cd, vrs, converged,
                           slope, f_loss, n_eval)


@nb.njit(**JIT_INNER_NO_NRT, **NUMPY_ERRORS)
def _row_at_reynolds(re, re_tab, table, out):
    """Interpolate a (n_re, n_alpha) table linearly in log10(Re), clamped, into ``out``
    (n_alpha,)."""
    n = re_tab.shape[0]
    if n == 1 or re <= re_tab[0] or re >= re_tab[n - 1]:
        row = 0 if n == 1 or re <= re_tab[0] else n - 1
        for k in range(table.shape[1]):  # a loop, not out[:] = ...: no error-message compile
            out[k] = table[row, k]
        return
    j = 0
    while re_tab[j + 1] < re:
        j += 1
    w = (math.log10(re) - math.log10(re_tab[j])) / (math.log10(re_tab[j + 1])
                                                   - math.log10(re_tab[j]))
    for k in range(table.shape[1]):
        out[k] = (1.0 - w) * table[j, k] + w * table[j + 1, k]


@nb.njit(**JIT_INNER_NO_NRT, **NUMPY_ERRORS)
def _solve_condition(i, omega, warm, cond, rotor, sec, settings, out, polar):
    """Solve every element of condition i of ``cond`` at shaft speed omega (rad/s); return
    power, W.

    Section data at the 75 %-radius Reynolds number, as in the paper (Sec. II), written into
    ``polar`` (a ``Polar`` whose rows are the caller's buffers: compiled without reference
    counting, this loop allocates nothing and passes its records to every element's solve
    without an atomic increment and decrement of their arrays). Writes the
    condition's totals (force, moment about the CG, thrust, torque), the disc-averaged
    induced velocities, and (if ``out.store``) the element loads into ``out``. Each
    element's inflow angle and last residual slope are kept in ``out.phi`` and
    ``out.slope``; with ``warm`` they seed the next solve (power matching), otherwise the
    neighbouring azimuths' answers do.
    """
    e1, e2, e3, rel, sgn = rotor.e1, rotor.e2, rotor.e3, rotor.rel_m, rotor.sign
    r, dr, chord, beta, sigma = (rotor.r_m, rotor.dr_m, rotor.chord_m, rotor.beta_rad,
                                 rotor.sigma)
    cpsi, spsi = rotor.cos_psi, rotor.sin_psi
    blades, radius = rotor.blades, rotor.radius_m
    disc = Disc(blades, radius, rotor.hub_radius_m)
    vel, omg, rho = cond.vel_mps, cond.rates_radps, cond.rho_kgpm3
    phi_store = out.phi
    slope_store = out.slope
    n_r = r.shape[0]
    n_psi = cpsi.shape[0]
    vx, vy, vz = vel[i, 0], vel[i, 1], vel[i, 2]
    p, q, rr = omg[i, 0], omg[i, 1], omg[i, 2]
    # rate-induced velocity at the disc centre, omega x rel
    cx = vx + q * rel[2] - rr * rel[1]
    cy = vy + rr * rel[0] - p * rel[2]
    cz = vz + p * rel[1] - q * rel[0]
    i75 = 0
    for k in range(n_r):
        if abs(r[k] - 0.75 * radius) < abs(r[i75] - 0.75 * radius):
            i75 = k
    va_c = cx * e1[0] + cy * e1[1] + cz * e1[2]
    w75 = math.sqrt(va_c * va_c + (omega * r[i75]) ** 2)
    re75 = max(rho[i] * w75 * chord[i75] / settings.mu_pas, 1.0)
    _row_at_reynolds(re75, sec.re, sec.cl, polar.cl)
    _row_at_reynolds(re75, sec.re, sec.cd, polar.cd)
    fx = fy = fz = mx = my = mz = 0.0
    t_sum = q_sum = 0.0
    n_vrs = 0
    n_eval = 0
    all_conv = True
    for k in range(n_r):
        phi_prev = 1e9
        slope_prev = 0.0
        v_acc = 0.0
        vt_acc = 0.0
        wk = blades * dr[k] / n_psi
        for j in range(n_psi):
            erx = cpsi[j] * e2[0] + spsi[j] * e3[0]
            ery = cpsi[j] * e2[1] + spsi[j] * e3[1]
            erz = cpsi[j] * e2[2] + spsi[j] * e3[2]
            epx = sgn * (cpsi[j] * e3[0] - spsi[j] * e2[0])
            epy = sgn * (cpsi[j] * e3[1] - spsi[j] * e2[1])
            epz = sgn * (cpsi[j] * e3[2] - spsi[j] * e2[2])
            # element position relative to the CG and its velocity through the air
            px = rel[0] + r[k] * erx
            py = rel[1] + r[k] * ery
            pz = rel[2] + r[k] * erz
            ux = vx + q * pz - rr * py
            uy = vy + rr * px - p * pz
            uz = vz + p * py - q * px
            va = ux * e1[0] + uy * e1[1] + uz * e1[2]
            vte = ux * epx + uy * epy + uz * epz
            ipx = ux - va * e1[0]
            ipy = uy - va * e1[1]
            ipz = uz - va * e1[2]
            vip = math.sqrt(ipx * ipx + ipy * ipy + ipz * ipz)
            ut0 = omega * r[k] + vte
            if warm:  # the element's own last answer and slope (power matching)
                guess = phi_store[i, k, j]
                slope_prev = slope_store[i, k, j]
            elif j >= 2:  # smooth in azimuth: linear extrapolation from the two neighbours
                guess = 2.0 * phi_store[i, k, j - 1] - phi_store[i, k, j - 2]
            elif j == 1:
                guess = phi_store[i, k, 0]
            elif k >= 2:  # first azimuth station: extrapolate along the radius
                guess = phi_store[i, k - 1, 0] + (phi_store[i, k - 1, 0] - phi_store[
                    i, k - 2, 0]) * (r[k] - r[k - 1]) / (r[k - 1] - r[k - 2])
            elif k == 1:
                guess = phi_store[i, 0, 0]
            else:
                guess = phi_prev
            sol = _solve_element(Element(r[k], sigma[k], beta[k], va, ut0, vip), polar, disc,
                                 settings, guess, slope_prev)
            phi, wres, sv, svt = sol.phi_rad, sol.w_mps, sol.v_axial_mps, sol.v_tangential_mps
            cl, cd, slope_prev, f_loss = sol.cl, sol.cd, sol.slope, sol.loss_factor
            phi_prev = phi
            phi_store[i, k, j] = phi
            slope_store[i, k, j] = slope_prev
            sphi, cphi = sol.sin_phi, sol.cos_phi
            qc = 0.5 * rho[i] * wres * wres * chord[k]
            dT = qc * (cl * cphi - cd * sphi)  # per blade per unit radius
            dF = qc * (cl * sphi + cd * cphi)
            # element force dT e1 - dF e_psi (all blades, time-averaged), moment about CG
            ex = (dT * e1[0] - dF * epx) * wk
            ey = (dT * e1[1] - dF * epy) * wk
            ez = (dT * e1[2] - dF * epz) * wk
            fx += ex
            fy += ey
            fz += ez
            mx += py * ez - pz * ey
            my += pz * ex - px * ez
            mz += px * ey - py * ex
            t_sum += dT * wk
            q_sum += dF * r[k] * wk
            # annulus (circumferential) mean of the induced flow: Prandtl's F times the
            # value at the blade (the momentum balance above uses the same F)
            v_acc += f_loss * sv
            vt_acc += f_loss * svt
            n_eval += sol.evaluations
            if sol.vortex_ring:
                n_vrs += 1
            if not sol.converged:
                all_conv = False
            if out.store:
                out.dT[i, k, j] = dT * blades
                out.dF[i, k, j] = dF * blades
                out.v[i, k, j] = sv
                out.vt[i, k, j] = svt
        out.v_mean[i, k] = v_acc / n_psi
        out.vt_mean[i, k] = vt_acc / n_psi
    out.force[i, 0] = fx
    out.force[i, 1] = fy
    out.force[i, 2] = fz
    out.moment[i, 0] = mx
    out.moment[i, 1] = my
    out.moment[i, 2] = mz
    out.thrust[i] = t_sum
    out.torque[i] = q_sum
    out.vrs_frac[i] = n_vrs / (n_r * n_psi)
    out.n_evals[i] += n_eval
    out.converged[i] = all_conv
    return q_sum * omega


@nb.njit(**JIT, **NUMPY_ERRORS)
def interp_scalar(x, xp, fp):
    """``np.interp(x, xp, fp)`` of one float x, by numpy's own operations and edge cases
    (numpy's ``arr_interp``, as numba's ``np.interp`` follows it: the same bits), without
    the array machinery numba compiles for ``np.interp`` (≈ 1.4 s of a cold compile).
    ``xp`` increasing, at least two points."""
    n = xp.shape[0]
    if x != x:
        return x
    if x > xp[n - 1]:
        return fp[n - 1]
    if x < xp[0]:
        return fp[0]
    j = 0  # the last j with xp[j] <= x
    while j < n - 1 and x >= xp[j + 1]:
        j += 1
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    out = slope * (x - xp[j]) + fp[j]
    if out != out:  # nan from one side: numpy tries the other
        out = slope * (x - xp[j + 1]) + fp[j + 1]
        if out != out and fp[j] == fp[j + 1]:
            out = fp[j]
    return out


@nb.njit(**JIT_INNER, **NUMPY_ERRORS)
def _engine_power(rpm, tau, eng):
    """Power available P_idle + tau (P_full - P_idle) of ``eng`` at rpm and throttle tau, W."""
    idle = interp_scalar(rpm, eng.rpm, eng.idle_W)
    return idle + tau * (interp_scalar(rpm, eng.rpm, eng.full_W) - idle)


@nb.njit(**JIT_INNER, **NUMPY_ERRORS)
def _engine_slope(rpm, tau, eng):
    """dP_avail/d(rpm) of the piecewise-linear engine curve, W per rev/min."""
    eng_rpm, eng_full, eng_idle = eng.rpm, eng.full_W, eng.idle_W
    n = eng_rpm.shape[0]
    if rpm <= eng_rpm[0] or rpm >= eng_rpm[n - 1]:
        return 0.0
    j = 0
    while eng_rpm[j + 1] < rpm:
        j += 1
    d = eng_rpm[j + 1] - eng_rpm[j]
    s_idle = (eng_idle[j + 1] - eng_idle[j]) / d
    s_full = (eng_full[j + 1] - eng_full[j]) / d
    return s_idle + tau * (s_full - s_idle)


@nb.njit(**JIT_INNER, **NUMPY_ERRORS)
def _predict_speed(model, tau, lo, hi, eng):
    """Shaft speed where ``model`` (a ``PowerModel``) of the absorbed power meets the engine
    curve ``eng`` at throttle tau.

    The absorbed power is modelled as P1 (omega/omega1)^k (k from the last two solves, 3 at
    first: P ~ n^3 at fixed advance ratio) when it is positive, or as a straight line of
    slope ``linear_slope`` (windmilling); the engine curve is exact. A few Newton steps on
    this cheap scalar model, kept inside [lo, hi] (rad/s).
    """
    x1, p1, k, linear_slope = model.omega1_radps, model.p1_W, model.k, model.linear_slope
    rpm_per_rad = _RPM_PER_RADPS
    x = x1
    for _ in range(30):
        n = x * rpm_per_rad
        pa = _engine_power(n, tau, eng)
        dpa = _engine_slope(n, tau, eng) * rpm_per_rad
        if p1 > 0.0:
            pm = p1 * (x / x1) ** k
            dpm = k * pm / x
        else:
            pm = p1 + linear_slope * (x - x1)
            dpm = linear_slope
        g = pm - pa
        dg = dpm - dpa
        if dg == 0.0:
            break
        xn = x - g / dg
        if xn <= lo or xn >= hi:
            xn = 0.5 * (x + (lo if xn <= lo else hi))
        if abs(xn - x) < 1e-12 * x:
            x = xn
            break
        x = xn
    return x


@nb.njit(**JIT, **NUMPY_ERRORS, parallel=True)
def solve_batch(cond, match, eng, rotor, sec, settings, out):
    """Solve the N conditions ``cond`` of ``rotor`` in parallel into ``out``, at fixed shaft
    speed or power-matched (``match``, a ``PowerMatch``, to the engine ``eng``).

    With ``match.enabled`` False, cond.omega_radps[i] is the shaft speed. Otherwise it is
    the first guess, and the kernel finds omega where the absorbed power equals the engine's
    P_avail(n, tau) = P_idle(n) + tau (P_full(n) - P_idle(n)).
    Each step solves a cheap model of the absorbed power (a power law through the last two
    solutions, or a line when it is negative) against the exact engine curve; the root is
    kept bracketed (f = P_absorbed - P_avail < 0 at lo, > 0 at hi, so the operating point
    found is a stable one) and a model step outside the bracket is replaced by bisection.
    Element solutions are warm-started from the previous iterate; a seeded batch
    (``match.seeded``) starts from a neighbouring problem's end instead of the first guess.
    Where the next step is so short that the power law's curvature bounds the error of the
    straight line through the last two solves to 1e-9 of the power, the totals and annulus
    means are taken on that line there (not with ``out.store``). ``out.n_solves`` counts
    the disc solves per condition (``out.n_evals`` their residual evaluations). ``out.k``
    holds the first guess of the power-law exponent dln P/dln omega on entry (3: P ~ n^3
    at fixed advance ratio) and the last estimate on exit, and ``out.dpdw`` the first guess
    of dP/domega (nan: none) and the last secant slope.
    """
    for i in nb.prange(cond.vel_mps.shape[0]):
        solve_rows(i, i + 1, cond, match, eng, rotor, sec, settings, out)


def solve_batch_serial(cond, match, eng, rotor, sec, settings, out):
    """``solve_batch`` on the calling thread (``solve_rows`` over all N): the same values,
    without the parallel target's compile, for a process of one numba thread (the database
    build's workers)."""
    solve_rows(0, cond.vel_mps.shape[0], cond, match, eng, rotor, sec, settings, out)


@nb.njit(**JIT_INNER_NO_NRT, **NUMPY_ERRORS)
def _keep(i, prev, out):
    """Copy condition i's totals and annulus means from ``out`` into ``prev``
    (``_extrapolate``'s layout)."""
    n_r = out.v_mean.shape[1]
    for a in range(3):
        prev[a] = out.force[i, a]
        prev[3 + a] = out.moment[i, a]
    prev[6] = out.thrust[i]
    prev[7] = out.torque[i]
    for k in range(n_r):
        prev[8 + k] = out.v_mean[i, k]
        prev[8 + n_r + k] = out.vt_mean[i, k]


@nb.njit(**JIT_INNER_NO_NRT, **NUMPY_ERRORS)
def _extrapolate(i, t, prev, out):
    """Condition i's totals and annulus means along the straight line from the previous
    solve's (``prev``, ``_keep``) through the last one's (``out``), t of the way on beyond."""
    n_r = out.v_mean.shape[1]
    for a in range(3):
        out.force[i, a] += t * (out.force[i, a] - prev[a])
        out.moment[i, a] += t * (out.moment[i, a] - prev[3 + a])
    out.thrust[i] += t * (out.thrust[i] - prev[6])
    out.torque[i] += t * (out.torque[i] - prev[7])
    for k in range(n_r):
        out.v_mean[i, k] += t * (out.v_mean[i, k] - prev[8 + k])
        out.vt_mean[i, k] += t * (out.vt_mean[i, k] - prev[8 + n_r + k])


@nb.njit(**JIT, **NUMPY_ERRORS)
def solve_rows(start, stop, cond, match, eng, rotor, sec, settings, out):
    """Conditions start..stop-1 of ``solve_batch`` on the calling thread (its arguments),
    each on its own: the body of its parallel loop (kept out of it: numba 0.68 loses writes
    through a record's array field made in a parallel loop's own body) and, over all N, the
    serial kernel (``solve_batch_serial``), one compiled layer less to optimise."""
    polar = Polar(np.empty(sec.cl.shape[1]), np.empty(sec.cd.shape[1]), sec.alpha0_rad,
                  sec.dalpha_rad)  # each condition's section rows (``_solve_condition``)
    seeded = match.enabled and match.seeded
    prev = np.empty(8 + 2 * rotor.r_m.shape[0])  # the previous solve's outputs (``_keep``)
    for i in range(start, stop):
        rpm_per_rad = _RPM_PER_RADPS
        x1 = cond.omega_radps[i]
        tau = min(max(cond.throttle[i], 0.0), 1.0)
        lo = match.omega_min_radps
        hi = match.omega_max_radps
        k = out.k[i]
        slope = out.dpdw[i]  # a first guess (a coarser model's or the seed's) or k |P| / omega
        if seeded and slope == slope and slope != 0.0:
            # the seed's power model (its power at its speed, exponent and slope) against
            # this problem's engine curve: the first speed
            x1 = _predict_speed(PowerModel(x1, out.power_W[i], k, slope), tau, lo, hi, eng)
        # ``warm`` as np.bool_, not a literal: numba compiles a function once more for each
        # literal value it is called with (the element loop twice, ~1 s of a fresh compile)
        p1 = _solve_condition(i, x1, np.bool_(seeded), cond, rotor, sec, settings, out,
                              polar)
        out.omega[i] = x1
        out.power_W[i] = p1
        out.match_ok[i] = True
        out.n_solves[i] = 1
        if not match.enabled:
            continue
        if not (slope == slope and slope != 0.0):
            slope = k * max(abs(p1), 1.0) / x1
        x0 = -1.0
        p0 = 0.0
        ok = False
        flo = fhi = 0.0
        have_lo = have_hi = False
        f_prev = 1e300
        side = 0
        for _it in range(60):
            if x0 > 0.0 and x0 != x1:
                if p0 > 0.0 and p1 > 0.0:
                    k = math.log(p1 / p0) / math.log(x1 / x0)
                    # the power law through both solves (a secant step); the cap keeps
                    # (omega/omega1)^k finite over the bracket (300^64 ~ 1e158); near zero
                    # absorbed power k passes 8, which an earlier cap there made a slow
                    # linear iteration of 5-17 disc solves
                    k = min(max(k, 0.5), 64.0)
                slope = (p1 - p0) / (x1 - x0)  # also at the end: the closest secant (a seed's)
            pa1 = _engine_power(x1 * rpm_per_rad, tau, eng)
            f1 = p1 - pa1
            if abs(f1) <= 1e-7 * (abs(p1) + abs(pa1) + 1.0):
                ok = True
                break
            if f1 > 0.0:
                hi, fhi = x1, f1
                have_hi = True
                if side == 1:
                    flo *= 0.5  # Illinois: the same end retained twice
                side = 1
            else:
                lo, flo = x1, f1
                have_lo = True
                if side == -1:
                    fhi *= 0.5
                side = -1
            if hi - lo < 1e-10 * hi:
                ok = True
                break
            x2 = _predict_speed(PowerModel(x1, p1, k, slope), tau, lo, hi, eng)
            model_step = True
            if have_lo and have_hi and (abs(f1) > 0.5 * f_prev or not (lo < x2 < hi)):
                # the model step is not converging fast: regula falsi on the bracket
                x2 = (lo * fhi - hi * flo) / (fhi - flo)
                model_step = False
            if not (lo < x2 < hi):
                x2 = 0.5 * (lo + hi)
                model_step = False
            if x2 == x1:
                break
            if (model_step and x0 > 0.0 and p0 > 0.0 and p1 > 0.0 and not out.store
                    and 0.5 * k * abs(k - 1.0) * p1 * abs((x2 - x1) * (x2 - x0)) / (x1 * x1)
                    <= 1e-9 * (abs(p1) + abs(pa1) + 1.0)):
                # the last step is so short that the solution there is the straight line
                # through the last two solves to 1e-9 of the power (its curvature, from the
                # power law, bounds the line's error, and the secant slope's): extrapolated
                _extrapolate(i, (x2 - x1) / (x1 - x0), prev, out)
                out.omega[i] = x2
                out.power_W[i] = out.torque[i] * x2
                ok = True
                break
            _keep(i, prev, out)
            f_prev = abs(f1)
            x0, p0 = x1, p1
            x1 = x2
            p1 = _solve_condition(i, x1, np.bool_(True), cond, rotor, sec, settings, out,
                                  polar)
            out.omega[i] = x1
            out.power_W[i] = p1
            out.n_solves[i] += 1
        out.match_ok[i] = ok
        out.k[i] = k
        out.dpdw[i] = slope
