"""Full-azimuth blade-element propeller solution (paper Sec. II), batched over conditions.

The disc is cut into ``n_radial`` x ``n_azimuth`` elements. Each element sees its own
external flow: the vehicle's velocity through the air at the CG plus the virtual velocity
omega x (P - CG) of body rates, split into an axial part V_a (positive when the vehicle moves
along the thrust axis) and the in-plane part. The per-element momentum balance is solved in
``aero.bem_kernel``; the element loads are integrated over radius and azimuth into all six
loads, moved to body axes about the CG. Power matching finds the shaft speed where absorbed
power equals the engine's power available at a throttle setting.

Frames: body FRD throughout. The propeller frame has e1 = thrust axis, e2/e3 completing a
right-handed triad (e2 the body Y direction projected into the disc for an X-axis rotor);
azimuth psi is measured from e2 toward e3. Blade motion direction
e_psi = s (e1 x e_r), s = +1 for a right-handed rotor.

Coefficients follow docs/conventions.md: CT = T/(rho n^2 D^4), CP = P/(rho n^3 D^5), J = V_a/(n D),
FM = CT^1.5 / (sqrt(pi/2) CP).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from aero import bem_kernel, vortex_ring
from aero.airfoil import load_blade_section
from aero.geometry import EngineCurve, Propeller
from aero.slipstream import (
    SlipstreamModel,
    SlipstreamProfile,
    development_factor,
    slipstream_from_disc,
)
from aero.threads import one_numba_thread
from aero.vec import cross

#: Sea-level standard density, kg/m^3, and dynamic viscosity, Pa s (ISA).
RHO0_KGPM3 = 1.225
MU0_PAS = 1.7894e-5
SOUND_SPEED0_MPS = 340.294

_RPM_PER_RADPS = 60.0 / (2.0 * np.pi)

#: Propeller model forms (``discretise(..., model=...)``): ``"paper"`` is the paper's method
#: (Sec. II) as first implemented, kept bit for bit; ``"default"`` is the product's form, which
#: differs in one input only: the cambered blade polars at e^N amplification N = 9 instead of
#: 10 (``aero.airfoil.load_blade_section``), the one change the UIUC propeller set of issue 15
#: supports on balance (docs/validation/propellers.md).
MODEL_FORMS = ("default", "paper")


@dataclass(frozen=True, eq=False)
class PropellerModel:
    """A propeller discretised into blade elements (the solver's precomputed input).

    Attributes:
        propeller: the geometry it came from.
        r_m: element mid radii (n_r,), m; dr_m their widths (n_r,), m.
        chord_m, beta_rad, sigma: chord, blade angle and local solidity B c/(2 pi r) (n_r,).
        psi_rad: azimuth stations (n_psi,), rad, from e2 toward e3.
        frame: (3, 3) rows e1 (thrust axis), e2, e3 in body FRD.
        re_table, cl_table, cd_table, alpha0_rad, dalpha_rad: blade-section data on a
            uniform alpha grid (stall cut-off applied as the paper does for blades).
        form: the model form it was made for (one of ``MODEL_FORMS``).
    """

    propeller: Propeller
    r_m: np.ndarray
    dr_m: np.ndarray
    chord_m: np.ndarray
    beta_rad: np.ndarray
    sigma: np.ndarray
    psi_rad: np.ndarray
    frame: np.ndarray
    re_table: np.ndarray
    cl_table: np.ndarray
    cd_table: np.ndarray
    alpha0_rad: float
    dalpha_rad: float
    form: str = "default"

    @property
    def n_radial(self) -> int:
        return self.r_m.shape[0]

    @property
    def n_azimuth(self) -> int:
        return self.psi_rad.shape[0]


def propeller_frame(axis) -> np.ndarray:
    """Rows (e1, e2, e3): e1 the unit thrust axis, e2 toward body +Y (or +Z if e1 is along Y)."""
    e1 = np.asarray(axis, dtype=float)
    e1 = e1 / np.linalg.norm(e1)
    ref = np.array([0.0, 1.0, 0.0]) if abs(e1[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e2 = ref - np.dot(ref, e1) * e1
    e2 /= np.linalg.norm(e2)
    e3 = np.cross(e1, e2)
    return np.array([e1, e2, e3])


def discretise(prop: Propeller, n_radial: int = 20, n_azimuth: int = 36,
               stall_cutoff: bool = True, model: str = "default") -> PropellerModel:
    """Cut ``prop`` into blade elements: cosine spacing from hub to tip, uniform azimuth.

    ``stall_cutoff`` limits post-stall blade lift at the stall value (paper Sec. II: "more
    accurate results are obtained at low advance ratios if the post-stall lift coefficient
    data are cut off at the stall value"). ``model`` is the model form (``MODEL_FORMS``):
    it picks the blade-section table (``aero.airfoil.load_blade_section``).
    """
    if n_radial < 2 or n_azimuth < 1:
        raise ValueError(f"need n_radial >= 2 and n_azimuth >= 1, got {n_radial}, {n_azimuth}")
    if model not in MODEL_FORMS:
        raise ValueError(f"unknown propeller model {model!r}; known: {', '.join(MODEL_FORMS)}")
    radius = prop.radius_m
    t = np.linspace(0.0, 1.0, n_radial + 1)
    edges = prop.hub_radius_m + (radius - prop.hub_radius_m) * 0.5 * (1.0 - np.cos(np.pi * t))
    r = 0.5 * (edges[1:] + edges[:-1])
    dr = np.diff(edges)
    blade = prop.blade
    chord = np.interp(r / radius, blade.r_R, blade.c_R) * radius
    beta = np.interp(r / radius, blade.r_R, blade.beta_rad)
    sigma = prop.blades * chord / (2.0 * np.pi * r)
    psi = 2.0 * np.pi * np.arange(n_azimuth) / n_azimuth
    table = load_blade_section(prop.section, model)
    if stall_cutoff:
        table = table.with_stall_cutoff()
    alpha = table.alpha_rad
    return PropellerModel(
        propeller=prop, r_m=r, dr_m=dr, chord_m=chord, beta_rad=beta, sigma=sigma, psi_rad=psi,
        frame=propeller_frame(prop.axis), re_table=np.ascontiguousarray(table.reynolds),
        cl_table=np.ascontiguousarray(table.cl), cd_table=np.ascontiguousarray(table.cd),
        alpha0_rad=float(alpha[0]), dalpha_rad=float(alpha[1] - alpha[0]), form=model,
    )


def flight_condition_velocity(airspeed_mps, alpha_rad, beta_rad) -> np.ndarray:
    """Body-axis velocity through the air (u, v, w) from the paper's signed (V, alpha, beta).

    u = V cos(alpha) cos(beta), v = V sin(beta), w = V sin(alpha) cos(beta)  (docs/conventions.md).
    Broadcasts; returns (..., 3) in m/s.
    """
    v = np.asarray(airspeed_mps, dtype=float)
    a = np.asarray(alpha_rad, dtype=float)
    b = np.asarray(beta_rad, dtype=float)
    v, a, b = np.broadcast_arrays(v, a, b)
    return np.stack([v * np.cos(a) * np.cos(b), v * np.sin(b), v * np.sin(a) * np.cos(b)], -1)


@dataclass(frozen=True, eq=False)
class MatchState:
    """Where a power match ended, to seed a neighbouring problem's (``solve(seed=...)``): the
    shaft speed, rad/s, the absorbed power there, W, its power-law exponent dln P/dln omega
    and slope dP/domega, W s/rad (N,), and the elements' inflow angles, rad, and residual
    slopes dR/dphi (N, n_r, n_psi)."""

    omega_radps: np.ndarray
    power_W: np.ndarray
    k: np.ndarray
    dpdw: np.ndarray
    phi_rad: np.ndarray
    slope: np.ndarray


@dataclass(frozen=True, eq=False)
class PropellerSolution:
    """Loads and flow of one propeller at N conditions (leading axis N everywhere).

    ``axial_inflow_mps`` / ``inplane_inflow_mps``: the external flow at the disc centre
    along / normal to the thrust axis (V_a > 0 when moving along the thrust axis).

    Forces/moments are in body FRD; moments about the CG given to the solver.
    ``v_axial_disc_mps`` / ``v_tangential_disc_mps`` (N, n_r): the disc-averaged induced
    velocities v_ia(r), v_it(r) at the disc (the slipstream model's input): the mean over
    azimuth of F v, F v_t, where F is the Prandtl loss factor -- the circumferential
    average of the flow between the blades' vortex sheets, not the value at the blade.
    Element arrays (only with ``store_elements``) are (N, n_r, n_psi): ``dT_dr_Npm`` thrust
    per unit radius of all B blades at that azimuth, ``dFip_dr_Npm`` in-plane load per unit
    radius (positive opposing the rotation), ``v_axial_mps`` / ``v_tangential_mps`` the
    induced velocities at the blade. ``n_solves``: element solutions per condition (the
    power-match cost). ``match_state``: where the power match ended (``MatchState``; None at
    fixed rpm), to seed a neighbouring problem's match (``solve(seed=...)``).
    ``vortex_ring_fraction``: share of elements whose momentum balance used the empirical
    vortex-ring/turbulent-wake model. ``converged``: every element and the power match
    converged.
    """

    model: PropellerModel
    rpm: np.ndarray
    thrust_N: np.ndarray
    torque_Nm: np.ndarray
    power_W: np.ndarray
    force_body_N: np.ndarray
    moment_body_Nm: np.ndarray
    axial_inflow_mps: np.ndarray
    inplane_inflow_mps: np.ndarray
    density_kgpm3: np.ndarray
    v_axial_disc_mps: np.ndarray
    v_tangential_disc_mps: np.ndarray
    vortex_ring_fraction: np.ndarray
    converged: np.ndarray
    n_solves: np.ndarray | None = None
    match_state: MatchState | None = None
    dT_dr_Npm: np.ndarray | None = None
    dFip_dr_Npm: np.ndarray | None = None
    v_axial_mps: np.ndarray | None = None
    v_tangential_mps: np.ndarray | None = None

    @property
    def n_rps(self) -> np.ndarray:
        return self.rpm / 60.0

    @property
    def J(self) -> np.ndarray:
        """Advance ratio from the axial inflow, V_a/(n D)."""
        d = self.model.propeller.diameter_m
        return self.axial_inflow_mps / np.maximum(self.n_rps * d, 1e-12)

    @property
    def CT(self) -> np.ndarray:
        d = self.model.propeller.diameter_m
        return self.thrust_N / (self.density_kgpm3 * np.maximum(self.n_rps, 1e-12) ** 2 * d**4)

    @property
    def CP(self) -> np.ndarray:
        d = self.model.propeller.diameter_m
        return self.power_W / (self.density_kgpm3 * np.maximum(self.n_rps, 1e-12) ** 3 * d**5)

    @property
    def eta(self) -> np.ndarray:
        """Propulsive efficiency J CT / CP (NaN where J = 0: undefined)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            e = self.J * self.CT / self.CP
        return np.where(np.abs(self.J) > 1e-12, e, np.nan)

    @property
    def figure_of_merit(self) -> np.ndarray:
        """FM = CT^1.5 / (sqrt(pi/2) CP) (static/hover measure)."""
        ct = np.maximum(self.CT, 0.0)
        return ct**1.5 / (np.sqrt(np.pi / 2.0) * self.CP)


def _as_batch(x, n, width=None) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if width is None:
        return np.ascontiguousarray(np.broadcast_to(a, (n,)))
    return np.ascontiguousarray(np.broadcast_to(a, (n, width)))


def _batch_size(velocity_body, *per_condition) -> int:
    """N from the (N, 3) velocity and any (N,) per-condition inputs (scalars broadcast)."""
    v = np.asarray(velocity_body, dtype=float)
    sizes = [1 if v.ndim == 1 else v.shape[0]]
    sizes += [np.size(x) for x in per_condition if x is not None and np.ndim(x) > 0]
    n = max(sizes)
    if any(k not in (1, n) for k in sizes):
        raise ValueError(f"inconsistent batch sizes {sizes}")
    return n


def solve(model: PropellerModel, velocity_body_mps, *, rpm=None, throttle=None,
          omega_body_radps=(0.0, 0.0, 0.0), cg_m=(0.0, 0.0, 0.0), density_kgpm3=RHO0_KGPM3,
          engine: EngineCurve | None = None, rpm_guess=None, seed: MatchState | None = None,
          store_elements: bool = False) -> PropellerSolution:
    """Solve the propeller at N conditions, at fixed ``rpm`` or power-matched at ``throttle``.

    Args:
        velocity_body_mps: (N, 3) or (3,) vehicle velocity through the air at the CG, body FRD.
        rpm: (N,) or scalar shaft speed, rev/min (fixed-speed solution).
        throttle: (N,) or scalar 0..1: power-matched to ``engine`` (default: the propeller's).
        omega_body_radps: body rates (p, q, r), rad/s; their virtual velocities omega x r
            are superimposed on the external flow of every element.
        cg_m: moment reference and rate centre in body FRD, m.
        density_kgpm3: air density; the engine's power available is used as given.
        rpm_guess: first guess of the power-matched speed, rev/min. Without it a coarse
            (8 x 6 element) power match supplies the guess, the power-law exponent and the
            slope of the absorbed power.
        seed: instead, the end of a neighbouring problem's power match (``MatchState``, N
            rows: e.g. the same rotor at a slightly different flow or throttle): its power
            model gives the first speed, and its element angles start the first solve.
        store_elements: keep the (N, n_r, n_psi) element loads and induced velocities.
    """
    if (rpm is None) == (throttle is None):
        raise ValueError("give exactly one of rpm= or throttle=")
    n = _batch_size(velocity_body_mps, rpm, throttle, density_kgpm3)
    vel = _as_batch(velocity_body_mps, n, 3)
    omg = _as_batch(omega_body_radps, n, 3)
    rho = _as_batch(density_kgpm3, n)
    prop = model.propeller
    if rpm is not None:
        out = _run_kernel(model, vel, omg, rho, cg_m, _as_batch(rpm, n) / _RPM_PER_RADPS,
                          None, None, store_elements, np.full(n, 3.0))
    else:
        eng = engine if engine is not None else prop.engine
        if eng is None:
            raise ValueError(f"propeller {prop.name!r} has no engine curve: give rpm= instead")
        tau = _as_batch(throttle, n)
        k0, dpdw0 = np.full(n, 3.0), None
        if seed is not None and rpm_guess is not None:
            raise ValueError("give at most one of rpm_guess= and seed=")
        if seed is not None:
            want = (n, model.n_radial, model.n_azimuth)
            if seed.phi_rad.shape != want or seed.omega_radps.shape != (n,):
                raise ValueError(f"seed: element angles {seed.phi_rad.shape} and speeds "
                                 f"{seed.omega_radps.shape}, expected {want} and ({n},)")
            omega0, k0, dpdw0 = seed.omega_radps, seed.k, seed.dpdw
        elif rpm_guess is not None:
            omega0 = _as_batch(rpm_guess, n) / _RPM_PER_RADPS
        else:
            coarse = _coarse_model(model)
            pre = _run_kernel(coarse, vel, omg, rho, cg_m, np.full(n, 5000.0 / _RPM_PER_RADPS),
                              tau, eng, False, k0.copy())
            omega0, k0, dpdw0 = pre.omega, pre.k, pre.dpdw
        out = _run_kernel(model, vel, omg, rho, cg_m, omega0, tau, eng, store_elements, k0,
                          dpdw0, seed)
    omega = out.omega
    e1 = model.frame[0]
    rel = np.asarray(prop.position_m, float) - np.asarray(cg_m, float)
    v_centre = vel + cross(omg, rel)  # vehicle velocity through the air at the disc centre
    return PropellerSolution(
        model=model, rpm=omega * _RPM_PER_RADPS, thrust_N=out.thrust,
        torque_Nm=out.torque, power_W=out.torque * omega, force_body_N=out.force,
        moment_body_Nm=out.moment, axial_inflow_mps=v_centre @ e1,
        inplane_inflow_mps=np.linalg.norm(v_centre - np.outer(v_centre @ e1, e1), axis=1),
        density_kgpm3=rho, v_axial_disc_mps=out.v_mean,
        v_tangential_disc_mps=out.vt_mean,
        dT_dr_Npm=out.dT if store_elements else None,
        dFip_dr_Npm=out.dF if store_elements else None,
        v_axial_mps=out.v if store_elements else None,
        v_tangential_mps=out.vt if store_elements else None,
        vortex_ring_fraction=out.vrs_frac, converged=out.converged & out.match_ok,
        n_solves=out.n_solves,
        match_state=None if rpm is not None else MatchState(
            out.omega, out.power_W, out.k, out.dpdw, out.phi, out.slope),
    )


@functools.lru_cache(maxsize=16)
def _coarse_model(model: PropellerModel) -> PropellerModel:
    """An 8 x 6 element version of ``model`` (first guesses for power matching)."""
    return discretise(model.propeller, 8, min(6, model.n_azimuth), stall_cutoff=True,
                      model=model.form) if model.n_radial > 8 else model


def _w(x) -> np.ndarray:
    """A writable, C-contiguous float64 copy: one compiled signature for every call."""
    return np.array(x, dtype=np.float64, order="C")


@functools.lru_cache(maxsize=64)
def _kernel_model(model: PropellerModel) -> tuple[bem_kernel.Rotor, bem_kernel.Sections]:
    """The model as the kernel takes it (``_w`` copies, which it only reads), made once per
    model rather than at every call; the rotor's ``rel_m`` (disc centre - CG) is the
    caller's to set."""
    prop = model.propeller
    e1, e2, e3 = (_w(e) for e in model.frame)
    rotor = bem_kernel.Rotor(
        e1=e1, e2=e2, e3=e3, rel_m=_w(np.zeros(3)), sign=prop.rotation.sign, r_m=_w(model.r_m),
        dr_m=_w(model.dr_m), chord_m=_w(model.chord_m), beta_rad=_w(model.beta_rad),
        sigma=_w(model.sigma), cos_psi=_w(np.cos(model.psi_rad)),
        sin_psi=_w(np.sin(model.psi_rad)), blades=float(prop.blades), radius_m=prop.radius_m,
        hub_radius_m=prop.hub_radius_m)
    sec = bem_kernel.Sections(_w(model.re_table), _w(model.cl_table), _w(model.cd_table),
                              model.alpha0_rad, model.dalpha_rad)
    return rotor, sec


@functools.lru_cache(maxsize=64)
def _kernel_engine(eng: EngineCurve | None) -> bem_kernel.EngineTable:
    """The engine curve's arrays as the kernel takes them (a placeholder without one)."""
    if eng is None:
        return bem_kernel.EngineTable(np.array([0.0, 1.0]), np.zeros(2), np.zeros(2))
    return bem_kernel.EngineTable(_w(eng.rpm), _w(eng.power_full_W), _w(eng.power_idle_W))


def _run_kernel(model: PropellerModel, vel, omg, rho, cg_m, omega0, tau, eng, store,
                k0, dpdw0=None, seed: MatchState | None = None) -> bem_kernel.Outputs:
    """One call of the compiled batch kernel; returns its output arrays. ``k0`` and ``dpdw0``
    (default none: nan) are the power match's first guesses of the absorbed power's exponent
    and slope (``bem_kernel.Outputs``); ``seed`` a seeded match's start (``solve``)."""
    prop = model.propeller
    n = vel.shape[0]
    rotor, sec = _kernel_model(model)
    rotor = rotor._replace(rel_m=_w(np.asarray(prop.position_m, float)
                                    - np.asarray(cg_m, float)))
    enabled = eng is not None
    rpm_hi = float(eng.rpm[-1]) * 1.5 if enabled else 1e6
    match = bem_kernel.PowerMatch(enabled, 50.0 / _RPM_PER_RADPS, rpm_hi / _RPM_PER_RADPS,
                                  enabled and seed is not None)
    cond = bem_kernel.Conditions(_w(omega0), np.zeros(n) if tau is None else _w(tau), _w(vel),
                                 _w(omg), _w(rho))
    settings = bem_kernel.Settings(MU0_PAS, 1.0 / SOUND_SPEED0_MPS, vortex_ring.VRS_G)
    n_r, n_psi = model.n_radial, model.n_azimuth
    el_shape = (n, n_r, n_psi) if store else (1, 1, 1)
    out = bem_kernel.Outputs(
        store=bool(store), force=np.zeros((n, 3)), moment=np.zeros((n, 3)), thrust=np.zeros(n),
        torque=np.zeros(n), v_mean=np.zeros((n, n_r)), vt_mean=np.zeros((n, n_r)),
        vrs_frac=np.zeros(n), converged=np.zeros(n, dtype=np.bool_), dT=np.zeros(el_shape),
        dF=np.zeros(el_shape), v=np.zeros(el_shape), vt=np.zeros(el_shape),
        omega=np.zeros(n), match_ok=np.zeros(n, dtype=np.bool_),
        n_solves=np.zeros(n, dtype=np.int64), n_evals=np.zeros(n, dtype=np.int64),
        phi=np.zeros((n, n_r, n_psi)) if seed is None else _w(seed.phi_rad),
        slope=np.zeros((n, n_r, n_psi)) if seed is None else _w(seed.slope), k=_w(k0),
        dpdw=np.full(n, np.nan) if dpdw0 is None else _w(dpdw0),
        power_W=np.zeros(n) if seed is None else _w(seed.power_W))
    batch_kernel()(cond, match, _kernel_engine(eng), rotor, sec, settings, out)
    return out


def batch_kernel():
    """The compiled batch kernel: ``bem_kernel.solve_batch`` on numba's threads, or
    ``solve_batch_serial`` in a process of one numba thread (``aero.threads.one_numba_thread``,
    as in the database build's workers), which then never compiles the parallel one; the
    same values either way."""
    return bem_kernel.solve_batch_serial if one_numba_thread() else bem_kernel.solve_batch


@dataclass(frozen=True, eq=False)
class AxialSolution:
    """Non-azimuthal (annulus) solution in purely axial inflow, (N,) and (N, n_r) arrays.

    ``v_axial_mps`` / ``v_tangential_mps`` are the induced velocities at the blade;
    ``loss_factor`` is Prandtl's F at each annulus (the annulus mean is F times them).
    """

    rpm: np.ndarray
    thrust_N: np.ndarray
    torque_Nm: np.ndarray
    power_W: np.ndarray
    v_axial_mps: np.ndarray
    v_tangential_mps: np.ndarray
    inflow_angle_rad: np.ndarray
    loss_factor: np.ndarray


def solve_axial(model: PropellerModel, axial_velocity_mps, rpm,
                density_kgpm3=RHO0_KGPM3) -> AxialSolution:
    """The classical non-azimuthal blade-element solution, one streamtube per annulus.

    An independent implementation (vectorised numpy, bisection on the inflow angle) of the
    same vortex-theory balance as the compiled full-azimuth kernel, for axial inflow only
    (V_a >= 0 here means climb or forward flight along the thrust axis). Used to check that
    the full-azimuth solution reduces to it when the inflow is axisymmetric.
    """
    from aero.airfoil import section_coefficients  # noqa: PLC0415 (light, cached)

    prop = model.propeller
    va = np.atleast_1d(np.asarray(axial_velocity_mps, dtype=float))
    n = va.shape[0]
    omega = np.broadcast_to(np.asarray(rpm, float), (n,)) / _RPM_PER_RADPS
    rho = np.broadcast_to(np.asarray(density_kgpm3, float), (n,))
    r = model.r_m[None, :]
    ut0 = omega[:, None] * r
    va2 = np.broadcast_to(va[:, None], ut0.shape)
    v0 = np.hypot(va2, ut0)
    phi0 = np.arctan2(va2, ut0)
    i75 = int(np.argmin(np.abs(model.r_m - 0.75 * prop.radius_m)))
    re75 = np.maximum(rho * np.hypot(va, omega * model.r_m[i75]) * model.chord_m[i75]
                      / MU0_PAS, 1.0)
    table = _model_table(model)

    def residual(phi):
        d = phi - phi0
        w_res = v0 * np.cos(d)
        w_ind = v0 * np.sin(d)
        cl, cd = section_coefficients(table, model.beta_rad[None, :] - phi, re75[:, None],
                                      mach=w_res / SOUND_SPEED0_MPS)
        s = np.maximum(np.abs(np.sin(phi)), 1e-6)
        b = prop.blades
        f_tip = 2 / np.pi * np.arccos(np.minimum(1.0, np.exp(
            -0.5 * b * (prop.radius_m - r) / (r * s))))
        f_hub = 2 / np.pi * np.arccos(np.minimum(1.0, np.exp(
            -0.5 * b * (r - prop.hub_radius_m) / (prop.hub_radius_m * s))))
        f = np.maximum(f_tip * f_hub, 1e-4)
        v_ax = w_ind * np.cos(phi)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(v_ax != 0.0, -va2 / v_ax, -1.0)
        u_ax = np.where((z > 0) & (z < 2), np.abs(v_ax) * np.interp(
            z, vortex_ring.VRS_Z, vortex_ring.VRS_G), np.abs(va2 + v_ax))
        res = model.sigma * cl * np.cos(d) - 4 * f * (u_ax / np.maximum(w_res, 1e-300)) * \
            np.sin(d)
        return res, w_res, w_ind, cl, cd, f

    r0 = residual(phi0)[0]
    far = phi0 + np.where(r0 > 0, 0.5 * np.pi - 1e-9, -0.5 * np.pi + 1e-9)
    lo, hi = phi0.copy(), far
    for _ in range(64):  # bisection: the bracket halves 64 times (below 1e-16 rad)
        mid = 0.5 * (lo + hi)
        fm = residual(mid)[0]
        same = (fm > 0) == (r0 > 0)
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    phi = 0.5 * (lo + hi)
    _res, w_res, w_ind, cl, cd, f_loss = residual(phi)
    qc = 0.5 * rho[:, None] * w_res**2 * model.chord_m[None, :] * prop.blades
    dT = qc * (cl * np.cos(phi) - cd * np.sin(phi))
    dF = qc * (cl * np.sin(phi) + cd * np.cos(phi))
    thrust = np.sum(dT * model.dr_m, axis=1)
    torque = np.sum(dF * model.r_m * model.dr_m, axis=1)
    return AxialSolution(rpm=omega * _RPM_PER_RADPS, thrust_N=thrust, torque_Nm=torque,
                         power_W=torque * omega, v_axial_mps=w_ind * np.cos(phi),
                         v_tangential_mps=w_ind * np.sin(phi), inflow_angle_rad=phi,
                         loss_factor=f_loss)


def _model_table(model: PropellerModel):
    """The model's section data as an ``aero.airfoil.SectionTable``."""
    from aero.airfoil import SectionTable  # noqa: PLC0415

    alpha = model.alpha0_rad + model.dalpha_rad * np.arange(model.cl_table.shape[1])
    return SectionTable(name=model.propeller.section, reynolds=model.re_table, alpha_rad=alpha,
                        cl=model.cl_table, cd=model.cd_table, symmetric=False,
                        source="PropellerModel")


def disc_stations(solution: PropellerSolution) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radial stations for the slipstream model (Eq. 2): the element edges from the nacelle
    (hub) radius r_1 to the tip R, with the disc-averaged v_ia, v_it there (mean of the two
    neighbouring elements; the end stations take their element's value).
    Returns (r_m (n+1,), v_ia (N, n+1), v_it (N, n+1))."""
    m = solution.model
    edges = np.concatenate([[m.propeller.hub_radius_m], m.r_m + 0.5 * m.dr_m])
    edges[-1] = m.propeller.radius_m

    def at_edges(v):
        mid = 0.5 * (v[:, 1:] + v[:, :-1])
        return np.concatenate([v[:, :1], mid, v[:, -1:]], axis=1)

    return edges, at_edges(solution.v_axial_disc_mps), at_edges(solution.v_tangential_disc_mps)


def slipstream_at(solution: PropellerSolution, distance_m: float,
                  model: SlipstreamModel = SlipstreamModel.BLADE_ELEMENT) -> SlipstreamProfile:
    """The contracted slipstream ``distance_m`` behind the disc (Eqs. 1-3, or Glauert's Eq. 8).

    k_d from Eq. 1 with s = ``distance_m``; the external axial velocity V_x is each
    condition's axial inflow at the disc centre; Glauert's Eq. 8 takes the whole inflow
    speed and its angle from the axis.
    """
    prop = solution.model.propeller
    r, va, vt = disc_stations(solution)
    k_d = development_factor(distance_m, prop.radius_m)
    v_x = solution.axial_inflow_mps
    speed = np.hypot(v_x, solution.inplane_inflow_mps)
    alpha_disc = np.arctan2(solution.inplane_inflow_mps, v_x)
    return slipstream_from_disc(model, r, va, vt, v_x, k_d,
                                thrust_N=solution.thrust_N, density_kgpm3=solution.density_kgpm3,
                                airspeed_mps=speed, alpha_disc_rad=alpha_disc)
