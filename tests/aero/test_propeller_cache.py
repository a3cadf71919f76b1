"""Propeller solutions shared through the canonical azimuth frame (aero.propeller_cache).

References: the rotor's axisymmetry (DESIGN.md, "Propeller coefficients": the solution
depends on the axial inflow, the in-plane inflow magnitude, the rates and the rpm; the loads
rotate with the in-plane direction), checked exactly where it is exact -- a turn of the
inflow by a whole number of azimuth stations (10 deg for 36) only relabels the elements --
and against the body-fixed-azimuth solution (``aero.propeller.solve``) elsewhere, where the
two differ by the 36-station azimuth quadrature only.
"""

from __future__ import annotations

import numpy as np
import pytest

from aero import propeller as P
from aero.propeller_cache import PropellerCache, mirror_partners, solve_shared, solve_shared_all
from twing_sim.vehicle.model import load_vehicle


@pytest.fixture(scope="module")
def rotor():
    # model="paper": the whole-station-turn check below holds forces to 1e-6 N (7e-9
    # relative), tighter than the power match's 1e-7 relative tolerance; the paper form's
    # tables happen to converge that far, the default form's agree to 2e-5 N (1.4e-7)
    geom = load_vehicle("twing").aero
    return P.discretise(geom.propellers[0], model="paper"), np.asarray(geom.cg_m)


def _inflow(model, speed, axial_fraction, angle_deg):
    e1, e2, e3 = model.frame
    a = np.radians(angle_deg)
    side = np.cos(a)[:, None] * e2 + np.sin(a)[:, None] * e3
    return speed * (axial_fraction * e1 + np.sqrt(1 - axial_fraction**2) * side)


def test_whole_station_turns_match_the_body_fixed_solution(rotor):
    model, cg = rotor
    vel = _inflow(model, 20.0, 0.3, np.array([0.0, 10.0, 40.0, 130.0, 270.0]))
    rates = np.array([0.1, -0.2, 0.05])
    direct = P.solve(model, vel, throttle=0.6, omega_body_radps=rates, cg_m=cg)
    shared = solve_shared(model, vel, throttle=0.6, omega_body_radps=rates, cg_m=cg)
    # the rates do not turn with the inflow here, so only the zero-rate rows are pure
    # relabelings of the canonical problem; compare everything with the rate-free solve too
    still = P.solve(model, vel, throttle=0.6, cg_m=cg)
    still_s = solve_shared(model, vel, throttle=0.6, omega_body_radps=np.zeros(3), cg_m=cg)
    np.testing.assert_allclose(still_s.force_body_N, still.force_body_N, rtol=0, atol=1e-6)
    np.testing.assert_allclose(still_s.moment_body_Nm, still.moment_body_Nm, rtol=0, atol=1e-6)
    np.testing.assert_allclose(still_s.rpm, still.rpm, rtol=1e-9)
    # with rates: the same physics, within the azimuth quadrature (forces ~100 N)
    np.testing.assert_allclose(shared.force_body_N, direct.force_body_N, rtol=0, atol=0.05)
    np.testing.assert_allclose(shared.rpm, direct.rpm, rtol=1e-4)


def test_loads_turn_with_the_inplane_direction(rotor):
    model, cg = rotor
    angles = np.array([3.0, 47.0, 201.0])
    vel = _inflow(model, 30.0, 0.2, angles)
    sol = solve_shared(model, vel, throttle=0.5, omega_body_radps=np.zeros(3), cg_m=cg)
    e1 = model.frame[0]
    # thrust and rpm independent of the direction; the in-plane force turns with it
    np.testing.assert_array_equal(sol.rpm, sol.rpm[0])
    np.testing.assert_allclose(sol.force_body_N @ e1, sol.force_body_N[0] @ e1, rtol=1e-12)
    fin = sol.force_body_N - np.outer(sol.force_body_N @ e1, e1)
    c, s = fin @ model.frame[1], fin @ model.frame[2]
    np.testing.assert_allclose(np.degrees(np.diff(np.unwrap(np.arctan2(s, c)))),
                               np.diff(angles), atol=1e-9)
    # against the body-fixed azimuth grid at 30 m/s: quadrature differences only
    direct = P.solve(model, vel, throttle=0.5, cg_m=cg)
    np.testing.assert_allclose(sol.force_body_N, direct.force_body_N, rtol=0, atol=0.05)
    np.testing.assert_allclose(sol.power_W, direct.power_W, rtol=1e-4)


def test_cache_hits_give_the_same_bits_as_a_fresh_solve(rotor):
    model, cg = rotor
    vel = _inflow(model, 15.0, 0.5, np.array([20.0, 140.0, 20.0]))
    cache = PropellerCache()
    first = solve_shared(model, vel[:2], throttle=0.7, omega_body_radps=np.zeros(3), cg_m=cg,
                         cache=cache)
    assert (cache.hits, cache.misses) == (1, 1)  # the two directions share one solution
    again = solve_shared(model, vel, throttle=0.7, omega_body_radps=np.zeros(3), cg_m=cg,
                         cache=cache)
    assert (cache.hits, cache.misses) == (4, 1)
    fresh = solve_shared(model, vel, throttle=0.7, omega_body_radps=np.zeros(3), cg_m=cg)
    for field in ("force_body_N", "moment_body_Nm", "rpm", "power_W", "v_axial_disc_mps"):
        np.testing.assert_array_equal(getattr(again, field), getattr(fresh, field))
        np.testing.assert_array_equal(getattr(again, field)[:2], getattr(first, field))
    small = PropellerCache(max_entries=1)
    solve_shared(model, vel[:2], throttle=[0.2, 0.3], omega_body_radps=np.zeros(3), cg_m=cg,
                 cache=small)
    assert len(small.entries) == 1


def test_mirror_pair_shares_one_rotor():
    """The twing's counter-rotating pair is a mirror image (y -> -y: position, rotation
    sense); the port rotor's problem mirrored is the starboard rotor's, and on the
    36-station grid the mirror psi -> pi - psi is a relabeling, so away from the
    vortex-ring state (where the element iteration order can pick another root) the
    borrowed solution equals the port rotor's own."""
    geom = load_vehicle("twing").aero
    models = tuple(P.discretise(p) for p in geom.propellers)
    partners = mirror_partners(models)
    assert partners[0] is None and partners[1] is models[0]
    rng = np.random.default_rng(7)
    vel = np.column_stack([rng.uniform(2, 30, 6), rng.normal(0, 8, 6), rng.normal(0, 8, 6)])
    rates = rng.normal(0, 0.3, (6, 3))
    cache = PropellerCache()
    own = solve_shared(models[1], vel, throttle=0.6, omega_body_radps=rates, cg_m=geom.cg_m)
    port = solve_shared(models[0], vel * [1, -1, 1], throttle=0.6,
                        omega_body_radps=rates * [-1, 1, -1], cg_m=geom.cg_m, cache=cache)
    borrowed = solve_shared(models[1], vel, throttle=0.6, omega_body_radps=rates,
                            cg_m=geom.cg_m, cache=cache, mirror_of=models[0])
    assert cache.misses == 6 and cache.hits == 6  # the mirrored problems are the same keys
    assert np.all(own.vortex_ring_fraction == 0.0)
    np.testing.assert_allclose(borrowed.force_body_N, own.force_body_N, rtol=0, atol=1e-6)
    np.testing.assert_allclose(borrowed.moment_body_Nm, own.moment_body_Nm, rtol=0, atol=1e-6)
    np.testing.assert_allclose(borrowed.rpm, own.rpm, rtol=1e-10)
    # and the borrowed loads are the port rotor's mirrored
    np.testing.assert_array_equal(borrowed.force_body_N, port.force_body_N * [1, -1, 1])
    np.testing.assert_array_equal(borrowed.rpm, port.rpm)


def test_solving_the_pair_together_gives_each_propellers_own_solution():
    """``solve_shared_all`` (both propellers' new problems in one batch, as ``solve_condition``
    solves them) gives bit for bit what one ``solve_shared`` per propeller gives, and solves a
    problem the two share (a mirrored pair at zero sideslip and roll and yaw rate) once."""
    geom = load_vehicle("twing").aero
    models = tuple(P.discretise(p, 8, 12) for p in geom.propellers)
    partners = mirror_partners(models)
    rng = np.random.default_rng(11)
    vel = np.column_stack([rng.uniform(2, 30, 4), rng.normal(0, 8, 4), rng.normal(0, 8, 4)])
    vel[0, 1] = 0.0  # the first row symmetric: no sideslip ...
    rates = rng.normal(0, 0.3, (4, 3))
    rates[0, [0, 2]] = 0.0  # ... nor roll or yaw rate
    vels = [vel, vel + [0.0, 0.3, -0.2]]
    vels[1][0] = vel[0]
    taus = [np.full(4, 0.6), np.array([0.6, 0.5, 0.7, 0.4])]
    alone = [solve_shared(m, v, throttle=t, omega_body_radps=rates, cg_m=geom.cg_m,
                          mirror_of=p)
             for m, v, t, p in zip(models, vels, taus, partners, strict=True)]
    cache = PropellerCache()
    both = solve_shared_all(models, vels, taus, omega_body_radps=rates, cg_m=geom.cg_m,
                            cache=cache, mirror_of=partners)
    for a, b in zip(alone, both, strict=True):
        assert b.model is a.model
        for name in ("force_body_N", "moment_body_Nm", "rpm", "power_W", "thrust_N",
                     "v_axial_disc_mps", "n_solves"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    assert cache.misses == 7 and cache.hits == 1  # the symmetric row's problem solved once


def _flow_cases(geom):
    """A condition's rows as ``solve_condition`` passes them: the fundamental, then roll,
    pitch and yaw rate steps of 0.1 rad/s and a throttle step of 0.02."""
    vel = np.tile([14.0, 2.0, -5.0], (5, 1))
    rates = np.zeros((5, 3))
    rates[1, 0] = rates[2, 1] = rates[3, 2] = 0.1
    taus = [np.array([0.6, 0.6, 0.6, 0.6, 0.62]), np.full(5, 0.6)]
    return vel, rates, taus


def test_seeded_rows_name_their_seed_and_a_lost_seed_is_solved_again():
    """``seed_rows``: rows 1.. start their power match from row 0's solution. A seeded
    problem's key names its seed's, so the results are a function of the inputs alone: the
    same bits from a fresh cache, from one that holds the seeds' entries but has kept none of
    their match ends (``max_states=0``: the seed is solved again), and from one that holds
    them all (a second pass, in the wing's upwash, as ``solve_condition`` makes it, seeds its
    own rows); and each row is the unseeded solution to the match's tolerance."""
    geom = load_vehicle("twing").aero
    models = tuple(P.discretise(p, 10, 12) for p in geom.propellers)
    partners = mirror_partners(models)
    vel, rates, taus = _flow_cases(geom)
    upwash = [np.array([0.0, 0.0, -0.4]), np.array([0.0, 0.0, -0.3])]

    def two_passes(cache):
        first = solve_shared_all(models, [vel] * 2, taus, omega_body_radps=rates,
                                 cg_m=geom.cg_m, cache=cache, mirror_of=partners,
                                 seed_rows=True)
        second = solve_shared_all(models, [vel - u for u in upwash], taus,
                                  omega_body_radps=rates, cg_m=geom.cg_m, cache=cache,
                                  mirror_of=partners, seed_rows=True)
        return first + second

    kept = PropellerCache()
    ref = two_passes(kept)
    assert len(kept.states) > 0
    seeded_keys = [k for k in kept.entries if isinstance(k[0], tuple)]
    assert seeded_keys and all(k[1] in kept.entries for k in seeded_keys)
    forgetful = PropellerCache(max_states=0)
    solve_shared_all(models, [vel[:1]] * 2, [t[:1] for t in taus],
                     omega_body_radps=rates[:1], cg_m=geom.cg_m, cache=forgetful,
                     mirror_of=partners)  # the seeds' entries, without their match ends
    assert not forgetful.states
    for cache in (None, forgetful, kept):
        again = two_passes(cache)
        for a, b in zip(ref, again, strict=True):
            for name in ("force_body_N", "moment_body_Nm", "rpm", "power_W"):
                np.testing.assert_array_equal(b.__dict__[name], a.__dict__[name], err_msg=name)
    plain = [solve_shared(m, v, throttle=t, omega_body_radps=rates, cg_m=geom.cg_m,
                          mirror_of=p)
             for m, v, t, p in zip(models * 2, [vel] * 2 + [vel - u for u in upwash],
                                   taus * 2, partners * 2, strict=True)]
    for a, b in zip(ref, plain, strict=True):
        np.testing.assert_allclose(a.rpm, b.rpm, rtol=1e-6)
        np.testing.assert_allclose(a.thrust_N, b.thrust_N, rtol=1e-6)
