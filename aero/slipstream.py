"""Propeller slipstream at the wing: Eqs. 1-5 and 8 of the paper (Sec. II.A-B, Sec. IV).

Pure numpy functions; every input broadcasts, with a leading batch of conditions ``(...)``
and radial stations on the last axis ``(..., n)``. SI units. Sign conventions:

* ``v_ia`` (axial induced velocity) and ``V_x`` (external axial velocity through the disc) are
  positive flowing *aft* through the disc, i.e. downstream = opposite to the thrust axis.
* ``v_it`` (tangential induced velocity) is positive in the sense of the blade rotation (the
  swirl of a power-absorbing propeller turns with the blades).
* ``rotation_sign`` is ``aero.geometry.Rotation.sign``: +1 right-handed about the thrust axis.

Eq. 4 is evaluated in any right-handed frame (body FRD or the paper's aero axes alike).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numba as nb
import numpy as np

from aero.kernel_cache import JIT
from aero.vec import cross

#: Sanity range for the annulus area ratio K_v of Eq. 2 (contracted / disc annulus area).
#: A working propeller with V_x >= 0 has 1/k_d <= K_v <= 1; K_v > 1 (expansion) is real for a
#: windmilling disc (v_ia < 0). Finite positive values outside this range are clipped to it.
K_V_MIN = 0.05
K_V_MAX = 20.0

#: Threshold for the "<<" of Eq. 5: the slipstream is taken as not blown off the wing when
#: |V_z| / ((R/s)(V_x + v'_ia)) <= this. (The paper's 20 ft/s crosswind hover gives ~0.37.)
SLIPSTREAM_VALIDITY_LIMIT = 0.5


def _f(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


# --------------------------------------------------------------------------- Eq. 1
def development_factor(s_m, radius_m) -> np.ndarray:
    """Slipstream development factor k_d, Eq. 1 (McCormick): k_d = 1 + s / sqrt(s^2 + R^2).

    s: distance from the propeller disc to the wing mid-chord (downstream), m; R: propeller
    tip radius, m (> 0). k_d = 1 at the disc, -> 2 as s -> inf (fully developed). For s < 0
    (ahead of the disc) the formula gives the actuator-disc inflow factor (-> 0 upstream).
    """
    s, r = _f(s_m), _f(radius_m)
    return 1.0 + s / np.sqrt(s * s + r * r)


# --------------------------------------------------------------------------- Eq. 2
@dataclass(frozen=True, eq=False)
class Contraction:
    """Result of Eq. 2.

    Attributes:
        r_prime_m: contracted stream-tube radii r'_m at the wing, (..., n), increasing.
        k_v: annulus area ratio K_v actually used for annuli m = 2..n, (..., n-1).
        annulus_guarded: True where K_v was not usable as computed, (..., n-1).
        guarded: True for a condition where any annulus was guarded, (...).
    """

    r_prime_m: np.ndarray
    k_v: np.ndarray
    annulus_guarded: np.ndarray
    guarded: np.ndarray


def contracted_radii(r_m, v_ia_mps, v_axial_mps, k_d) -> Contraction:
    """Contracted slipstream radii r'_m, Eq. 2 (annulus-by-annulus mass conservation).

    r'_1 = r_1 (the nacelle radius), r'_m^2 = r'_{m-1}^2 + (r_m^2 - r_{m-1}^2) K_v,m with
    K_v,m = (2 V_x + v_ia,m + v_ia,m-1) / (2 V_x + k_d (v_ia,m + v_ia,m-1)).

    Args:
        r_m: disc stations r_m, (..., n) or (n,), strictly increasing, r_1 = nacelle radius.
        v_ia_mps: disc axial induced velocity v_ia at those stations, (..., n).
        v_axial_mps: external axial velocity V_x through the disc, (...).
        k_d: development factor (Eq. 1), (...).

    Where unguarded, the mass flow of every annulus is conserved exactly:
    pi (r_m^2 - r_{m-1}^2)(V_x + vbar) = pi (r'_m^2 - r'_{m-1}^2)(V_x + k_d vbar).
    Guard (reported in ``annulus_guarded`` / ``guarded``, never silent): where K_v is not
    finite or <= 0 (numerator and denominator of opposite sign, e.g. vortex-ring descent with
    the flow through the disc reversed, or 0/0 with no flow at all) the annulus is left
    uncontracted (K_v = 1); a finite positive K_v outside [K_V_MIN, K_V_MAX] is clipped.
    K_v > 0 always, so r' is strictly increasing. Implemented with a cumulative sum.
    """
    v = _f(v_ia_mps)
    vx = _f(v_axial_mps)[..., None]
    kd = _f(k_d)[..., None]
    r = _f(r_m)
    shape = np.broadcast_shapes(r.shape, v.shape, vx.shape, kd.shape)
    if shape[-1] < 2:
        raise ValueError(f"contracted_radii needs >= 2 radial stations, got shape {shape}")
    r = np.broadcast_to(r, shape)
    vsum = v[..., 1:] + v[..., :-1]
    num = 2.0 * vx + vsum
    den = 2.0 * vx + kd * vsum
    with np.errstate(divide="ignore", invalid="ignore"):
        k_raw = num / den
    usable = np.isfinite(k_raw) & (k_raw > 0.0)
    k_v = np.where(usable, np.clip(k_raw, K_V_MIN, K_V_MAX), 1.0)
    annulus_guarded = np.broadcast_to(~usable | (k_v != k_raw), k_v.shape)
    r1 = r[..., :1]
    d_area = r[..., 1:] ** 2 - r[..., :-1] ** 2
    r_outer = np.sqrt(r1**2 + np.cumsum(d_area * k_v, axis=-1))
    r_prime = np.concatenate([np.broadcast_to(r1, r_outer.shape[:-1] + (1,)), r_outer], -1)
    return Contraction(r_prime, k_v, annulus_guarded, np.any(annulus_guarded, axis=-1))


# --------------------------------------------------------------------------- Eq. 3
def slipstream_profiles(r_m, r_prime_m, v_ia, v_it, k_d) -> tuple[np.ndarray, np.ndarray]:
    """Slipstream velocity profiles at the wing, Eq. 3.

    v'_ia,m = k_d v_ia,m (axial, grown by the development factor) and
    v'_it,m = 2 v_it,m (r_m / r'_m) (swirl doubled behind the disc, then scaled to conserve
    angular momentum: v'_it r' = 2 v_it r). Where r'_m = 0 (hub radius 0, so r_m = 0 too) the
    ratio r/r' is taken as 1, its value at the first station whenever r_1 > 0.

    Args: r_m, r_prime_m, v_ia, v_it (..., n); k_d (...). Returns (v'_ia, v'_it), (..., n).
    """
    r, rp = _f(r_m), _f(r_prime_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(rp > 0.0, r / np.where(rp > 0.0, rp, 1.0), 1.0)
    return _f(k_d)[..., None] * _f(v_ia), 2.0 * _f(v_it) * ratio


# --------------------------------------------------------------------------- Eq. 4
@nb.njit(**JIT)
def _bracket(x, row, xp):
    """Per element e: the station interval i0 (xp[row[e], i0] <= x[e], clamped to the ends)
    and the clamped fraction t in [0, 1] across it (0 across a zero-width interval)."""
    n = xp.shape[1]
    i0 = np.empty(x.shape[0], dtype=np.int64)
    t = np.empty(x.shape[0])
    for e in range(x.shape[0]):
        r = row[e]
        cnt = 0
        for j in range(n):
            cnt += xp[r, j] <= x[e]
        i = min(max(cnt - 1, 0), n - 2)
        width = xp[r, i + 1] - xp[r, i]
        f = (x[e] - xp[r, i]) / width if width > 0.0 else 0.0
        i0[e] = i
        t[e] = min(max(f, 0.0), 1.0)
    return i0, t


def _interp_last(x, xp, *fps) -> list[np.ndarray]:
    """Linear interpolation of each fp(xp) at x, row-wise: x (S), xp/fp (L, n), S and L
    broadcast. Clamped to the end values outside [xp_1, xp_n]; compiled, one bracket
    search for all ``fps``."""
    n = xp.shape[-1]
    shape = np.broadcast_shapes(np.shape(x), xp.shape[:-1])
    rows = np.broadcast_to(np.arange(int(np.prod(xp.shape[:-1]))).reshape(xp.shape[:-1]),
                           shape).ravel()
    xb = np.ascontiguousarray(np.broadcast_to(x, shape), dtype=float).ravel()
    xp2 = np.ascontiguousarray(xp, dtype=float).reshape(-1, n)
    i0, t = _bracket(xb, np.ascontiguousarray(rows), xp2)
    at = rows * n + i0  # flat index of each element's lower station (take: faster than [r, i])
    out = []
    for fp in fps:
        f2 = np.ascontiguousarray(np.broadcast_to(fp, xp.shape)).reshape(-1)
        f0, f1 = np.take(f2, at), np.take(f2, at + 1)
        out.append((f0 + t * (f1 - f0)).reshape(shape))
    return out


def _axis_coordinates(points, centre, axis):
    """Axial coordinate along the unit thrust axis, radial vector and radius of each point."""
    t = _f(axis)
    t = t / np.linalg.norm(t, axis=-1, keepdims=True)
    d = _f(points) - _f(centre)
    s = np.sum(d * t, axis=-1)
    r_vec = d - s[..., None] * t
    return t, s, r_vec, np.linalg.norm(r_vec, axis=-1)


def slipstream_frame(points, centre, axis) -> tuple:
    """(t, s, r_vec, r, t x r_vec) of ``points`` about the thrust axis (``_axis_coordinates``
    and the swirl direction): the flow-independent part of ``slipstream_velocity``."""
    t, s, r_vec, r = _axis_coordinates(points, centre, axis)
    return t, s, r_vec, r, cross(t, r_vec)


def inside_slipstream(points, centre, axis, r_edge, downstream_only: bool = True) -> np.ndarray:
    """Mask of points inside the slipstream tube (radius ``r_edge`` about the thrust axis).

    The tube is coincident with the propeller axis through ``centre`` (not blown away, as the
    paper assumes); with ``downstream_only`` points ahead of the disc plane are outside.
    points (..., 3), centre/axis (3,) or broadcasting (..., 3), r_edge (...). Returns (...).
    """
    _, s, _, r = _axis_coordinates(points, centre, axis)
    mask = r <= _f(r_edge)
    return mask & (s <= 0.0) if downstream_only else mask


def slipstream_velocity(
    points, centre, axis, radius_stations_prime, v_ia_prime, v_it_prime, rotation_sign,
    freestream=None, downstream_only: bool = True, frame=None,
) -> np.ndarray:  # fmt: skip
    """Flow velocity at points in the slipstream, Eq. 4, in any right-handed frame.

    The paper's form (aero axes x aft, y starboard, z up; theta from +y toward +z):
    v_x = V_x + v'_ia(r), v_y = V_y -+ v'_it(r) sin(theta), v_z = V_z +- v'_it(r) cos(theta),
    upper signs for a propeller turning clockwise seen from the front (a thrust axis -x_aero
    with ``Rotation.LEFT``). Frame-free, that is v = V + v'_ia(r) (-t) + sign v'_it(r) (t x e_r)
    with t the unit thrust axis, e_r the radial unit vector from the axis, sign the rotation.

    Profiles are linear in r between the contracted stations r'_m and zero for r > r'_n (and,
    with ``downstream_only``, ahead of the disc plane). Inside the nacelle radius r < r'_1 the
    axial velocity holds its first-station value and the swirl goes to zero linearly (solid-
    body rotation v'_it,1 r / r'_1): continuous, defined on the axis, no velocity hole behind
    the nacelle (whose own wake is not modelled).

    Args:
        points: (..., 3) positions. centre, axis: disc centre and thrust direction (3,) or
            broadcasting (..., 3); axis need not be unit length.
        radius_stations_prime, v_ia_prime, v_it_prime: (L..., n) contracted stations and the
            Eq. 3 profiles; L broadcasts against points' leading axes (numpy rules), e.g.
            (n,) for one condition, or (B, 1, n) for points (B, P, 3).
        rotation_sign: +1 right-handed about the thrust axis, -1 left; broadcasts.
        freestream: optional (..., 3) external velocity added everywhere.
        frame: ``slipstream_frame(points, centre, axis)`` when already made (it depends on
            the points and the propeller only, so the flow cases and conditions on one mesh
            share it; the same bits as without).
    Returns: (..., 3) induced velocity (plus freestream when given), m/s.
    """
    t, s, r_vec, r, swirl = (slipstream_frame(points, centre, axis) if frame is None
                             else frame)
    rp = _f(radius_stations_prime)
    vt_st = _f(v_it_prime)
    va, vt = _interp_last(r, rp, _f(v_ia_prime), vt_st)
    r1 = rp[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        core = vt_st[..., 0] * (np.minimum(r, r1) / np.where(r1 > 0.0, r1, 1.0))
    vt = np.where(r < r1, core, vt)
    inside = r <= rp[..., -1]
    if downstream_only:
        inside = inside & (s <= 0.0)
    va = np.where(inside, va, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(inside & (r > 0.0), _f(rotation_sign) * vt / np.where(r > 0.0, r, 1.0), 0.0)
    v = np.empty(np.broadcast_shapes(va.shape + (3,), swirl.shape, t.shape))
    for c in range(3):  # -v'_ia t + w (t x r), a component at a time (faster)
        np.multiply(-va, t[..., c], out=v[..., c])
        v[..., c] += w * swirl[..., c]
    return v if freestream is None else v + _f(freestream)


# --------------------------------------------------------------------------- Eq. 5
def validity_ratio(v_normal_mps, v_axial_mps, v_ia_prime_mps, radius_m, s_m) -> np.ndarray:
    """Ratio of the two sides of Eq. 5, V_z << (R/s)(V_x + v'_ia): |V_z| / ((R/s)(V_x + v'_ia)).

    V_z: freestream velocity normal to the propeller axis, V_x: axial freestream, v'_ia: the
    slipstream axial increment at the wing (e.g. its mean), R: tip radius, s: disc-to-wing
    distance. np.inf where V_x + v'_ia <= 0 (no slipstream reaches the wing); 0 at s = 0.
    Small means the slipstream stays on the axis (the model's assumption).
    """
    vz, vx, vi = _f(v_normal_mps), _f(v_axial_mps), _f(v_ia_prime_mps)
    total = vx + vi
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs(vz) * _f(s_m) / (_f(radius_m) * total)
    return np.where(total > 0.0, ratio, np.inf)


def slipstream_valid(
    v_normal_mps, v_axial_mps, v_ia_prime_mps, radius_m, s_m, limit=SLIPSTREAM_VALIDITY_LIMIT
) -> np.ndarray:
    """Eq. 5 as a test: ``validity_ratio(...) <= limit`` (default SLIPSTREAM_VALIDITY_LIMIT)."""
    return validity_ratio(v_normal_mps, v_axial_mps, v_ia_prime_mps, radius_m, s_m) <= limit


# --------------------------------------------------------------------------- Eq. 8
def glauert_induced_velocity(
    thrust_N, density_kgpm3, disc_area_m2, airspeed_mps, alpha_disc_rad, iterations: int = 80
) -> np.ndarray:
    """Glauert's momentum induced velocity v_ia at the disc, Eq. 8.

    v^4 + 2 V v^3 cos(a) + v^2 V^2 = (T / (2 rho A))^2, i.e. T = 2 rho A v V' with
    V'^2 = (V cos a + v)^2 + (V sin a)^2. So ``alpha_disc_rad`` is measured from the propeller
    axis (V cos a is the axial component, positive flowing aft through the disc like v_ia):
    a = 0 gives v (V + v) = T/(2 rho A), a = 90 deg (edge-on) v^2 (v^2 + V^2) = (T/(2 rho A))^2.
    V is signed (docs/conventions.md): V < 0 is flow from behind. The sign of v follows the thrust
    (T < 0 is solved as the mirrored problem, V cos a -> -V cos a).

    Root: the smallest positive one, which is momentum theory's self-consistent branch: the
    only root for V cos a >= 0 (normal working state); with the flow opposing the induced
    velocity it is the windmill-brake root where that exists (V cos a <= -2 v_h in axial flow;
    windmilling at small negative thrust gives v -> T/(2 rho A V), continuous as T -> 0), and
    else (vortex-ring range, -2 v_h < V cos a < 0 axially) the single root that continues
    the normal working state: formal there, not physics (aero.propeller owns that model).
    Between the last two it jumps, as momentum theory does.

    Solver: scaled by q = max(v_h, |V|) (v_h^2 = |T|/(2 rho A)), u = |v|/q solves
    u H(u) = eps, H = hypot(u + c, s), eps = v_h^2/q^2, c = V cos a/q, s = V sin a/q (all <= 1,
    no overflow). The quartic's turning points are closed form (2u^2 + 3cu + c^2 + s^2 = 0);
    they give a bracket in which it is monotone about the wanted root, and a bracketed
    Newton-bisection converges there for every condition at once.
    """
    t = _f(thrust_N)
    w = np.abs(t) / (2.0 * _f(density_kgpm3) * _f(disc_area_m2))
    vh = np.sqrt(w)
    V = _f(airspeed_mps)
    a = _f(alpha_disc_rad)
    q = np.maximum(vh, np.abs(V))
    q = np.where(q > 0.0, q, 1.0)
    sgn = np.where(t < 0.0, -1.0, 1.0)
    eps, c, s = (vh / q) ** 2, sgn * V * np.cos(a) / q, V * np.sin(a) / q
    eps, c, s, vh, sgn, q = np.broadcast_arrays(eps, c, s, vh, sgn, q)

    def g(u):  # u^2 H^2 - eps^2, factored for accuracy; same sign as u H - eps
        uh = u * np.hypot(u + c, s)
        return (uh - eps) * (uh + eps)

    disc = c * c - 8.0 * s * s  # = 9c^2 - 8(c^2 + s^2)
    turning = (c < 0.0) & (disc >= 0.0)
    sq = np.sqrt(np.where(turning, disc, 0.0))
    u_max, u_min = (-3.0 * c - sq) / 4.0, (-3.0 * c + sq) / 4.0  # local max, local min
    low_branch = turning & (g(u_max) >= 0.0)  # a (windmill-brake) root left of the maximum
    mu = np.hypot(c, s)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        hi = np.where(c >= 0.0, np.minimum(np.sqrt(eps), eps / mu), np.abs(c) + np.sqrt(eps))
        u_small = eps / mu  # h(u) ~ mu u for small u: a guess below the windmill-brake root
        # every root has u (u + mu) >= u H(u) = eps: a positive lower bound for all of them
        u_low = np.nan_to_num(2.0 * eps / (mu + np.hypot(mu, 2.0 * np.sqrt(eps))))
    lo = np.maximum(np.where(turning & ~low_branch, u_min, 0.0), u_low)
    hi = np.where(low_branch, u_max, np.maximum(hi, lo))
    u = np.where(low_branch, np.minimum(u_small, u_max), hi)
    for _ in range(iterations):
        gu = g(u)
        lo = np.where(gu < 0.0, u, lo)
        hi = np.where(gu >= 0.0, u, hi)
        dg = 2.0 * u * ((u + c) ** 2 + s * s + u * (u + c))
        with np.errstate(divide="ignore", invalid="ignore"):
            step = u - gu / dg
        mid = np.where((lo > 0.0) & (hi > 4.0 * lo), np.sqrt(lo * hi), 0.5 * (lo + hi))
        u_new = np.where((step >= lo) & (step <= hi), step, mid)
        done = np.all(np.abs(u_new - u) <= 1e-14 * np.abs(u_new))
        u = u_new
        if done:
            break
    return np.where(vh > 0.0, sgn * q * u, 0.0)


def glauert_uniform_profile(r_prime_edge_m, v_ia, n_stations: int = 2):
    """The Eq. 8 alternative slipstream: constant axial-only increment 2 v_ia, no swirl.

    Over 0 <= r <= R' (the edge). With Glauert's fully developed wake, mass conservation from
    the disc gives R' = R sqrt((V_x + v_ia)/(V_x + 2 v_ia)), i.e. R/sqrt(2) in hover
    (``slipstream_from_disc`` computes it with Eq. 2's guard, k_d = 2, no hub).
    Returns (r', v'_ia, v'_it), each (..., n_stations) with n_stations >= 2 equal spacing.
    """
    edge, v = np.broadcast_arrays(_f(r_prime_edge_m), _f(v_ia))
    frac = np.linspace(0.0, 1.0, max(int(n_stations), 2))
    r_prime = edge[..., None] * frac
    va = np.broadcast_to(2.0 * v[..., None], r_prime.shape).copy()
    return r_prime, va, np.zeros_like(r_prime)


# --------------------------------------------------------------------------- selection
class SlipstreamModel(enum.Enum):
    """Which slipstream the panel method sees (selectable per run)."""

    BLADE_ELEMENT = "blade_element"  # Eqs. 2-3 from the blade-element v_ia(r), v_it(r)
    GLAUERT = "glauert"  # Eq. 8: uniform 2 v_ia, axial only (Sec. IV)


@dataclass(frozen=True, eq=False)
class SlipstreamProfile:
    """The slipstream at the wing as the panel method consumes it.

    Attributes:
        r_prime_m, v_ia_prime, v_it_prime: contracted stations and velocities, (..., n).
        edge_radius_m: slipstream edge r'_n, (...) (a mesh zone boundary).
        guarded: True where Eq. 2's guard changed the contraction, (...).
    """

    r_prime_m: np.ndarray
    v_ia_prime: np.ndarray
    v_it_prime: np.ndarray
    edge_radius_m: np.ndarray
    guarded: np.ndarray

    def velocity(self, points, centre, axis, rotation_sign, freestream=None, **kw) -> np.ndarray:
        """Eq. 4 at ``points`` for this profile (see :func:`slipstream_velocity`)."""
        prof = (self.r_prime_m, self.v_ia_prime, self.v_it_prime)
        return slipstream_velocity(points, centre, axis, *prof, rotation_sign, freestream, **kw)


def slipstream_from_disc(
    model: SlipstreamModel, r_m, v_ia, v_it, v_axial, k_d, *,
    thrust_N=None, density_kgpm3=None, airspeed_mps=None, alpha_disc_rad=None,
) -> SlipstreamProfile:  # fmt: skip
    """Slipstream at the wing from the disc solution, by the selected model.

    BLADE_ELEMENT: Eq. 2 contraction and Eq. 3 profiles of the disc v_ia(r), v_it(r).
    GLAUERT: Eq. 8 v_ia from ``thrust_N`` and ``density_kgpm3`` (required) on the full disc
    pi R^2 (R = r_m[..., -1]), flow ``airspeed_mps`` at ``alpha_disc_rad`` from the axis
    (default: V_x along the axis); a uniform 2 v_ia with the same station count as r_m and the
    fully developed edge radius; v_it and k_d are not used.
    Shapes: r_m (n,) or (..., n); v_ia, v_it (..., n); v_axial, k_d, thrust (...).
    """
    model = SlipstreamModel(model)
    if model is SlipstreamModel.BLADE_ELEMENT:
        con = contracted_radii(r_m, v_ia, v_axial, k_d)
        va, vt = slipstream_profiles(r_m, con.r_prime_m, v_ia, v_it, k_d)
        va, vt = np.broadcast_arrays(va, vt)
        return SlipstreamProfile(con.r_prime_m, va, vt, con.r_prime_m[..., -1], con.guarded)
    if thrust_N is None or density_kgpm3 is None:
        raise ValueError("SlipstreamModel.GLAUERT needs thrust_N and density_kgpm3")
    r = _f(r_m)
    tip = r[..., -1]
    v_x = _f(v_axial)
    speed = v_x if airspeed_mps is None else airspeed_mps
    alpha = 0.0 if alpha_disc_rad is None else alpha_disc_rad
    v = glauert_induced_velocity(thrust_N, density_kgpm3, np.pi * tip**2, speed, alpha)
    disc_r = np.stack([np.zeros_like(tip), tip], -1)
    con = contracted_radii(disc_r, np.stack([v, v], -1), v_x, 2.0)
    rp, va, vt = glauert_uniform_profile(con.r_prime_m[..., -1], v, r.shape[-1])
    return SlipstreamProfile(rp, va, vt, rp[..., -1], con.guarded)
