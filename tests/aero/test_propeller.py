"""Full-azimuth blade-element propeller (paper Sec. II) against data, analysis and symmetry.

Reference numbers and where they come from:
* APC 17x12E: UIUC Propeller Data Site wind-tunnel data (Brandt & Selig, AIAA 2011-1255),
  tests/data/UIUC_apce_17x12_perf.csv (copy of shared/data/propellers, source header kept).
* Demonstrator hover point: the paper, Sec. II / Figs. 8-9 (1935 ft lbf/s = 2.62 kW per
  propeller at 5325 rpm, throttle 0.57, vertical hover in a 20 ft/s crosswind) and Table 2
  (29.48 kg: each propeller carries half the weight, 144.6 N). The blade was designed to this
  point (tools/design_twing_blade.py): calibration, checked here so it stays true.
* Non-axial inflow signs: the paper, Sec. II on Figs. 5-6 (120 ft/s, 12 deg sideslip: the
  starboard propeller's thrust is biased to the top of the disc, giving negative F_y and a
  negative (pitch-down) M_y in isolation).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numba.core import config as numba_config
from scipy.optimize import brentq

from aero import propeller as P
from aero import vortex_ring
from aero.geometry import Rotation
from twing_sim.vehicle.model import load_propeller

DATA = Path(__file__).resolve().parents[1] / "data"  # tests/data
G0 = 9.80665
HALF_WEIGHT_N = 29.48 * G0 / 2.0  # Table 2: 29.48 kg, two propellers
FT = 0.3048


def _uiuc_perf():
    raw = np.loadtxt(DATA / "UIUC_apce_17x12_perf.csv", delimiter=",", comments="#",
                     skiprows=12)
    return {k: raw[:, i] for i, k in enumerate(["B", "rpm", "J", "CT", "CP", "eta"])}


@pytest.fixture(scope="module")
def apc():
    """The paper form (model="paper"): the naca4406 section choice for APC E blades was
    calibrated on this propeller with it. The default form's 17x12 (and 11 other UIUC
    propellers) is checked by twing_sim.validate.propellers (tests/twing_sim/validate)."""
    prop = load_propeller("apce_17x12")
    data = _uiuc_perf()
    model = P.discretise(prop, model="paper")
    n = data["rpm"] / 60.0
    v = data["J"] * n * prop.diameter_m
    sol = P.solve(model, np.c_[v, 0 * v, 0 * v], rpm=data["rpm"])
    return data, sol


@pytest.fixture(scope="module")
def isolated(twing):
    """The demonstrator's starboard propeller alone, disc centre at the moment reference."""
    prop = dataclasses.replace(twing.aero.propellers[1], position_m=(0.0, 0.0, 0.0))
    return P.discretise(prop)


# --- APC 17x12E against the UIUC measurements -------------------------------------------

def test_apc_ct_cp_over_advance_ratio(apc):
    data, sol = apc
    sel = (data["J"] >= 0.2) & (data["J"] <= 0.6)
    assert sel.sum() > 50
    err_ct = sol.CT[sel] / data["CT"][sel] - 1.0
    err_cp = sol.CP[sel] / data["CP"][sel] - 1.0
    assert np.max(np.abs(err_ct)) < 0.10, err_ct
    assert np.max(np.abs(err_cp)) < 0.10, err_cp
    assert sol.converged.all()


def test_apc_static_thrust_and_figure_of_merit(apc):
    data, sol = apc
    st = data["J"] == 0.0
    assert st.sum() == 16
    assert np.max(np.abs(sol.CT[st] / data["CT"][st] - 1.0)) < 0.10
    fm_data = data["CT"][st] ** 1.5 / (np.sqrt(np.pi / 2) * data["CP"][st])
    assert fm_data.mean() == pytest.approx(0.41, abs=0.015)  # UIUC static tests
    assert sol.figure_of_merit[st].mean() == pytest.approx(fm_data.mean(), rel=0.10)


# --- axisymmetric inflow -------------------------------------------------------------------

@pytest.mark.parametrize("name", ["twing", "apce_17x12"])
def test_axial_inflow_reproduces_the_non_azimuthal_solution(name, twing):
    prop = twing.aero.propellers[1] if name == "twing" else load_propeller(name)
    prop = dataclasses.replace(prop, position_m=(0.0, 0.0, 0.0))
    model = P.discretise(prop, 20, 36)
    rpm = 5325.0 if name == "twing" else 3000.0
    v_axial = np.array([0.0, 3.0, 8.0, 15.0]) * (rpm / 5325.0)
    full = P.solve(model, np.c_[v_axial, 0 * v_axial, 0 * v_axial], rpm=rpm)
    ref = P.solve_axial(model, v_axial, rpm)  # independent vectorised bisection solver
    # both converge far below these (2026-12-21: 1e-13 and 2e-13 relative, 1.2e-11 m/s): the
    # element solve's last secant step is below 1e-8 rad and its loads are taken at its end
    np.testing.assert_allclose(full.thrust_N, ref.thrust_N, rtol=1e-11)
    np.testing.assert_allclose(full.torque_Nm, ref.torque_Nm, rtol=1e-11)
    np.testing.assert_allclose(full.v_axial_disc_mps, ref.loss_factor * ref.v_axial_mps,
                               rtol=1e-9, atol=1e-10)
    # axisymmetric: no side force or hub moment
    np.testing.assert_allclose(full.force_body_N[:, 1:], 0.0, atol=1e-9 * full.thrust_N.max())


@pytest.mark.parametrize("name", ["twing", "apce_17x12"])
def test_hover_figure_of_merit_below_one(name, twing):
    """Ideal induced power T^1.5/sqrt(2 rho A) never exceeds the computed shaft power."""
    prop = twing.aero.propellers[0] if name == "twing" else load_propeller(name)
    model = P.discretise(prop)
    rpm = np.linspace(1500.0, 8000.0, 12)
    sol = P.solve(model, np.zeros((12, 3)), rpm=rpm)
    ideal = sol.thrust_N**1.5 / np.sqrt(2 * P.RHO0_KGPM3 * prop.disc_area_m2)
    assert np.all(ideal < sol.power_W)
    assert np.all((sol.figure_of_merit > 0.3) & (sol.figure_of_merit < 1.0))


# --- the paper's hover point (calibration) ---------------------------------------------------

CROSSWIND = P.flight_condition_velocity(20 * FT, np.pi / 2, 0.0)  # --airspeed 6.096 --alpha 90


def _throttle_for(model, velocity, thrust_N, cg):
    return brentq(lambda tau: P.solve(model, velocity, throttle=tau, cg_m=cg).thrust_N[0]
                  - thrust_N, 0.3, 0.9, xtol=1e-6)


def test_hover_point_in_crosswind(twing):
    cg = twing.aero.cg_m
    for prop in twing.aero.propellers:
        model = P.discretise(prop)
        sol = P.solve(model, CROSSWIND, rpm=5325.0, cg_m=cg)
        assert sol.thrust_N[0] == pytest.approx(HALF_WEIGHT_N, rel=0.03)
        assert sol.power_W[0] == pytest.approx(1935 * 1.3558179, rel=0.15)  # 2.62 kW
        assert sol.figure_of_merit[0] == pytest.approx(0.75, abs=0.05)
        assert _throttle_for(model, CROSSWIND, HALF_WEIGHT_N, cg) == pytest.approx(0.57, abs=0.05)


def test_still_air_hover_needs_slightly_more_power(twing):
    """The crossflow's translational lift saves induced power (paper: ~3-4 %)."""
    cg = twing.aero.cg_m
    model = P.discretise(twing.aero.propellers[1])
    tau_x = _throttle_for(model, CROSSWIND, HALF_WEIGHT_N, cg)
    tau_0 = _throttle_for(model, np.zeros(3), HALF_WEIGHT_N, cg)
    p_x = P.solve(model, CROSSWIND, throttle=tau_x, cg_m=cg).power_W[0]
    p_0 = P.solve(model, np.zeros(3), throttle=tau_0, cg_m=cg).power_W[0]
    assert tau_0 > tau_x
    saving = 1.0 - p_x / p_0
    assert 0.01 < saving < 0.06, saving


# --- non-axial inflow (Figs. 5-6) -------------------------------------------------------------

def _sideslip(model, beta_deg, **kw):
    vel = P.flight_condition_velocity(120 * FT, 0.0, np.radians(beta_deg))
    return P.solve(model, vel, rpm=5325.0, store_elements=True, **kw)


def test_sideslip_biases_thrust_to_the_top_with_the_paper_signs(isolated):
    sol = _sideslip(isolated, 12.0)
    psi = np.degrees(isolated.psi_rad)
    top = int(np.argmin(np.abs(psi - 270.0)))  # e_r = -e3 = body -Z: the top of the disc
    bottom = int(np.argmin(np.abs(psi - 90.0)))
    k = isolated.n_radial * 3 // 4
    assert sol.dT_dr_Npm[0, k, top] > 1.3 * sol.dT_dr_Npm[0, k, bottom]
    f, m = sol.force_body_N[0], sol.moment_body_Nm[0]
    assert f[1] < 0.0  # negative side force F_y
    assert m[1] < 0.0  # negative (pitch-down) M_y
    assert f[0] > 0.0 and abs(f[2]) < 1e-9 * f[0]


def test_sideslip_loads_antisymmetric_in_beta(isolated):
    a, b = _sideslip(isolated, 12.0), _sideslip(isolated, -12.0)
    np.testing.assert_allclose(a.thrust_N, b.thrust_N, rtol=1e-10)
    np.testing.assert_allclose(a.force_body_N[0] * [1, -1, 1], b.force_body_N[0], atol=1e-9)
    np.testing.assert_allclose(a.moment_body_Nm[0] * [1, -1, 1], b.moment_body_Nm[0], atol=1e-9)


def test_mirrored_rotation_mirrors_the_loads(isolated):
    left = P.discretise(dataclasses.replace(isolated.propeller, rotation=Rotation.LEFT))
    a = _sideslip(isolated, 12.0, omega_body_radps=(0.1, 0.2, 0.3))
    b = _sideslip(left, -12.0, omega_body_radps=(-0.1, 0.2, -0.3))  # mirror image in y
    np.testing.assert_allclose(b.force_body_N[0], a.force_body_N[0] * [1, -1, 1], atol=1e-8)
    np.testing.assert_allclose(b.moment_body_Nm[0], a.moment_body_Nm[0] * [-1, 1, -1], atol=1e-8)


def test_loads_rotate_with_the_inplane_inflow(isolated):
    """Axisymmetry: turning the in-plane inflow by 90 deg about the axis turns the loads."""
    u, w = 20.0, 8.0
    a = P.solve(isolated, [u, 0.0, w], rpm=5325.0)
    b = P.solve(isolated, [u, -w, 0.0], rpm=5325.0)  # rotated by -90 deg about +X
    rot = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)  # z -> -y
    np.testing.assert_allclose(b.force_body_N[0], rot @ a.force_body_N[0], atol=1e-8)
    np.testing.assert_allclose(b.moment_body_Nm[0], rot @ a.moment_body_Nm[0], atol=1e-8)
    c = P.solve(isolated, [u, -w * np.sin(0.3), w * np.cos(0.3)], rpm=5325.0)  # off-grid
    assert c.thrust_N[0] == pytest.approx(a.thrust_N[0], rel=1e-3)


def test_yaw_rate_loads_the_starboard_propeller(twing):
    """Paper Sec. II: yawing right, the starboard propeller sees a negative axial flow."""
    cg = twing.aero.cg_m
    port, stbd = (P.discretise(p) for p in twing.aero.propellers)
    r = (0.0, 0.0, 0.5)
    for model, sign in ((stbd, 1.0), (port, -1.0)):
        base = P.solve(model, [10.0, 0, 0], rpm=5325.0, cg_m=cg).thrust_N[0]
        yawing = P.solve(model, [10.0, 0, 0], rpm=5325.0, cg_m=cg, omega_body_radps=r)
        assert sign * (yawing.thrust_N[0] - base) > 0.0


def test_disc_average_carries_the_thrust(isolated):
    """The disc-averaged induced velocity is the circumferential mean F v of the flow (F:
    Prandtl's loss factor, v: the value at the blade). With it the streamtube momentum
    4 pi r rho (F v)(V + v) dr of the annuli carries the thrust (less the profile-drag
    share) in hover and climb, and near the tip the average falls well below the blade value.
    """
    v_axial = np.array([0.0, 5.0, 15.0])
    sol = P.solve(isolated, np.c_[v_axial, 0 * v_axial, 0 * v_axial], rpm=5325.0,
                  store_elements=True)
    m = isolated
    v_blade = sol.v_axial_mps.mean(axis=-1)
    v_disc = sol.v_axial_disc_mps
    momentum = np.sum(4 * np.pi * m.r_m * m.dr_m * P.RHO0_KGPM3 * v_disc
                      * (v_axial[:, None] + v_blade), axis=1)
    np.testing.assert_allclose(momentum, sol.thrust_N, rtol=0.05)
    assert np.all(v_disc[:, -1] < 0.5 * v_blade[:, -1])  # tip: F -> 0
    assert np.all(v_disc <= v_blade + 1e-12)


# --- descent / vortex-ring state ---------------------------------------------------------------

def test_descent_is_finite_and_continuous(isolated):
    v_axial = np.linspace(20.0, -6.0, 105)  # 0.25 m/s steps, +20 m/s climb to -6 m/s descent
    vel = np.c_[v_axial, 0 * v_axial, 0 * v_axial]
    for kw in ({"rpm": 5325.0}, {"throttle": 0.57}):
        sol = P.solve(isolated, vel, **kw)
        assert sol.converged.all()
        assert np.all(np.isfinite(sol.thrust_N)) and np.all(np.isfinite(sol.power_W))
        assert np.max(np.abs(np.diff(sol.thrust_N))) < 0.01 * sol.thrust_N.max()
        assert np.max(np.abs(np.diff(sol.power_W))) < 0.01 * sol.power_W.max()
    flagged = sol.vortex_ring_fraction > 0
    assert flagged[v_axial < 0].all() and not flagged[v_axial > 0].any()


def test_vortex_ring_curve_meets_momentum_theory():
    """The empirical curve (Leishman 2006, kappa = 1) is single-valued and continuous with
    momentum theory at hover (z = 0) and at the windmill-brake boundary (z = 2)."""
    k = vortex_ring.VRS_COEFFICIENTS
    x = np.linspace(-2.0, 0.0, 2001)
    f = sum(c * x**i for i, c in enumerate(k))
    assert f[0] == pytest.approx(1.0, abs=1e-12) and f[-1] == pytest.approx(1.0)
    assert np.all(np.diff(-x / f) < 0)  # z = -x/f monotone: one answer per descent rate
    g = vortex_ring.VRS_G
    assert g[0] == pytest.approx(1.0) and g[-1] == pytest.approx(1.0)
    assert vortex_ring.VRS_G.min() > 0.0


# --- power matching and batching ------------------------------------------------------------------

def test_power_match_meets_the_engine_curve(twing):
    prop = twing.aero.propellers[1]
    model = P.discretise(prop)
    tau = np.array([0.0, 0.15, 0.35, 0.57, 0.8, 1.0])
    vel = np.tile([25.0, 0.0, 2.0], (6, 1))
    sol = P.solve(model, vel, throttle=tau)
    assert sol.converged.all()
    avail = prop.engine.power_available_W(sol.rpm, tau)
    np.testing.assert_allclose(sol.power_W, avail, rtol=1e-6, atol=1e-3)
    assert np.all(np.diff(sol.rpm) > 0)  # more throttle, more rpm
    assert sol.power_W[0] < 0.0  # idle in a 25 m/s flow: windmilling drives the engine


def test_windmilling_match_starts_from_the_coarse_slope(twing):
    """At idle in a fast flow the absorbed power is negative and the power match steps on a
    straight line; the coarse first-guess match's slope dP/domega (``Outputs.dpdw``) starts
    it (k |P| / omega before, a fifth of the slope here): fewer disc solves, the same match
    to its 1e-7 tolerance."""
    prop = twing.aero.propellers[1]
    model = P.discretise(prop)
    vel = np.array([[45.0, 0.0, 2.0], [55.0, 1.0, -3.0], [40.0, 0.0, 8.0]])
    n = vel.shape[0]
    coarse = P._run_kernel(P._coarse_model(model), vel, np.zeros((n, 3)), np.full(n, 1.225),
                           np.zeros(3), np.full(n, 5000.0 / 60.0 * 2.0 * np.pi),
                           np.zeros(n), prop.engine, False, np.full(n, 3.0))
    assert np.all(coarse.dpdw > 0.0)
    runs = [P._run_kernel(model, vel, np.zeros((n, 3)), np.full(n, 1.225), np.zeros(3),
                          coarse.omega, np.zeros(n), prop.engine, False, coarse.k, guess)
            for guess in (None, coarse.dpdw)]
    plain, seeded = runs
    assert plain.match_ok.all() and seeded.match_ok.all()
    assert np.all(seeded.torque * seeded.omega < 0.0)  # windmilling
    assert np.all(seeded.n_solves < plain.n_solves)
    assert np.all(seeded.n_evals < plain.n_evals)  # every disc solve evaluates each element
    assert np.all(plain.n_evals >= plain.n_solves * model.n_radial * model.n_azimuth)
    np.testing.assert_allclose(seeded.omega, plain.omega, rtol=1e-7)
    np.testing.assert_allclose(seeded.thrust, plain.thrust, rtol=1e-6)
    avail = prop.engine.power_available_W(seeded.omega * 60.0 / (2.0 * np.pi), 0.0)
    np.testing.assert_allclose(seeded.torque * seeded.omega, avail, rtol=1e-6)


def test_steep_power_curve_matches_in_few_disc_solves(twing):
    """Near the advance ratio of zero absorbed power (low throttle, fast axial flow) the
    power grows as omega^k with k well above 8; the match's power law takes the exponent
    through its last two solves as it is (it was clamped at 8, which made each step fall
    short: 5-10 disc solves here): superlinear again, at most 4 disc solves, on the engine
    curve to the match's 1e-7 tolerance."""
    prop = twing.aero.propellers[1]
    model = P.discretise(prop)
    e1 = model.frame[0]
    vel = np.outer([25.0, 30.0, 45.0, 55.0], e1)
    sol = P.solve(model, vel, throttle=0.15)
    assert sol.converged.all()
    assert np.all(sol.n_solves <= 4)
    avail = prop.engine.power_available_W(sol.rpm, 0.15)
    np.testing.assert_allclose(sol.power_W, avail, rtol=1.1e-7)
    # the local exponent d ln P / d ln omega there, from two fixed-speed solves
    hi = P.solve(model, vel, rpm=sol.rpm * 1.001)
    lo = P.solve(model, vel, rpm=sol.rpm / 1.001)
    k = np.log(hi.power_W / lo.power_W) / np.log(1.001 ** 2)
    assert np.all(k > 8.0)


def test_power_match_from_a_given_rpm_guess(twing):
    """``rpm_guess`` starts the match there instead of a coarse match's answer (and the
    default exponent and slope): the same operating point, to the match's 1e-7 tolerance."""
    model = P.discretise(twing.aero.propellers[1])
    vel = np.array([[0.0, 0.0, 6.1], [25.0, 0.0, 2.0], [45.0, 0.0, 2.0]])
    tau = np.array([0.57, 0.35, 0.0])
    ref = P.solve(model, vel, throttle=tau)
    for guess in (ref.rpm * 1.05, np.full(3, 4000.0)):
        sol = P.solve(model, vel, throttle=tau, rpm_guess=guess)
        assert sol.converged.all()
        np.testing.assert_allclose(sol.rpm, ref.rpm, rtol=1e-6)
        np.testing.assert_allclose(sol.thrust_N, ref.thrust_N, rtol=1e-5, atol=1e-6)


def test_seeded_match_starts_from_a_neighbouring_solution(twing):
    """``seed``: a match started from a neighbour's end (``MatchState``: the same rotor 0.1
    rad/s of roll rate, 0.02 of throttle or 0.5 m/s away, as a condition's flow cases are)
    skips the coarse first-guess match and starts each element from the neighbour's angle:
    the same operating point to the match's 1e-7 power tolerance, in fewer disc solves and
    residual evaluations."""
    prop = twing.aero.propellers[1]
    model = P.discretise(prop)
    vel = np.array([[0.0, 0.0, 6.1], [25.0, 0.0, 2.0], [12.0, 3.0, -4.0], [45.0, 0.0, 2.0]])
    tau = np.array([0.57, 0.35, 0.8, 0.05])
    base = P.solve(model, vel, throttle=tau, cg_m=twing.aero.cg_m)
    assert base.match_state is not None
    steps = {"roll rate": (vel, tau, [0.1, 0.0, 0.0]), "throttle": (vel, tau + 0.02, 0.0),
             "speed": (vel + [0.5, 0.0, 0.0], tau, 0.0)}
    for name, (v, t, rates) in steps.items():
        kw = dict(throttle=t, omega_body_radps=rates, cg_m=twing.aero.cg_m)
        plain = P.solve(model, v, **kw)
        seeded = P.solve(model, v, seed=base.match_state, **kw)
        assert seeded.converged.all(), name
        np.testing.assert_allclose(seeded.rpm, plain.rpm, rtol=1e-6, err_msg=name)
        np.testing.assert_allclose(seeded.thrust_N, plain.thrust_N, rtol=1e-6, err_msg=name)
        avail = prop.engine.power_available_W(seeded.rpm, t)  # the kernel's test
        mismatch = np.abs(seeded.power_W - avail) / (np.abs(seeded.power_W) + np.abs(avail) + 1)
        assert mismatch.max() <= 1.1e-7, name
        assert seeded.n_solves.sum() <= plain.n_solves.sum(), name
    with pytest.raises(ValueError, match="seed"):
        P.solve(model, vel[:2], throttle=0.5, seed=base.match_state)
    with pytest.raises(ValueError, match="at most one"):
        P.solve(model, vel, throttle=tau, seed=base.match_state, rpm_guess=5000.0)


def test_seeded_match_needs_fewer_residual_evaluations(twing):
    """The kernel's own counts (``Outputs.n_evals``): a seeded match of the roll-rate step
    evaluates fewer residuals than the coarse-started one, the coarse match's included."""
    prop = twing.aero.propellers[1]
    model = P.discretise(prop)
    vel = np.array([[0.0, 0.0, 6.1], [25.0, 0.0, 2.0], [12.0, 3.0, -4.0]])
    n = vel.shape[0]
    tau, rho, cg = np.array([0.57, 0.35, 0.8]), np.full(n, 1.225), np.zeros(3)
    rates = np.tile([0.1, 0.0, 0.0], (n, 1))
    coarse = P._run_kernel(P._coarse_model(model), vel, rates, rho, cg,
                           np.full(n, 5000.0 / 60.0 * 2.0 * np.pi), tau, prop.engine, False,
                           np.full(n, 3.0))
    plain = P._run_kernel(model, vel, rates, rho, cg, coarse.omega, tau, prop.engine, False,
                          coarse.k, coarse.dpdw)
    base = P.solve(model, vel, throttle=tau).match_state
    assert base is not None
    seeded = P._run_kernel(model, vel, rates, rho, cg, base.omega_radps, tau, prop.engine,
                           False, base.k, base.dpdw, base)
    assert seeded.match_ok.all()
    assert np.all(seeded.n_evals < plain.n_evals + coarse.n_evals)
    assert seeded.n_evals.sum() < 0.8 * plain.n_evals.sum()


def test_match_end_taken_on_the_line_through_the_last_two_solves_is_a_solution(twing):
    """Where the match's last step is so short that the solution there lies on the straight
    line through its last two disc solves to 1e-9 of the power (the power law's curvature
    bounds the line's error), the kernel takes it from that line instead of solving again.
    Over 200 random conditions a fixed-speed solve at each match's rpm gives its loads to
    2e-8 of the largest (in 90 % of them: the others are flows where an element's residual
    has several roots and a cold start finds another one; median 1e-9), and the power meets
    the engine curve to the match's 1e-7 tolerance."""
    prop = twing.aero.propellers[1]
    model = P.discretise(prop)
    rng = np.random.default_rng(1)
    n = 200
    speed, th, ph = rng.uniform(0, 35, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(0, np.pi, n)
    vel = np.c_[speed * np.cos(th), speed * np.sin(th) * np.cos(ph),
                speed * np.sin(th) * np.sin(ph)]
    tau = rng.uniform(0.0, 1.0, n)
    matched = P.solve(model, vel, throttle=tau)
    fixed = P.solve(model, vel, rpm=matched.rpm)
    for name in ("thrust_N", "torque_Nm"):
        a, b = getattr(matched, name), getattr(fixed, name)
        d = np.abs(a - b) / np.abs(b).max()
        assert np.quantile(d, 0.9) <= 2e-8 and np.median(d) <= 1e-9, name
    avail = prop.engine.power_available_W(matched.rpm, tau)
    mismatch = np.abs(matched.power_W - avail) / (np.abs(matched.power_W) + np.abs(avail) + 1.0)
    assert mismatch.max() <= 1.1e-7


def test_batch_equals_single_solutions(isolated):
    rng = np.random.default_rng(7)
    vel = rng.normal(0.0, 10.0, (5, 3))
    rates = rng.normal(0.0, 0.5, (5, 3))
    batch = P.solve(isolated, vel, rpm=5000.0, omega_body_radps=rates)
    for i in range(5):
        one = P.solve(isolated, vel[i], rpm=5000.0, omega_body_radps=rates[i])
        np.testing.assert_array_equal(one.force_body_N[0], batch.force_body_N[i])


def test_engine_interpolation_is_numpys_bit_for_bit():
    """``bem_kernel.interp_scalar`` (the engine curves inside the kernel, instead of numba's
    ``np.interp``, whose array machinery took ~1.4 s of a cold compile) gives ``np.interp``'s
    values bit for bit: between nodes, on them (a repeated one too), beyond both ends,
    infinities and nan."""
    from aero import bem_kernel

    rng = np.random.default_rng(5)
    xp = np.sort(rng.uniform(0.0, 9000.0, 12))
    xp = np.r_[xp[:6], xp[5], xp[6:]]  # a repeated node
    fp = rng.normal(0.0, 1000.0, xp.size)
    x = np.r_[rng.uniform(-1000.0, 10000.0, 2000), xp, np.nan, -np.inf, np.inf]
    got = np.array([bem_kernel.interp_scalar(v, xp, fp) for v in x])
    np.testing.assert_array_equal(got, np.interp(x, xp, fp))


def _prandtl_reference(blades, radius, hub, r, sphi):
    """Prandtl's tip x hub loss factor written out (McCormick 1967, Ch. 3), scalar math."""
    import math  # noqa: PLC0415

    s = max(abs(sphi), 1e-6)
    f_tip = 2.0 / math.pi * math.acos(min(1.0, math.exp(-0.5 * blades * (radius - r) / (r * s))))
    f_hub = 2.0 / math.pi * math.acos(min(1.0, math.exp(-0.5 * blades * (r - hub) / (hub * s))))
    return max(f_tip * f_hub, 1e-4)


def test_loss_factor_is_prandtls_closed_form():
    """The kernel's ``_loss_factor`` (acos(exp(-f)) taken as pi/2 where the exponent f passes
    40, where it is pi/2 to the last bit, and as its series pi/2 - y - y^3/6 - 3 y^5/40 in
    y = exp(-f) where f > 8) equals Prandtl's closed form to a unit or two in the last place
    at every radius and inflow angle, on every side of those cut-offs."""
    from aero import bem_kernel  # noqa: PLC0415

    disc = bem_kernel.Disc(2.0, 0.4, 0.04)
    rs = np.linspace(0.041, 0.399, 41)
    sphis = np.r_[-np.geomspace(1.0, 1e-7, 40), np.geomspace(1e-7, 1.0, 40)]
    got = np.array([[bem_kernel._loss_factor(disc, r, s) for s in sphis] for r in rs])
    ref = np.array([[_prandtl_reference(2.0, 0.4, 0.04, r, s) for s in sphis] for r in rs])
    np.testing.assert_allclose(got, ref, rtol=5e-16, atol=0.0)
    s = np.maximum(np.abs(sphis), 1e-6)
    f_hub = 0.5 * 2.0 * (rs[:, None] - 0.04) / (0.04 * s)
    f_tip = 0.5 * 2.0 * (0.4 - rs[:, None]) / (rs[:, None] * s)
    for f in (f_hub, f_tip):  # every branch was taken
        assert np.any(f > 40.0) and np.any((f > 8.0) & (f < 40.0)) and np.any(f < 8.0)


def test_serial_kernel_is_the_parallel_one_bit_for_bit(twing, monkeypatch):
    """A process of one numba thread (the database build's workers) runs
    ``bem_kernel.solve_batch_serial``, which never compiles the parallel target: the same
    values, power-matched, with rates and every element's store."""
    from aero import bem_kernel

    model = P.discretise(twing.aero.propellers[0], 12, 24)
    rng = np.random.default_rng(3)
    vel = rng.normal(0.0, 8.0, (7, 3))
    rates = rng.normal(0.0, 0.5, (7, 3))
    tau = rng.uniform(0.0, 1.0, 7)

    def run():
        return P.solve(model, vel, throttle=tau, omega_body_radps=rates, store_elements=True)

    monkeypatch.setattr(numba_config, "NUMBA_NUM_THREADS", 2)  # (the threads numba has)
    assert P.batch_kernel() is bem_kernel.solve_batch
    parallel = run()
    monkeypatch.setattr(numba_config, "NUMBA_NUM_THREADS", 1)
    assert P.batch_kernel() is bem_kernel.solve_batch_serial
    serial = run()
    for f in dataclasses.fields(parallel):
        a, b = getattr(parallel, f.name), getattr(serial, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True), f.name


def test_solve_needs_exactly_one_of_rpm_and_throttle(isolated):
    with pytest.raises(ValueError, match="exactly one"):
        P.solve(isolated, np.zeros(3))
    with pytest.raises(ValueError, match="no engine"):
        P.solve(P.discretise(load_propeller("apce_17x12")), np.zeros(3), throttle=0.5)


# --- long validation runs (make test-slow) ------------------------------------------------------

@pytest.mark.slow
def test_discretisation_converges(twing):
    """20 x 36 elements (the default) are within 1 % of 80 x 144 on thrust and power, over
    hover, crossflow, sideslip and descent conditions (self-convergence study)."""
    prop = twing.aero.propellers[1]
    vel = np.array([[0.0, 0.0, 0.0], CROSSWIND, [36.6, 7.6, 0.0], [-4.0, 0.0, 2.0]])
    ref = P.solve(P.discretise(prop, 80, 144), vel, rpm=5325.0)
    default = P.solve(P.discretise(prop, 20, 36), vel, rpm=5325.0)
    np.testing.assert_allclose(default.thrust_N, ref.thrust_N, rtol=0.01)
    np.testing.assert_allclose(default.power_W, ref.power_W, rtol=0.01)
