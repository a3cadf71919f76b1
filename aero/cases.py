"""Fundamental and auxiliary load cases of one flight condition (paper Sec. III).

One call solves a flight condition (V, alpha, beta, throttle) and its perturbations, with
one mesh, one wake geometry and one LU factorisation:

* flow cases, each with its own propeller solutions and slipstream (the paper: "different
  propeller flowfields corresponding to the different derivative conditions are used"):
  the fundamental case and perturbations of V, alpha, beta, p, q, r, symmetric throttle and
  differential throttle (starboard - port); ``flow_cases`` picks fewer (the database, which
  interpolates in V, alpha, beta and throttle, stores only the rate derivatives and solves
  only those cases);
* control cases: each control surface at several deflections (positive and negative), by
  rotating the onset flow on its panels (``aero.panel.deflected_normals``), so flap stall
  appears in the tabulated increments instead of a linear derivative that over-predicts.

Forces and moments are body FRD about the CG, inviscid (panel method + propellers) and
viscous (Eq. 6 corrections + body parasite drag + propellers); derivatives are forward
differences against the fundamental case per SI unit (m/s, rad, rad/s, 1), control
derivatives central differences at the smallest tabulated deflection. alpha-dot and beta-dot
derivatives are out of scope, as in the paper. The slipstream acts on the wing and the fins,
not on the canard or the body (the paper's assumption 2).
"""

from __future__ import annotations

import threading
import time
import weakref
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from aero import propeller as P
from aero.geometry import AeroGeometry, SurfaceKind, wing_midchord_distance
from aero.kernel_cache import JIT
from aero.mesh import Grid, Mesh, SlipstreamEdge, build_mesh
from aero.panel import (
    MeshInfluence,
    PanelSystem,
    induced_velocity,
    rotated_normals,
)
from aero.propeller_cache import PropellerCache, mirror_partners, solve_shared_all
from aero.slipstream import (
    SlipstreamModel,
    development_factor,
    slipstream_frame,
    slipstream_velocity,
)
from aero.threads import solver_threads
from aero.vec import cross
from aero.viscous import body_parasite_drag, viscous_correction

#: Auxiliary flow cases, their perturbation and its SI unit.
FLOW_CASES = (("V", "m/s"), ("alpha", "rad"), ("beta", "rad"), ("p", "rad/s"),
              ("q", "rad/s"), ("r", "rad/s"), ("throttle", "1"), ("throttle_diff", "1"))
#: The flow cases solved per condition: the fundamental, then the ``FLOW_CASES``.
N_FLOW = 1 + len(FLOW_CASES)
_FLOW_NAMES = tuple(name for name, _ in FLOW_CASES)
_FLOW_UNITS = dict(FLOW_CASES)
#: Model forms (``CaseSettings.model``, one list with ``aero.propeller.MODEL_FORMS``): "paper"
#: is the paper's method as published; "default" adds the corrections the propeller and
#: wing-propeller data call for (the propeller's blade polars, the wing upwash at the discs).
MODELS = P.MODEL_FORMS


@dataclass(frozen=True)
class FlightCondition:
    """The paper's signed (V, alpha, beta) with a throttle (both engines), SI units."""

    airspeed_mps: float
    alpha_rad: float
    beta_rad: float
    throttle: float
    density_kgpm3: float = P.RHO0_KGPM3


@dataclass(frozen=True)
class CaseSettings:
    """Perturbation sizes and tabulated control deflections of the auxiliary cases, and the
    wing-propeller interaction ``model`` (one of ``MODELS``: "paper" is the paper's method
    bit for bit, "default" adds the corrections of the tunnel-data validation)."""

    grid: str = "medium"
    d_airspeed_mps: float = 0.5
    d_angle_rad: float = float(np.radians(1.0))
    d_rate_radps: float = 0.1
    d_throttle: float = 0.02
    deflections_rad: tuple[float, ...] = tuple(np.radians([5.0, 15.0, 30.0]))
    slipstream_model: SlipstreamModel = SlipstreamModel.BLADE_ELEMENT
    n_radial: int = 20
    n_azimuth: int = 36
    model: str = "default"

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f"CaseSettings.model = {self.model!r}: expected one of "
                             f"{', '.join(repr(m) for m in MODELS)}")


@dataclass(frozen=True, eq=False)
class ConditionResult:
    """All load cases of one flight condition.

    ``case_names`` labels the leading axis K of the (K, 3) arrays: "fundamental", the
    names of the flow cases solved (all ``FLOW_CASES`` unless ``solve_condition`` was given
    fewer, in their order), then "CONTROL@+DEG" / "CONTROL@-DEG".
    """

    condition: FlightCondition
    case_names: tuple[str, ...]
    inviscid_force_N: np.ndarray
    inviscid_moment_Nm: np.ndarray
    viscous_force_N: np.ndarray
    viscous_moment_Nm: np.ndarray
    propeller_force_N: np.ndarray
    propeller_moment_Nm: np.ndarray
    propeller_rpm: np.ndarray
    propeller_power_W: np.ndarray
    mesh: Mesh
    n_panels: int
    seconds: float
    strips: dict = field(repr=False)

    def case(self, name: str) -> int:
        return self.case_names.index(name)

    def derivatives(self, viscous: bool = True) -> dict:
        """{CASE: {"force_body": [3], "moment_body": [3], "per": unit}} of the flow cases
        solved (forward differences) and the controls (central difference at the smallest
        deflection)."""
        f = self.viscous_force_N if viscous else self.inviscid_force_N
        m = self.viscous_moment_Nm if viscous else self.inviscid_moment_Nm
        out = {}
        for name, step in zip(self.strips["flow_cases"], self.strips["steps"], strict=True):
            k = self.case(name)
            out[name] = {"force_body": (f[k] - f[0]) / step, "moment_body": (m[k] - m[0]) / step,
                         "per": _FLOW_UNITS[name]}
        shift = self.strips["diff_shift"]  # mean-throttle shift of the differential case
        if shift and "throttle_diff" in out:
            h = self.strips["steps"][-1]
            for key in ("force_body", "moment_body"):
                out["throttle_diff"][key] = out["throttle_diff"][key] - shift / h * out[
                    "throttle"][key]
        for ctrl, defl in self.strips["controls"].items():
            d = defl[0]
            kp = self.case(f"{ctrl}@{np.degrees(d):+g}")
            km = self.case(f"{ctrl}@{-np.degrees(d):+g}")
            out[ctrl] = {"force_body": (f[kp] - f[km]) / (2 * d),
                         "moment_body": (m[kp] - m[km]) / (2 * d), "per": "rad"}
        return out

    def control_increments(self, viscous: bool = True) -> dict:
        """{SURFACE: {"deflection_deg": [k], "force_body_N": [k][3], "moment_body_Nm": [k][3]}}:
        increments over the fundamental case at each tabulated deflection."""
        f = self.viscous_force_N if viscous else self.inviscid_force_N
        m = self.viscous_moment_Nm if viscous else self.inviscid_moment_Nm
        out = {}
        for ctrl, defl in self.strips["controls"].items():
            degs = sorted([-np.degrees(d) for d in defl] + [np.degrees(d) for d in defl])
            ks = [self.case(f"{ctrl}@{d:+g}") for d in degs]
            out[ctrl] = {"deflection_deg": degs, "force_body_N": f[ks] - f[0],
                         "moment_body_Nm": m[ks] - m[0]}
        return out


def _flow_perturbations(cond: FlightCondition, st: CaseSettings, n_props: int,
                        prop_y: np.ndarray):
    """Velocity (K, 3), rates (K, 3) and per-propeller throttle (K, n_props) of the flow cases."""
    base = (cond.airspeed_mps, cond.alpha_rad, cond.beta_rad)
    rows = [base, (base[0] + st.d_airspeed_mps, *base[1:]),
            (base[0], base[1] + st.d_angle_rad, base[2]),
            (base[0], base[1], base[2] + st.d_angle_rad)] + [base] * (N_FLOW - 4)
    vel = P.flight_condition_velocity(*np.array(rows).T)
    rates = np.zeros((N_FLOW, 3))
    rates[4, 0] = rates[5, 1] = rates[6, 2] = st.d_rate_radps
    tau = np.full((N_FLOW, n_props), cond.throttle)
    h = st.d_throttle
    # symmetric throttle: a forward step, or a backward one at full throttle
    t_step = h if cond.throttle + h <= 1.0 else -h
    tau[7] += t_step
    # differential throttle (starboard - port = +h): split about the throttle, or, near a
    # throttle limit, moving only the engine that can move; the common-mode shift of the
    # mean throttle that this leaves is removed with the throttle derivative (``shift``)
    side = np.sign(prop_y)
    if cond.throttle + 0.5 * h > 1.0:
        tau[8] += np.where(side < 0, -h, 0.0)
        shift = -0.5 * h
    elif cond.throttle - 0.5 * h < 0.0:
        tau[8] += np.where(side > 0, h, 0.0)
        shift = 0.5 * h
    else:
        tau[8] += 0.5 * h * side
        shift = 0.0
    steps = (st.d_airspeed_mps, st.d_angle_rad, st.d_angle_rad, st.d_rate_radps,
             st.d_rate_radps, st.d_rate_radps, t_step, h)
    return vel, rates, np.clip(tau, 0.0, 1.0), steps, shift


def wing_distance(geometry: AeroGeometry, prop) -> float:
    """Eq. 1's s as the panel cases use it (``aero.geometry.wing_midchord_distance``), m: 0
    without a wing or where its mid-chord is not behind the disc (k_d = 1, no contraction)."""
    s = wing_midchord_distance(geometry, prop)
    return 0.0 if s is None else max(s, 0.0)


def reference_edges(geometry: AeroGeometry) -> tuple[SlipstreamEdge, ...]:
    """Fixed reference slipstream edges (panel counts per zone): the static contraction
    R / sqrt(k_d) of each propeller (momentum theory with Eq. 1's development factor)."""
    return tuple(SlipstreamEdge(p.position_m[1], p.position_m[2], p.radius_m / np.sqrt(
        development_factor(wing_distance(geometry, p), p.radius_m))) for p in geometry.propellers)


@dataclass(eq=False)
class SolveCache:
    """What the conditions one worker solves can share; results never depend on it.

    ``propellers``: power-matched solutions by canonical key (``aero.propeller_cache``),
    shared by all threads. ``meshes``: meshes with what their panel systems share
    (``aero.panel.MeshInfluence``: ring segments, the influence of the rings without a wake
    and its LU) by their exact inputs (grid, slipstream edges), the ``max_meshes`` most recent:
    the edges follow the fundamental rotor problem, which conditions with the same axial and
    in-plane inflow share (alpha -> -alpha, beta -> -beta, every alpha at beta = +-90 deg,
    every alpha and beta at V = 0), while their wake directions, hence systems, differ.
    ``systems``: meshes with their factorised panel systems by their exact inputs (grid,
    slipstream edges, wake direction), the most recent ones up to ``max_bytes`` of
    matrices (theirs and their meshes'): conditions with the same slipstream edges and
    freestream direction share one (every alpha and beta at V = 0). ``onset_points``: per
    mesh object, while it lives, the onset's shared points and slipstream frames
    (``_onset_points``). Meshes and systems are kept per thread: a multi-threaded OpenBLAS
    called from two threads on the same factors gave wrong solves in
    testing. One cache per geometry and settings.
    """

    propellers: PropellerCache = field(default_factory=PropellerCache)
    max_bytes: int = 192 * 2**20  # medium grid: ~2.3 MB a system, ~7 MB its mesh's share
    max_meshes: int = 8  # (beta = +-90 deg recurs 35 conditions apart)
    _local: threading.local = field(default_factory=threading.local, repr=False)
    _onsets: weakref.WeakKeyDictionary = field(default_factory=weakref.WeakKeyDictionary,
                                               repr=False)

    @property
    def systems(self) -> dict:
        """This thread's (mesh, PanelSystem) entries by key, oldest first."""
        if not hasattr(self._local, "systems"):
            self._local.systems = {}
        return self._local.systems

    @property
    def meshes(self) -> dict:
        """This thread's (mesh, MeshInfluence) entries by key, oldest first."""
        if not hasattr(self._local, "meshes"):
            self._local.meshes = {}
        return self._local.meshes

    def system(self, key, build):
        """The (mesh, PanelSystem) stored under ``key``, else ``build()``'s, stored."""
        return _stored(self.systems, key, build, lambda d: _system_bytes(d) > self.max_bytes)

    def onset_points(self, mesh: Mesh, build):
        """``build()`` (``_onset_points``) for ``mesh``, kept while the mesh lives (the same
        mesh object, whichever of its systems is solved)."""
        hit = self._onsets.get(mesh)
        if hit is None:
            hit = self._onsets[mesh] = build()
        return hit

    def mesh(self, key, build):
        """The (mesh, MeshInfluence) stored under ``key``, else ``build()``'s, stored."""
        return _stored(self.meshes, key, build, lambda d: len(d) > self.max_meshes)


def _system_bytes(entries: dict) -> int:
    """Memory of the (mesh, PanelSystem) entries: each system's arrays and, once, those of
    each mesh's ``MeshInfluence`` they hold."""
    shared = {id(e[1].shared): e[1].shared.nbytes for e in entries.values()}
    return sum(e[1].nbytes for e in entries.values()) + sum(shared.values())


def _stored(entries: dict, key, build, too_much):
    """``entries[key]``, else ``build()``'s, stored; then the oldest entries dropped while
    ``too_much(entries)`` (the new one too, if it alone is too much: it is still returned)."""
    hit = entries.get(key)
    if hit is not None:
        return hit
    made = entries[key] = build()
    while entries and too_much(entries):
        entries.pop(next(iter(entries)))
    return made


def mesh_with_influence(geometry: AeroGeometry, grid: str, edges) -> tuple:
    """(mesh, ``MeshInfluence``): the mesh for the slipstream edges and what its panel
    systems share."""
    mesh = build_mesh(geometry, Grid.parse(grid), edges, reference_edges(geometry))
    return mesh, MeshInfluence.of(mesh)


def _onset_points(geometry: AeroGeometry, mesh: Mesh, system: PanelSystem) -> tuple:
    """What the onset of every condition on ``mesh`` shares: the control points and bound
    midpoints (2P, 3) less the CG (the arms of the rates, (1, 2P, 3)), the indices of those
    the slipstream reaches (on the wing and the fins) and their ``slipstream_frame`` about
    each propeller's axis."""
    kinds = {s.name: s.kind for s in geometry.surfaces}
    blown = np.array([kinds.get(n) in (SurfaceKind.WING, SurfaceKind.FIN)
                      for n in mesh.surfaces])[mesh.strip_surface[mesh.strip]]
    pts = np.concatenate([mesh.control_point_m, system.bound_mid_m])  # (2P, 3)
    wet = np.flatnonzero(np.tile(blown, 2))
    frames = tuple(slipstream_frame(pts[wet][None], np.asarray(p.position_m),
                                    np.asarray(p.axis)) for p in geometry.propellers)
    return pts[None] - np.asarray(geometry.cg_m, dtype=float), wet, frames


def _panel_system(geometry: AeroGeometry, grid: str, edges, free_dir,
                  cache: SolveCache | None = None) -> tuple:
    """The mesh for the slipstream edges (``cache``'s when it has it) and its factorised
    system for the wake direction."""
    if cache is None:
        mesh = build_mesh(geometry, Grid.parse(grid), edges, reference_edges(geometry))
        return mesh, PanelSystem.build(mesh, free_dir)
    mesh, shared = cache.mesh((id(geometry), grid, edges),
                              lambda: mesh_with_influence(geometry, grid, edges))
    return mesh, PanelSystem.build(mesh, free_dir, shared)


def _normal_wash(mesh: Mesh, onset_cp: np.ndarray, deflect: np.ndarray) -> np.ndarray:
    """Right-hand sides -V_onset . n' (K, P) of the K cases: the flow cases' onsets
    ``onset_cp`` (F, P, 3) on the mesh normals, then the control cases (rows F..K-1 of
    ``deflect``, the fundamental onset) on their rotated normals (``aero.panel.deflected_normals``),
    evaluated only where a case deflects a panel."""
    n_flow = onset_cp.shape[0]
    rhs = -np.einsum("kpc,pc->kp", onset_cp, mesh.normal)
    delta = deflect[n_flow:] @ mesh.control_weight.T
    out = np.concatenate([rhs, np.repeat(rhs[:1], delta.shape[0], axis=0)])
    k, p = np.nonzero(delta)
    n = rotated_normals(mesh.normal[p], mesh.hinge_axis[p], delta[k, p])
    out[n_flow + k, p] = -np.sum(onset_cp[0, p] * n, axis=1)
    return out


@nb.njit(**JIT)
def _panel_sum_kernel(force):
    k, p, c = force.shape
    out = np.empty((k, c))
    for i in range(k):
        for j in range(c):  # each sum adds its panels in order
            acc = force[i, 0, j] if p else 0.0
            for q in range(1, p):
                acc += force[i, q, j]
            out[i, j] = acc
    return out


def _panel_sum(force: np.ndarray) -> np.ndarray:
    """sum_p force_kp: (K, P, 3) -> (K, 3), panel after panel as ``force.sum(1)`` adds them
    (the same bits: the reduction over a middle axis adds the rows in order), compiled
    (strict IEEE order, no fastmath): no (P, 3K) transposed copy."""
    return _panel_sum_kernel(np.ascontiguousarray(force, dtype=float))


def _moment_sum(arm: np.ndarray, force: np.ndarray) -> np.ndarray:
    """sum_p arm_p x force_kp: (P, 3) arms and (K, P, 3) forces -> (K, 3)."""
    fx, fy, fz = force[..., 0], force[..., 1], force[..., 2]
    ax, ay, az = arm.T
    return np.stack([fz @ ay - fy @ az, fx @ az - fz @ ax, fy @ ax - fx @ ay], axis=-1)


def _blown_onset(vel, rates, arms, wet, frames, props, slips) -> np.ndarray:
    """Onset (F, 2P, 3) at the control points and bound midpoints of the F flow cases: the
    free stream and the rates, plus each slipstream (Eq. 4) where it reaches (``wet``)."""
    onset = -(vel[:, None, :] + cross(rates[:, None, :], arms))
    if props:
        blown = onset[:, wet]  # the slipstream reaches these points only
        for p, sl, frame in zip(props, slips, frames, strict=True):
            blown += slipstream_velocity(  # Eq. 4, each flow case with its own profile
                None, None, None, sl.r_prime_m[:, None, :], sl.v_ia_prime[:, None, :],
                sl.v_it_prime[:, None, :], p.rotation.sign, frame=frame)
        onset[:, wet] = blown
    return onset


def _control_points(arms, wet, frames, n_p: int) -> tuple:
    """``_onset_points``' (arms, wet, frames) restricted to the P control points (the first P
    of the 2P points): ``_blown_onset`` there gives the same values as its first P rows."""
    m = int(np.searchsorted(wet, n_p))  # wet is sorted: the control points' come first
    return (arms[:, :n_p], wet[:m],
            tuple((t, s[:, :m], r_vec[:, :m], r[:, :m], swirl[:, :m])
                  for t, s, r_vec, r, swirl in frames))


def wing_induced_inflow(system: PanelSystem, gamma, geometry: AeroGeometry) -> np.ndarray:
    """Velocity (K, n_props, 3), m/s, that the lifting surfaces' vortex system (ring strengths
    ``gamma`` (K, P) on ``system``) induces at each propeller disc centre: the upwash ahead of
    a lifting wing that turns a tractor propeller's inflow (``aero.panel.induced_velocity``;
    uniform over the disc, its centre value)."""
    centres = np.array([p.position_m for p in geometry.propellers], dtype=float)
    return induced_velocity(system, gamma, centres)


def flow_case_selection(names, diff_shift: float) -> tuple[str, ...]:
    """The ``FLOW_CASES`` names to solve for the derivatives ``names`` (None: all), in
    ``FLOW_CASES`` order: "throttle_diff" brings "throttle" along where its split leaves a
    mean-throttle shift (``diff_shift`` != 0, near a throttle limit), which the throttle
    derivative removes (``ConditionResult.derivatives``)."""
    if names is None:
        return _FLOW_NAMES
    wanted = set(names)
    unknown = wanted - set(_FLOW_NAMES)
    if unknown:
        raise ValueError(f"flow_cases: unknown {sorted(unknown)}; expected some of "
                         f"{', '.join(_FLOW_NAMES)}")
    if "throttle_diff" in wanted and diff_shift:
        wanted.add("throttle")
    return tuple(name for name in _FLOW_NAMES if name in wanted)


@solver_threads
def solve_condition(geometry: AeroGeometry, cond: FlightCondition,
                    settings: CaseSettings = CaseSettings(),
                    models: tuple | None = None,
                    cache: SolveCache | None = None,
                    flow_cases: tuple[str, ...] | None = None) -> ConditionResult:
    """Every load case of one flight condition (see the module docstring).

    The propellers are solved in their canonical azimuth frames (``aero.propeller_cache``),
    a mirror-image pair as one rotor: flow cases with the same rotor problem share one
    solution, and so do conditions given the same ``cache`` (``SolveCache``, which also
    keeps the last factorised panel systems); results do not depend on it.
    ``flow_cases``: the ``FLOW_CASES`` whose derivatives are wanted (default all; the
    database needs only the rate cases, ``aero.envelope.RATE_CASES``): the others are not
    solved (``flow_case_selection``). The cases solved have the same values either way, to
    round-off (the panel sums and solves run over fewer cases).
    """
    t0 = time.perf_counter()
    props = geometry.propellers
    cg = np.asarray(geometry.cg_m, dtype=float)
    models = models or tuple(P.discretise(p, settings.n_radial, settings.n_azimuth,
                                        model=settings.model)
                             for p in props)
    prop_y = np.array([p.position_m[1] for p in props])
    vel, rates, tau, steps, diff_shift = _flow_perturbations(cond, settings, len(props), prop_y)
    solved = flow_case_selection(flow_cases, diff_shift)
    if solved != _FLOW_NAMES:
        rows = [0] + [1 + _FLOW_NAMES.index(name) for name in solved]
        vel, rates, tau = vel[rows], rates[rows], tau[rows]
        steps = tuple(steps[k - 1] for k in rows[1:])
    k_flow = 1 + len(solved)
    cache = cache if cache is not None else SolveCache()
    partners = mirror_partners(models)
    throttles = [tau[:, i] for i in range(len(models))]
    sols = solve_shared_all(models, [vel] * len(models), throttles, omega_body_radps=rates,
                            cg_m=cg, density_kgpm3=cond.density_kgpm3, cache=cache.propellers,
                            mirror_of=partners, seed_rows=True)
    slips = [P.slipstream_at(s, wing_distance(geometry, p), settings.slipstream_model)
             for s, p in zip(sols, props, strict=True)]
    edges = tuple(SlipstreamEdge(p.position_m[1], p.position_m[2], float(sl.edge_radius_m[0]))
                  for p, sl in zip(props, slips, strict=True))
    v_air = -vel[0]
    speed = np.linalg.norm(v_air)
    # the wake direction, rounded so that conditions with the same flow share a system
    # (e.g. beta = +-90 deg at every alpha); the rounded value is the input either way
    free_dir = np.round(v_air / speed, 12) + 0.0 if speed > 0.5 else np.zeros(3)
    key = (id(geometry), settings.grid, edges, tuple(free_dir.tolist()))
    mesh, system = cache.system(key, lambda: _panel_system(geometry, settings.grid, edges,
                                                           free_dir, cache))
    # onset at control points and bound midpoints for the k_flow flow cases
    arms, wet, frames = cache.onset_points(mesh, lambda: _onset_points(geometry, mesh, system))
    n_p = mesh.n_panels
    if props and settings.model == "default":
        # the wing's upwash at the discs (issue 15): propellers and slipstreams solved again
        # in the inflow that the first solution's vortex system induces there (one pass)
        gamma_1 = system.circulation(_blown_onset(vel, rates, *_control_points(
            arms, wet, frames, n_p), props, slips))
        induced = wing_induced_inflow(system, gamma_1, geometry)
        sols = solve_shared_all(models, [vel - induced[:, i] for i in range(len(models))],
                                throttles, omega_body_radps=rates, cg_m=cg,
                                density_kgpm3=cond.density_kgpm3, cache=cache.propellers,
                                mirror_of=partners, seed_rows=True)
        slips = [P.slipstream_at(s, wing_distance(geometry, p), settings.slipstream_model)
                 for s, p in zip(sols, props, strict=True)]
    onset = _blown_onset(vel, rates, arms, wet, frames, props, slips)
    onset_cp, onset_mid = onset[:, :n_p], onset[:, n_p:]
    # control cases: fundamental onset, deflected normals
    n_ctrl = len(mesh.control_names)
    controls = {}
    names = ["fundamental", *solved]
    deflect = [np.zeros(n_ctrl)] * k_flow
    limits = {cs.name: cs.max_deflection_rad for s in geometry.surfaces
              for cs in s.control_surfaces}
    for c, cname in enumerate(mesh.control_names):
        # the tabulated deflections up to the surface's travel, which is always included
        lim = limits[cname]
        defl = sorted({float(d) for d in settings.deflections_rad if d < lim - 1e-9} | {lim})
        controls[cname] = defl
        for d in defl:
            for sgn in (1.0, -1.0):
                v = np.zeros(n_ctrl)
                v[c] = sgn * d
                deflect.append(v)
                names.append(f"{cname}@{np.degrees(sgn * d):+g}")
    deflect = np.array(deflect)
    n_cases = len(names)
    # the control cases see the fundamental onset: loads and corrections project it once
    onset_case = np.r_[np.arange(k_flow), np.zeros(n_cases - k_flow, dtype=int)]
    onset_mid = np.ascontiguousarray(onset_mid)
    gamma = system.solve(_normal_wash(mesh, onset_cp, deflect))
    f_inv = system.bound_loads(gamma, onset_mid, cond.density_kgpm3, onset_case)
    visc = viscous_correction(mesh, f_inv, onset_mid, deflect, cond.density_kgpm3,
                              onset_case=onset_case)
    arm = system.bound_mid_m - cg
    prop_f = np.sum([s.force_body_N for s in sols], axis=0) if sols else np.zeros((k_flow, 3))
    prop_m = np.sum([s.moment_body_Nm for s in sols], axis=0) if sols else np.zeros((k_flow, 3))
    prop_f_all = np.concatenate([prop_f, np.repeat(prop_f[:1], n_cases - k_flow, 0)])
    prop_m_all = np.concatenate([prop_m, np.repeat(prop_m[:1], n_cases - k_flow, 0)])
    fi = _panel_sum(f_inv) + prop_f_all
    mi = _moment_sum(arm, f_inv) + prop_m_all
    fv = _panel_sum(visc.panel_force_N) + prop_f_all
    mv = _moment_sum(arm, visc.panel_force_N) + prop_m_all
    if geometry.body is not None:
        air = np.concatenate([-vel, np.repeat(-vel[:1], n_cases - k_flow, 0)])
        # frontal (axial) drag only: the cruciform plates already carry the cross-flow drag
        # through their own Eq. 6 strips
        drag = body_parasite_drag(geometry.body, air, cond.density_kgpm3, cd_crossflow=0.0)
        fv = fv + drag
        body_c = np.array([geometry.body.nose_x_m - 0.5 * geometry.body.length_m, 0.0, 0.0])
        mv = mv + cross(body_c - cg, drag)
    strips = {"flow_cases": solved, "steps": steps, "diff_shift": diff_shift,
              "controls": controls, "viscous": visc, "gamma": gamma,
              "onset_mid": onset_mid[onset_case], "inviscid_panel_force": f_inv,
              "slipstreams": slips, "propellers": sols}
    return ConditionResult(
        condition=cond, case_names=tuple(names), inviscid_force_N=fi, inviscid_moment_Nm=mi,
        viscous_force_N=fv, viscous_moment_Nm=mv, propeller_force_N=prop_f,
        propeller_moment_Nm=prop_m,
        propeller_rpm=np.stack([s.rpm for s in sols], 1) if sols else np.zeros((k_flow, 0)),
        propeller_power_W=np.stack([s.power_W for s in sols], 1) if sols else np.zeros((k_flow, 0)),
        mesh=mesh,
        n_panels=mesh.n_panels, seconds=time.perf_counter() - t0, strips=strips)
