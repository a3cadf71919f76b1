"""Power-matched propeller solutions shared between flight conditions (docs/conventions.md:
a rotor's solution depends on the axial inflow, the in-plane inflow magnitude,
the rates and the rpm; the loads rotate with the in-plane direction).

The rotor sees the flow at its disc centre, v_c = V + omega x (P - CG), and the body rates
omega; every blade element's flow is v_c + omega x r_element. Rotating v_c and omega together
about the thrust axis e1 only relabels the azimuth, so each condition is solved in its
*canonical azimuth frame*: turned about e1 by -phi, phi the angle of v_c's in-plane part from
e2 toward e3, so that part lies along +e2 (phi = 0 in axial flow). The canonical problem is
the tuple (v_c . e1, |v_c in-plane|, omega in the turned frame, throttle, density), rounded
to ``KEY_DECIMALS`` decimals in SI units; the rounded values *are* the solver's inputs, so a
solution is a function of its key alone and the same key always gives the same bits, whether
solved now or found in a ``PropellerCache`` (results never depend on what was solved before).
A condition's flow cases may start their power match from its fundamental's solution
(``solve_shared_all(seed_rows=True)``): such a problem's key is (its problem, the seed's key),
so it too names everything its solution depends on.
The force and the moment about the hub are turned back by +phi; the moment about the CG is
the hub moment plus (P - CG) x F. Scalars (rpm, thrust, torque, power, the azimuth-averaged
disc velocities) are invariant.

Against a solution in the body-fixed azimuth frame (``aero.propeller.solve``) the shared one
differs by the azimuthal quadrature error of turning the inflow by a fraction of the element
spacing (36 stations: relative differences ~1e-9-1e-6 in the loads; ``tests/aero/test_propeller.py``
checks the bound) and by the key rounding (1e-9 m/s, 1e-9 rad/s).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, fields, replace

import numpy as np

from aero.geometry import Propeller, Rotation
from aero.propeller import RHO0_KGPM3, MatchState, PropellerModel, PropellerSolution, solve
from aero.vec import cross

#: Decimals of the canonical inputs (m/s, rad/s, throttle, kg/m^3) that make a cache key.
KEY_DECIMALS = 9
_MIRROR = np.array([1.0, -1.0, 1.0])  # y -> -y on a (polar) vector; axial ones: -_MIRROR
_SCALARS = ("rpm", "thrust_N", "torque_Nm", "power_W", "v_axial_disc_mps",
            "v_tangential_disc_mps", "vortex_ring_fraction", "converged", "n_solves")


@dataclass(eq=False)
class PropellerCache:
    """Canonical solutions by key, per propeller model (a mutable memo, safe to share between
    threads; ``max_entries`` bounds it, oldest dropped first). ``hits`` / ``misses`` count
    the look-ups. ``states`` keeps the match ends of the last ``max_states`` unseeded
    solutions (their batch's ``aero.propeller.MatchState`` and row), the seeds of their
    conditions' flow cases (a seed not kept is solved again: the same bits)."""

    max_entries: int = 100_000
    max_states: int = 256
    entries: dict = field(default_factory=dict, repr=False)
    states: dict = field(default_factory=dict, repr=False)
    hits: int = 0
    misses: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def lookup_states(self, keys: list) -> dict:
        """The kept match ends among ``keys``."""
        with self._lock:
            return {k: self.states[k] for k in keys if k in self.states}

    def store_states(self, items: dict) -> None:
        if self.max_states <= 0:
            return
        with self._lock:
            for k, v in items.items():
                self.states.pop(k, None)
                if len(self.states) >= self.max_states:
                    self.states.pop(next(iter(self.states)))
                self.states[k] = v

    def lookup(self, keys: list) -> dict:
        """The cached entries among ``keys``."""
        with self._lock:
            return {k: self.entries[k] for k in keys if k in self.entries}

    def store(self, items: dict, hits: int) -> None:
        with self._lock:
            self.hits += hits
            self.misses += len(items)
            for k, v in items.items():
                if len(self.entries) >= self.max_entries:
                    self.entries.pop(next(iter(self.entries)))
                self.entries[k] = v


def is_mirror_image(a: Propeller, b: Propeller) -> bool:
    """b is a's mirror image: position and axis mirrored, opposite rotation, same blade,
    engine and section."""
    pa, pb = np.asarray(a.position_m), np.asarray(b.position_m)
    if not (np.array_equal(pa * _MIRROR, pb)
            and np.array_equal(np.asarray(a.axis) * _MIRROR, np.asarray(b.axis))):
        return False
    if {a.rotation, b.rotation} != {Rotation.RIGHT, Rotation.LEFT}:
        return False
    if (a.diameter_m, a.blades, a.hub_radius_m, a.section) != (
            b.diameter_m, b.blades, b.hub_radius_m, b.section):
        return False
    blade = all(np.array_equal(getattr(a.blade, k), getattr(b.blade, k))
                for k in ("r_R", "c_R", "beta_rad"))
    ea, eb = a.engine, b.engine
    if (ea is None) != (eb is None):
        return False
    engine = ea is None or (ea.max_power_W == eb.max_power_W and all(
        np.array_equal(getattr(ea, k), getattr(eb, k))
        for k in ("rpm", "power_full_W", "power_idle_W")))
    return blade and engine


def mirror_partners(models) -> tuple:
    """For each model, the model whose problems it can borrow by the vehicle's mirror y -> -y
    (``is_mirror_image``, with the thrust axis in the x-z plane so both share one azimuth
    frame), or None. The first of each pair solves for both."""
    out = []
    for i, m in enumerate(models):
        j = next((j for j, o in enumerate(models[:i])
                  if is_mirror_image(o.propeller, m.propeller) and m.propeller.axis[1] == 0.0
                  and o.n_radial == m.n_radial and o.n_azimuth == m.n_azimuth
                  and np.array_equal(o.frame, m.frame) and out[j] is None), None)
        out.append(None if j is None else models[j])
    return tuple(out)


def _rotate(x: np.ndarray, e1: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """Rodrigues rotation of the rows of x (N, 3) about the unit e1 by angles (cos, sin)."""
    along = (x @ e1)[:, None] * e1
    return (x - along) * cos[:, None] + cross(e1, x) * sin[:, None] + along


@dataclass(frozen=True, eq=False)
class _Canonical:
    """One propeller's N conditions as canonical problems (``solve_shared``): the model
    whose problems they are (``own``, or its mirror partner), each row's key, the rotation
    (cos, sin) back to the body frame, the disc-centre inflow (axial, in-plane), densities."""

    own: PropellerModel
    own_rel: np.ndarray
    mirrored: bool
    frame_e1: np.ndarray
    keys: list
    cos: np.ndarray
    sin: np.ndarray
    axial: np.ndarray
    inplane: np.ndarray
    rho: np.ndarray


def _canonical(model: PropellerModel, velocity_body_mps, throttle, omega_body_radps, cg_m,
               density_kgpm3, mirror_of: PropellerModel | None) -> _Canonical:
    """The canonical problems (module docstring) of ``model`` at N conditions."""
    vel = np.atleast_2d(np.asarray(velocity_body_mps, dtype=float))
    n = vel.shape[0]
    omg = np.broadcast_to(np.asarray(omega_body_radps, dtype=float), (n, 3))
    tau = np.broadcast_to(np.asarray(throttle, dtype=float), (n,))
    rho = np.broadcast_to(np.asarray(density_kgpm3, dtype=float), (n,))
    rel = np.asarray(model.propeller.position_m, float) - np.asarray(cg_m, float)
    v_c = vel + cross(omg, rel)
    own, own_rel = model, rel
    if mirror_of is not None:  # the partner's problem: v_c, omega mirrored (omega axial)
        model, v_c, omg = mirror_of, v_c * _MIRROR, -omg * _MIRROR
    e1, e2, e3 = model.frame
    axial = v_c @ e1
    c2, c3 = v_c @ e2, v_c @ e3
    inplane = np.hypot(c2, c3)
    phi = np.where(inplane > 0.0, np.arctan2(c3, c2), 0.0)
    cos, sin = np.cos(phi), np.sin(phi)
    omg_c = _rotate(omg, e1, cos, -sin)  # turned by -phi
    key_arr = np.round(np.column_stack([axial, inplane, omg_c @ e1, omg_c @ e2, omg_c @ e3,
                                        tau, rho]), KEY_DECIMALS) + 0.0
    keys = [(model, *row) for row in key_arr.tolist()]  # models hash by identity
    return _Canonical(own, own_rel, mirror_of is not None, e1, keys, cos, sin, axial, inplane,
                      rho)


def _plain(key: tuple) -> tuple:
    """A key's canonical problem (model, inputs...): the key itself, or a seeded key's first
    part (``_seeded_keys``)."""
    return key[0] if _is_seeded(key) else key


def _is_seeded(key: tuple) -> bool:
    return isinstance(key[0], tuple)


def _seeded_keys(keys: list) -> list:
    """The keys of N rows whose rows 1.. start from row 0's solution: (problem, row 0's key),
    so that a key still names everything its solution depends on. A row with row 0's problem
    keeps row 0's key."""
    return [keys[0]] + [keys[0] if k == keys[0] else (k, keys[0]) for k in keys[1:]]


def _solve_keys(todo: list, cg_m, seed: MatchState | None = None) -> tuple[dict, dict]:
    """Entries (force, hub moment, ``_SCALARS``) and match ends ((the batch's
    ``MatchState``, row) each) of the problems ``todo`` (keys of one model; ``seed`` their
    seeds' match ends, in order): one batch solve."""
    model = _plain(todo[0])[0]
    e1, e2 = model.frame[0], model.frame[1]
    rel = np.asarray(model.propeller.position_m, float) - np.asarray(cg_m, float)
    rows = np.array([_plain(k)[1:] for k in todo])
    w = rows[:, 2:5] @ model.frame  # canonical omega and disc-centre velocity, body axes
    vc = rows[:, :1] * e1 + rows[:, 1:2] * e2
    sol = solve(model, vc - cross(w, rel), throttle=rows[:, 5], omega_body_radps=w, cg_m=cg_m,
                density_kgpm3=rows[:, 6], seed=seed)
    hub = sol.moment_body_Nm - cross(rel, sol.force_body_N)
    entries = {k: (sol.force_body_N[j], hub[j], *(getattr(sol, s)[j] for s in _SCALARS))
               for j, k in enumerate(todo)}
    state = sol.match_state
    assert state is not None  # a power match's
    return entries, {k: (state, j) for j, k in enumerate(todo)}


def _solve_new(todo: list, cg_m, cache: PropellerCache) -> tuple[dict, dict]:
    """Entries and match ends of the problems ``todo``: those without a seed first, then the
    seeded ones, one batch per model each; a seed whose match end is no longer kept is
    solved again (its key gives the same bits)."""
    entries: dict = {}
    states: dict = {}
    for seeded in (False, True):
        by_model: dict = {}
        for k in todo:
            if _is_seeded(k) == seeded:
                by_model.setdefault(_plain(k)[0], []).append(k)
        for keys in by_model.values():
            seed = None
            if seeded:
                seeds = list(dict.fromkeys(k[1] for k in keys))
                have = cache.lookup_states([s for s in seeds if s not in states])
                have.update({s: states[s] for s in seeds if s in states})
                lost = [s for s in seeds if s not in have]
                if lost:
                    have.update(_solve_keys(lost, cg_m)[1])
                seed = _stack([have[k[1]] for k in keys])
            got, ends = _solve_keys(keys, cg_m, seed)
            entries.update(got)
            states.update(ends)
    return entries, states


def _stack(rows: list[tuple[MatchState, int]]) -> MatchState:
    """One ``MatchState`` of the rows ``rows`` ((batch state, row index) each)."""
    return MatchState(*(np.stack([getattr(s, f.name)[j] for s, j in rows])
                        for f in fields(MatchState)))


def _assemble(c: _Canonical, found: dict) -> PropellerSolution:
    """``c``'s solution from the entries ``found`` of its keys: loads turned back to the body
    frame (mirrored back for a borrowed problem), the moment about the CG."""
    got = [found[k] for k in c.keys]
    force = _rotate(np.array([g[0] for g in got]), c.frame_e1, c.cos, c.sin)
    hub = _rotate(np.array([g[1] for g in got]), c.frame_e1, c.cos, c.sin)
    if c.mirrored:
        force, hub = force * _MIRROR, -hub * _MIRROR
    scalars = {s: np.array([g[2 + j] for g in got]) for j, s in enumerate(_SCALARS)}
    return PropellerSolution(model=c.own, force_body_N=force,
                             moment_body_Nm=hub + cross(c.own_rel, force),
                             axial_inflow_mps=c.axial, inplane_inflow_mps=c.inplane,
                             density_kgpm3=np.array(c.rho), **scalars)


def solve_shared(model: PropellerModel, velocity_body_mps, *, throttle, omega_body_radps,
                 cg_m, density_kgpm3=RHO0_KGPM3,
                 cache: PropellerCache | None = None,
                 mirror_of: PropellerModel | None = None) -> PropellerSolution:
    """Power-matched solutions at N conditions through the canonical azimuth frame (module
    docstring); arguments as ``aero.propeller.solve``, arrays (N, 3) and (N,). With
    ``mirror_of`` (``mirror_partners``) each problem is solved as the mirror image of that
    model's (inflow and rates mirrored, loads mirrored back), so the pair shares entries."""
    return solve_shared_all((model,), (velocity_body_mps,), (throttle,),
                            omega_body_radps=omega_body_radps, cg_m=cg_m,
                            density_kgpm3=density_kgpm3, cache=cache,
                            mirror_of=(mirror_of,))[0]


def solve_shared_all(models, velocities_body_mps, throttles, *, omega_body_radps, cg_m,
                     density_kgpm3=RHO0_KGPM3, cache: PropellerCache | None = None,
                     mirror_of=None, seed_rows: bool = False) -> list[PropellerSolution]:
    """``solve_shared`` of several propellers at the same N conditions (the rates, CG and
    densities shared; a velocity (N, 3) and throttle (N,) each), their new canonical problems
    solved in one batch per solving model (a mirror-image pair: one), each problem once.
    The same values as one ``solve_shared`` per propeller.

    Parameters: ``models`` the propellers' models; ``velocities_body_mps``, ``throttles``
    one per model; ``mirror_of`` one partner (or None) per model (``mirror_partners``),
    default none. ``seed_rows``: rows 1.. are small steps from row 0 (a condition's flow
    cases), whose power matches start from row 0's solution (``aero.propeller.solve``'s
    ``seed``): a seeded problem's key names its seed's, so a solution is still a function of
    its key; a seeded match ends elsewhere inside the match tolerance than an unseeded one
    would, and where an element's residual has several roots it starts from (and mostly
    keeps) the root of row 0's."""
    cache = cache if cache is not None else PropellerCache()
    partners = mirror_of if mirror_of is not None else (None,) * len(models)
    canon = [_canonical(m, v, t, omega_body_radps, cg_m, density_kgpm3, p)
             for m, v, t, p in zip(models, velocities_body_mps, throttles, partners,
                                   strict=True)]
    if seed_rows:
        canon = [replace(c, keys=_seeded_keys(c.keys)) for c in canon]
    wanted = list(dict.fromkeys(k for c in canon for k in c.keys))
    found = cache.lookup(wanted)
    todo = [k for k in wanted if k not in found]
    new, states = _solve_new(todo, cg_m, cache) if todo else ({}, {})
    found.update(new)
    cache.store(new, sum(len(c.keys) for c in canon) - len(todo))
    cache.store_states({k: v for k, v in states.items() if not _is_seeded(k)})  # the seeds
    return [_assemble(c, found) for c in canon]
