"""Wind: steady wind, 1 - cos gusts, Dryden scales and floors, the exact discretisation (against
scipy's matrix exponential), PSD and variance of long records, seeds and batches."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import welch

from twing_sim.plant.wind import W20_MPS, Gust, Wind, WindParams, _second_order, dryden_scales

FT = 0.3048


def _wind_at(params: WindParams, t: float, vel=(0.0, 0.0, 0.0)) -> np.ndarray:
    w = Wind(params, 0.01, seed=0)
    return w.step(t, np.array([0.0, 0.0, -20.0]), np.array(vel))


def test_steady_wind_direction_from():
    assert np.allclose(_wind_at(WindParams.from_config(speed_mps=5.0, direction_from_deg=270.0),
                                0.0), [[0.0, 5.0, 0.0]], atol=1e-12)
    assert np.allclose(_wind_at(WindParams.from_config(speed_mps=5.0, direction_from_deg=0.0),
                                0.0), [[-5.0, 0.0, 0.0]], atol=1e-12)
    assert np.allclose(_wind_at(WindParams.from_config(steady_ned_mps=(1.0, 2.0, 0.5)), 3.0),
                       [[1.0, 2.0, 0.5]])
    with pytest.raises(ValueError, match="turbulence"):
        WindParams.from_config(turbulence="strong")
    with pytest.raises(ValueError, match="speed_mps and direction_from_deg"):
        WindParams.from_config(speed_mps=3.0)


def test_one_minus_cos_gust():
    peak = np.array([0.0, 3.0, -1.0])
    p = WindParams.from_config(gusts=[Gust(1.0, 2.0, tuple(peak))])
    for t, f in [(0.5, 0.0), (1.0, 0.0), (1.5, 0.5), (2.0, 1.0), (2.5, 0.5), (3.0, 0.0),
                 (4.0, 0.0)]:
        assert np.allclose(_wind_at(p, t)[0], f * peak, atol=1e-12), t
    # MIL-F-8785C ramp: v = (Vm/2)(1 - cos(pi x / dm)), dm = duration / 2; here dm = 1 s
    tau = 0.3
    assert _wind_at(p, 1.0 + tau)[0, 1] == pytest.approx(1.5 * (1 - math.cos(math.pi * tau)))
    held = WindParams.from_config(gusts=[Gust(1.0, 2.0, tuple(peak), hold_s=1.0)])
    assert np.allclose(_wind_at(held, 2.7)[0], peak)
    assert np.allclose(_wind_at(held, 3.5)[0], 0.5 * peak)
    ramp = WindParams.from_config(gusts=[Gust(0.0, 4.0, tuple(peak), hold_s=math.inf)])
    assert np.allclose(_wind_at(ramp, 1e6)[0], peak)
    two = WindParams.stack([p, WindParams.from_config(steady_ned_mps=(1.0, 0.0, 0.0))])
    w = Wind(two, 0.01, seed=[0, 1]).step(2.0, np.zeros((2, 3)), np.zeros((2, 3)))
    assert np.allclose(w, [peak, [1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="gust_duration_s"):
        WindParams.from_config(gusts=[Gust(1.0, 0.0, (1.0, 0.0, 0.0))])


def test_dryden_scales_low_altitude_formulas():
    h_ft = 50.0 / FT
    lu, lv, lw, su, sv, sw = dryden_scales(50.0, W20_MPS["moderate"])
    assert W20_MPS["moderate"] == pytest.approx(30 * 1852 / 3600)
    assert lw == pytest.approx(50.0)
    assert lu == lv == pytest.approx(h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * FT)
    assert sw == pytest.approx(0.1 * W20_MPS["moderate"])
    assert su == sv == pytest.approx(sw / (0.177 + 0.000823 * h_ft) ** 0.4)
    # floors: below 10 ft the 10 ft values; above 1000 ft the (isotropic) 1000 ft values
    assert dryden_scales(0.0, 10.0) == dryden_scales(3.048, 10.0)
    top = dryden_scales(2000.0, 10.0)
    assert top == dryden_scales(304.8, 10.0)
    assert top[0] == pytest.approx(304.8, rel=1e-3) and top[3] == pytest.approx(1.0, rel=1e-3)


def _scaled_reference(k: float) -> tuple[np.ndarray, np.ndarray]:
    """A = expm(Ac dt), Q = integral of expm(Ac t) B B^T expm(Ac t)^T over the step (scipy),
    for the double-pole filter, in unit-variance states."""
    ac = np.array([[0.0, 1.0], [-k * k, -2.0 * k]])  # time in steps: dt = 1, T = L / V = 1 / k
    ad = expm(ac)
    nodes, weights = np.polynomial.legendre.leggauss(48)  # Gauss-Legendre on [0, 1]
    cols = [expm(ac * (0.5 + 0.5 * x))[:, 1:] for x in nodes]
    qd = sum(0.5 * w * (c @ c.T) for w, c in zip(weights, cols, strict=True))
    s = np.diag([1.0 / (2.0 * k ** 1.5), 1.0 / (2.0 * math.sqrt(k))])  # stationary std
    si = np.linalg.inv(s)
    return si @ ad @ s, si @ qd @ si


@pytest.mark.parametrize("k", [1e-3, 0.05, 0.3, 0.49, 0.51, 2.0, 8.0])
def test_exact_discretisation_matches_expm(k):
    cols, gcols = [], []
    for j in range(2):
        z = np.zeros(2)
        z[j] = 1.0
        _second_order(k, z, 0, 0.0, 0.0)
        cols.append(z)
        z = np.zeros(2)
        _second_order(k, z, 0, float(j == 0), float(j == 1))
        gcols.append(z)
    a_kernel, g = np.array(cols).T, np.array(gcols).T
    a_ref, q_ref = _scaled_reference(k)
    assert np.allclose(a_kernel, a_ref, rtol=1e-8, atol=1e-12)
    assert np.allclose(g @ g.T, q_ref, rtol=1e-7, atol=1e-14)
    assert np.allclose(a_ref @ a_ref.T + q_ref, np.eye(2), atol=1e-10)  # stationary, unit var


def _discrete_psd(component: str, f: np.ndarray, k: float, sigma: float, dt: float):
    """One-sided PSD of the exactly discretised filter (the Dryden PSD aliased at 1/dt)."""
    theta = 2.0 * np.pi * f * dt
    if component == "u":
        a = math.exp(-k)
        return 2 * dt * sigma ** 2 * (1 - a * a) / (1 - 2 * a * np.cos(theta) + a * a)
    a_ref, q_ref = _scaled_reference(k)
    c = 0.5 * sigma * np.array([1.0, math.sqrt(3.0)])
    out = np.empty_like(f)
    for i, th in enumerate(theta):
        h = c @ np.linalg.inv(np.exp(1j * th) * np.eye(2) - a_ref)
        out[i] = 2 * dt * np.real(h @ q_ref @ h.conj())
    return out


def test_discrete_psd_is_aliased_dryden():
    from twing_sim.plant.wind import dryden_psd
    dt, v, length, sigma = 0.02, 30.0, 10.0, 1.5
    f = np.array([0.1, 1.0, 5.0, 12.0, 24.0])
    m = np.arange(-20000, 20001)[:, None]
    for comp in ("u", "w"):
        alias = dryden_psd(comp, np.abs(f + m / dt), v, length, sigma).sum(axis=0)
        assert np.allclose(_discrete_psd(comp, f, dt * v / length, sigma, dt), alias,
                           rtol=2e-3), comp


@pytest.fixture(scope="module")
def record():
    n_veh, n_steps, dt, h, v = 128, 32768, 0.02, 10.0, 30.0
    params = WindParams.from_config(speed_mps=v, direction_from_deg=270.0,
                                    turbulence="moderate", batch=n_veh)
    wind = Wind(params, dt, seed=list(range(100, 100 + n_veh)))
    pos = np.tile([0.0, 0.0, -h], (n_veh, 1))
    vel = np.zeros((n_veh, 3))
    rec = np.empty((n_steps, n_veh, 3))
    for k in range(n_steps):
        wind.step(k * dt, pos, vel)
        rec[k] = wind.turbulence_ned_mps
    # wind blows towards east: u along east, v towards south (90 deg right of east), w down
    comps = {"u": rec[:, :, 1], "v": -rec[:, :, 0], "w": rec[:, :, 2]}
    return comps, dt, h, v, params.w20_mps[0]


def test_variance_matches_sigma(record):
    comps, _, h, _, w20 = record
    lu, lv, lw, su, sv, sw = dryden_scales(h, w20)
    for name, sigma in (("u", su), ("v", sv), ("w", sw)):
        assert np.var(comps[name]) == pytest.approx(sigma ** 2, rel=0.10), name
        assert abs(np.mean(comps[name])) < 0.05 * sigma


def test_welch_psd_matches_model(record):
    """Welch PSD (8192-sample Hann segments, averaged over 128 records) in log bands (x1.5)
    from f = 0.05 V/L Hz (a third of the corner frequency V / (2 pi L)) to half the Nyquist
    frequency, within 10 % of the model (the Dryden PSD aliased at the step rate)."""
    comps, dt, h, v, w20 = record
    lu, lv, lw, su, sv, sw = dryden_scales(h, w20)
    for name, length, sigma in (("u", lu, su), ("v", lv, sv), ("w", lw, sw)):
        f, pxx = welch(comps[name], fs=1.0 / dt, nperseg=8192, detrend=False, axis=0)
        pxx = pxx.mean(axis=1)
        model = _discrete_psd(name, f[1:], dt * v / length, sigma, dt)
        edges = 0.05 * v / length * 1.5 ** np.arange(40)
        edges = edges[edges <= 0.25 / dt]
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            sel = (f[1:] >= lo) & (f[1:] < hi)
            if sel.any():
                ratio = pxx[1:][sel].mean() / model[sel].mean()
                assert ratio == pytest.approx(1.0, abs=0.10), (name, lo, ratio)


def _run(seed, n_steps=300, batch=None):
    n = 1 if batch is None else batch
    params = WindParams.from_config(speed_mps=6.0, direction_from_deg=30.0,
                                    turbulence="severe", batch=n)
    wind = Wind(params, 0.01, seed=seed, rows=16)  # small blocks: many refills
    pos = np.tile([0.0, 0.0, -1.0], (n, 1))  # below the altitude floor
    out = []
    for k in range(n_steps):
        vel = np.tile([0.01 * k, 0.0, 0.0], (n, 1))  # includes hover (V below the floor)
        out.append(wind.step(k * 0.01, pos, vel).copy())
        if k == 150:
            wind.reset(mask=np.arange(n) == 0)  # a mid-run reset of vehicle 0 only
    return np.array(out)


def test_seeded_determinism_and_batch_equals_singles():
    a, b = _run(7), _run(7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _run(8))
    assert np.all(np.isfinite(a))
    seeds = [3, np.random.SeedSequence(11), 5]
    batch = _run(seeds, batch=3)
    for i, s in enumerate(seeds):
        single = _run(s)
        if i == 0:
            assert np.array_equal(batch[:, 0], single[:, 0])
        else:  # the others are not reset mid-run in the batch: compare before the reset
            assert np.array_equal(batch[:151, i], single[:151, 0])


def test_step_hands_the_kernel_writeable_arrays():
    """``Wind.step`` of one vehicle (its inputs broadcast) compiles ``wind_kernel`` for the
    writeable arrays the simulator's step passes: numba types read-only arrays apart, and a
    second signature would compile the wind again (issue 17 item 1)."""
    from numba import types

    from twing_sim.plant.wind import wind_kernel

    wind = Wind(WindParams.from_config(speed_mps=5.0, direction_from_deg=270.0,
                                       turbulence="moderate"), 0.004, seed=1)
    out = wind.step(0.0, np.array([0.0, 0.0, -10.0]), np.zeros(3))
    assert out.shape == (1, 3) and np.all(np.isfinite(out))
    arrays = [a for sig in wind_kernel.signatures for a in sig if isinstance(a, types.Array)]
    assert arrays and all(a.mutable for a in arrays)
