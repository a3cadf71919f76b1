"""Tests of twing_sim.database.lookup against synthetic databases written in the file schema
(``tests.helpers.synthetic_database``: analytic contents, exact for multilinear fields)."""

from __future__ import annotations

import dataclasses

import numba as nb
import numpy as np
import pytest
import xarray as xr

from tests.helpers.synthetic_database import (  # the schema's synthetic generator
    CONTROLS,
    DEFLECTION,
    FT,
    GRIDS,
    PROP_Y,
    PROPELLERS,
    D,
    LinearField,
    SmoothField,
    make_dataset,
    write_synthetic_db,
)
from twing_sim.database.lookup import (
    PARALLEL_MIN_BATCH,
    AeroLoads,
    AeroTables,
    LookupInputs,
    flight_condition,
    lookup_kernel,
    lookup_kernel_into,
    lookup_kernel_parallel_into,
    velocity_from_flight_condition,
)


@pytest.fixture(scope="module")
def lin(tmp_path_factory):
    field = LinearField()
    path = write_synthetic_db(tmp_path_factory.mktemp("db") / "lin.nc", field)
    return AeroTables.load(path), field


@pytest.fixture(scope="module")
def smooth(tmp_path_factory):
    field = SmoothField()
    path = write_synthetic_db(tmp_path_factory.mktemp("db") / "smooth.nc", field)
    return AeroTables.load(path), field


def _kernel(tables, V, a, b, t, pqr=None, tdiff=None, defl=None, ratio=None, counter=None):
    V, a, b, t = (np.ascontiguousarray(np.broadcast_to(x, np.broadcast(V, a, b, t).shape),
                                       dtype=float).ravel() for x in (V, a, b, t))
    n = V.size
    pqr = np.zeros((n, 3)) if pqr is None else np.asarray(pqr, float).reshape(n, 3)
    tdiff = np.zeros(n) if tdiff is None else np.asarray(tdiff, float).reshape(n)
    nc = len(tables.controls)
    defl = np.zeros((n, nc)) if defl is None else np.ascontiguousarray(defl, float).reshape(n, nc)
    ratio = np.ones(n) if ratio is None else np.full(n, ratio, float)
    counter = np.zeros(n, np.int64) if counter is None else counter
    f, m, rpm, pw = lookup_kernel(tables.kernel_tables,
                                  LookupInputs(V, a, b, t, *np.ascontiguousarray(pqr.T), tdiff,
                                               ratio, defl), counter)
    return f, m, rpm, pw, counter


def _close(x, y, rtol=1e-12):
    scale = max(1.0, float(np.max(np.abs(y))))
    np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * scale)


# ----------------------------------------------------------------------------- loading
def test_load_metadata_and_frozen(lin):
    tab, _ = lin
    assert tab.controls == CONTROLS and tab.propellers == PROPELLERS
    assert tab.attrs["format"] == "twing-sim-aero-db" and tab.attrs["vehicle_name"] == "synthetic"
    assert tab.density_kgpm3 == 1.225 and tab.V_top_low_mps == pytest.approx(70 * FT)
    for reg in ("low", "high"):
        d = tab.data[reg]
        assert d.dtype == np.float64 and d.flags.c_contiguous and not d.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        tab.controls = ()


@pytest.mark.parametrize("edit, match", [
    (lambda ds: ds.assign_attrs(format="something-else"), "format"),
    (lambda ds: ds.assign_attrs(format_version=2), "format_version"),
    (lambda ds: ds.drop_vars("rate_dmoment_high"), "rate_dmoment_high"),
    (lambda ds: ds.drop_vars("propeller_y_m"), "propeller_y_m"),
    (lambda ds: ds.assign_coords(alpha_low=ds["alpha_low"] / D), "alpha_low"),
])
def test_load_rejects_bad_files(tmp_path, edit, match):
    path = tmp_path / "bad.nc"
    edit(make_dataset(LinearField())).to_netcdf(path, engine="h5netcdf")
    with pytest.raises(ValueError, match=match):
        AeroTables.load(path)
    with pytest.raises(FileNotFoundError):
        AeroTables.load(tmp_path / "missing.nc")


def test_dimension_order_does_not_matter(tmp_path, lin):
    ds = make_dataset(LinearField())
    ds["control_dforce_low"] = ds["control_dforce_low"].transpose("axis", "V_low", "deflection",
                                                                  "beta_low", "control",
                                                                  "throttle_low", "alpha_low")
    path = tmp_path / "t.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    assert np.array_equal(AeroTables.load(path).data["low"], lin[0].data["low"])


def test_load_equals_from_dataset_in_any_rate_case_order(tmp_path, lin):
    """``load`` (the file read without xarray, ``aero.netcdf``) builds the tables that
    ``from_dataset`` builds of xarray's reading, whatever the stored order of the rate cases."""
    ds = make_dataset(LinearField())
    ds = ds.isel(rate_case=[3, 1, 0, 2])
    path = tmp_path / "r.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    with xr.open_dataset(path, engine="h5netcdf") as opened:
        ref = AeroTables.from_dataset(opened.load())
    got = AeroTables.load(path)
    for reg in ("low", "high"):
        assert np.array_equal(got.data[reg], lin[0].data[reg])
        assert np.array_equal(ref.data[reg], lin[0].data[reg])
        for x, y in zip(got.axes[reg], ref.axes[reg], strict=True):
            assert np.array_equal(x, y)
    assert dict(got.attrs) == dict(ref.attrs) and got.controls == ref.controls


# ----------------------------------------------------------------------------- conditions
def test_flight_condition_round_trip():
    rng = np.random.default_rng(11)
    vel = rng.normal(size=(2000, 3)) * 20
    vel[:300, 0] = -np.abs(vel[:300, 0])  # flow from behind the discs
    vel[300:320] = 0.0  # V = 0
    vel[320:340, 0] = 0.0  # u = 0
    vel[340:350, 0] = -0.0
    V, a, b = flight_condition(vel)
    assert np.all(np.abs(a) <= np.pi / 2) and np.all(np.abs(b) <= np.pi / 2)
    assert np.all(V[vel[:, 0] < 0] < 0) and np.all(V[vel[:, 0] > 0] > 0)
    zero = np.all(vel == 0, axis=1)
    assert np.all(V[zero] == 0) and np.all(a[zero] == 0) and np.all(b[zero] == 0)
    assert np.all(V[(vel[:, 0] == 0) & ~zero] > 0)
    np.testing.assert_allclose(velocity_from_flight_condition(V, a, b), vel, rtol=0, atol=1e-12)
    # the other way round, inside the open range of the angles
    V0 = rng.uniform(-30, 60, 500)
    a0, b0 = rng.uniform(-1.5, 1.5, (2, 500))
    V1, a1, b1 = flight_condition(velocity_from_flight_condition(V0, a0, b0))
    for x, y in ((V1, V0), (a1, a0), (b1, b0)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- lookup
def _all_nodes(reg):
    return [x.ravel() for x in np.meshgrid(*GRIDS[reg], indexing="ij")]


@pytest.mark.parametrize("reg", ["low", "high"])
def test_grid_nodes_return_stored_values(lin, reg):
    tab, field = lin
    V, a, b, t = _all_nodes(reg)
    if reg == "high":  # the shared plane is looked up in the low table: take V above it
        keep = V > GRIDS["low"][0][-1]
        V, a, b, t = V[keep], a[keep], b[keep], t[keep]
    n = V.size
    rng = np.random.default_rng(5)
    pqr, tdiff = rng.normal(size=(n, 3)), rng.normal(size=n) * 0.2
    defl = DEFLECTION[rng.integers(0, DEFLECTION.size, (n, len(CONTROLS)))]
    f, m, rpm, pw, cnt = _kernel(tab, V, a, b, t, pqr, tdiff, defl)
    exp = np.array([np.concatenate(field.expected(V[i], a[i], b[i], t[i], pqr[i], tdiff[i],
                                                  defl[i])) for i in range(n)])
    _close(f, exp[:, :3])
    _close(m, exp[:, 3:])
    _close(rpm, field.rpm(V, a, b, t).T)
    _close(pw, field.power(V, a, b, t).T)
    assert np.all(cnt == 0)


@pytest.mark.parametrize("reg", ["low", "high"])
def test_multilinear_field_exact_at_cell_centres(lin, reg):
    tab, field = lin
    mids = [0.5 * (x[1:] + x[:-1]) for x in GRIDS[reg]]
    V, a, b, t = (x.ravel() for x in np.meshgrid(*mids, indexing="ij"))
    n = V.size
    rng = np.random.default_rng(6)
    pqr, tdiff = rng.normal(size=(n, 3)), rng.normal(size=n) * 0.2
    defl = DEFLECTION[rng.integers(0, DEFLECTION.size, (n, len(CONTROLS)))]
    f, m, rpm, pw, cnt = _kernel(tab, V, a, b, t, pqr, tdiff, defl, ratio=0.8)
    exp = np.array([np.concatenate(field.expected(V[i], a[i], b[i], t[i], pqr[i], tdiff[i],
                                                  defl[i], 0.8)) for i in range(n)])
    _close(f, exp[:, :3])
    _close(m, exp[:, 3:])
    _close(rpm, field.rpm(V, a, b, t).T)
    _close(pw, 0.8 * field.power(V, a, b, t).T)
    assert np.all(cnt == 0)


@pytest.mark.parametrize("reg", ["low", "high"])
def test_smooth_field_within_interpolation_bound(smooth, reg):
    """Multilinear error <= sum_i h_i^2 / 8 * max|d2f/dx_i^2| (per axis i, over the cell)."""
    tab, field = smooth
    axes = GRIDS[reg]
    mids = [0.5 * (x[1:] + x[:-1]) for x in axes]
    h = [np.diff(x) for x in axes]
    V, a, b, t = (x.ravel() for x in np.meshgrid(*mids, indexing="ij"))
    hh = [x.ravel() for x in np.meshgrid(*h, indexing="ij")]
    f, m, *_ = _kernel(tab, V, a, b, t)
    err = np.abs(np.concatenate([f, m], 1) - field.base(V, a, b, t))
    M = field.second_derivative_bounds()  # (6, 4)
    bound = sum(hh[i][:, None] ** 2 / 8 * M[:, i] for i in range(4))
    assert np.all(err <= bound * (1 + 1e-9) + 1e-12)
    assert err.max() > 1e-3 * bound.max()  # the field really is nonlinear


def test_clamping_gives_boundary_values_and_counts(lin):
    tab, field = lin
    lo, hi = GRIDS["low"], GRIDS["high"]
    # every axis outside: far above / below each table, and NaN
    pts = [(1e3, 2.0, -2.0, 1.5, (hi[0][-1], hi[1][-1], hi[2][0], hi[3][-1])),
           (-50.0, -2.0, 2.0, -0.5, (lo[0][0], lo[1][0], lo[2][-1], lo[3][0])),
           (40.0, 1.0, 0.0, 0.5, (40.0, hi[1][-1], 0.0, 0.5)),  # past the blend cell
           (np.nan, 0.0, 0.0, 0.5, (lo[0][0], 0.0, 0.0, 0.5))]
    counter = np.zeros(len(pts), np.int64)
    V, a, b, t = (np.array([p[i] for p in pts]) for i in range(4))
    f, m, rpm, pw, _ = _kernel(tab, V, a, b, t, counter=counter)
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(m)) and np.all(np.isfinite(rpm))
    for i, p in enumerate(pts):
        ef, em = field.expected(*p[4], (0, 0, 0), 0.0, np.zeros(4))
        _close(f[i], ef)
        _close(m[i], em)
    assert np.all(counter == 1)
    _kernel(tab, V, a, b, t, counter=counter)
    assert np.all(counter == 2)  # incremented per call
    _, _, _, _, c_in = _kernel(tab, [5.0, 30.0], [0.1, 0.2], [0.0, -0.1], [0.5, 0.9])
    assert np.all(c_in == 0)


def test_control_increment_linear_between_nodes_and_clamped(lin):
    tab, field = lin
    V, a, b, t = 10.0, 0.3, -0.2, 0.6
    j = 4  # between DEFLECTION[4] and DEFLECTION[5]
    fr = np.linspace(0.0, 1.0, 9)
    d = DEFLECTION[j] + fr * (DEFLECTION[j + 1] - DEFLECTION[j])
    beyond = np.array([DEFLECTION[-1] + 0.2, DEFLECTION[0] - 0.3])
    for c in range(len(CONTROLS)):
        defl = np.zeros((d.size + 2, len(CONTROLS)))
        defl[:, c] = np.concatenate([d, beyond])
        f0, m0, *_ = _kernel(tab, V, a, b, t)
        f, m, _, _, cnt = _kernel(tab, np.full(len(defl), V), a, b, t, defl=defl)
        inc = np.concatenate([f - f0, m - m0], 1)
        ends = field.control(DEFLECTION[[j, j + 1, -1, 0]], V, a, b, t)[c]
        _close(inc[:-2], (1 - fr)[:, None] * ends[0] + fr[:, None] * ends[1], 1e-10)
        _close(inc[-2:], ends[2:], 1e-10)
        assert np.all(cnt[:-2] == 0) and np.all(cnt[-2:] == 1)


def test_rates_and_throttle_diff_add_derivative_times_perturbation(lin):
    tab, field = lin
    V, a, b = flight_condition([[12.0, -2.0, 4.0]])
    rates = field.rate(V[0], a[0], b[0], 0.55)
    base = tab.forces([12.0, -2.0, 4.0], [0, 0, 0], [0.55, 0.55], np.zeros(4))
    om = np.array([0.3, -0.7, 1.1])
    for k, pert in enumerate(([0.3, 0, 0], [0, -0.7, 0], [0, 0, 1.1])):
        ld = tab.forces([12.0, -2.0, 4.0], pert, [0.55, 0.55], np.zeros(4))
        _close(ld.force_body_N - base.force_body_N, om[k] * rates[k, :3][None], 1e-10)
        _close(ld.moment_body_Nm - base.moment_body_Nm, om[k] * rates[k, 3:][None], 1e-10)
    # per-engine throttles: mean 0.55, starboard - port = +0.1
    ld = tab.forces([12.0, -2.0, 4.0], [0, 0, 0], [0.5, 0.6], np.zeros(4))
    _close(ld.force_body_N - base.force_body_N, 0.1 * rates[3, :3][None], 1e-10)


def test_throttle_diff_pairs_propellers_by_y(tmp_path, lin):
    tab, _ = lin
    path = write_synthetic_db(tmp_path / "swap.nc", LinearField(), props=PROPELLERS[::-1],
                              prop_y=PROP_Y[::-1])
    swapped = AeroTables.load(path)
    a = tab.forces([12.0, 1.0, 2.0], [0, 0, 0], [0.4, 0.7], np.zeros(4))  # port, stbd
    b = swapped.forces([12.0, 1.0, 2.0], [0, 0, 0], [0.7, 0.4], np.zeros(4))  # stbd, port
    assert np.array_equal(a.force_body_N, b.force_body_N)
    assert np.array_equal(a.moment_body_Nm, b.moment_body_Nm)


def test_density_scaling(lin):
    tab, _ = lin
    rng = np.random.default_rng(2)
    vel = rng.normal(size=(50, 3)) * 10
    om, th = rng.normal(size=(50, 3)), rng.uniform(0, 1, (50, 2))
    de = rng.uniform(-0.3, 0.3, (50, 4))
    ref = tab.forces(vel, om, th, de)
    rho = rng.uniform(0.6, 1.3, 50)
    ld = tab.forces(vel, om, th, de, density_kgpm3=rho)
    ratio = (rho / 1.225)[:, None]
    _close(ld.force_body_N, ratio * ref.force_body_N)
    _close(ld.moment_body_Nm, ratio * ref.moment_body_Nm)
    _close(ld.power_W, ratio * ref.power_W)
    assert np.array_equal(ld.rpm, ref.rpm)  # rpm is not density scaled


def test_regime_continuity_at_shared_plane(smooth, lin, tmp_path):
    """V <= V_top: low table, above: high, with the tables' difference on the shared plane
    blended out over the first high speed cell: no jump anywhere (the jump -> 0 with eps),
    also between throttle nodes that only one grid has."""
    for (tab, _), throttles in ((smooth, (0.0, 1.0)), (lin, (0.0, 0.37, 0.8, 1.0))):
        vt = tab.V_top_low_mps
        assert vt == GRIDS["high"][0][0]
        for t in throttles:
            for eps in (1e-3, 1e-6, 1e-9):
                f, m, rpm, pw, cnt = _kernel(tab, [vt - eps, vt, vt + eps], 0.0, 0.0, t,
                                             pqr=np.full((3, 3), 0.2), tdiff=np.full(3, 0.1),
                                             defl=np.full((3, 4), 0.1))
                for x in (f, m, rpm, pw):
                    tol = (10.0 * eps + 1e-12) * (np.max(np.abs(x)) + 1.0)  # Lipschitz, no step
                    assert np.max(np.abs(x[2] - x[1])) <= tol
                    assert np.max(np.abs(x[1] - x[0])) <= tol
                assert np.all(cnt == 0)
    tab, field = smooth
    t = 0.37  # between throttle nodes that differ between the grids: blended, no step
    f, m, *_ = _kernel(tab, [vt, vt + 1e-9], 0.0, 0.0, t)
    step = np.abs(np.concatenate([f[1] - f[0], m[1] - m[0]]))
    assert step.max() <= 1e-6 * (np.abs(f).max() + 1.0)
    # a high table offset by 1 N: blended in over the first high speed cell (0 at V_top,
    # the whole offset from its upper node on), never a step
    ds = make_dataset(LinearField())
    ds["force_viscous_high"] = ds["force_viscous_high"] + 1.0
    ds.to_netcdf(tmp_path / "step.nc", engine="h5netcdf")
    step = AeroTables.load(tmp_path / "step.nc")
    base, _ = lin
    v1 = GRIDS["high"][0][1]
    speeds = [vt, vt + 1e-9, 0.5 * (vt + v1), v1, v1 + 1.0]
    f_s, *_ = _kernel(step, speeds, 0.0, 0.0, 0.5)
    f_b, *_ = _kernel(base, speeds, 0.0, 0.0, 0.5)
    np.testing.assert_allclose(f_s[:, 0] - f_b[:, 0], [0.0, 0.0, 0.5, 1.0, 1.0], atol=1e-6)


def test_batch_equals_loop_bit_for_bit(lin):
    tab, _ = lin
    rng = np.random.default_rng(9)
    n = 300
    vel = rng.normal(size=(n, 3)) * 25  # some far outside the tables
    om, th = rng.normal(size=(n, 3)), rng.uniform(-0.1, 1.1, (n, 2))
    de = rng.uniform(-0.6, 0.6, (n, 4))
    rho = rng.uniform(0.7, 1.3, n)
    batch = tab.forces(vel, om, th, de, rho)
    assert 0 < batch.out_of_table.sum() < n
    for i in range(n):
        one = tab.forces(vel[i], om[i], th[i], de[i], rho[i])
        for x, y in zip(one, batch, strict=True):
            assert np.array_equal(x[0], y[i])
    # the compiled kernel, fed the same flight condition, gives the same bits
    V, a, b = flight_condition(vel)
    td = th[:, 1] - th[:, 0]
    ratio, cnt = rho / 1.225, np.zeros(n, np.int64)
    f, m, rpm, pw = lookup_kernel(tab.kernel_tables,
                                  LookupInputs(V, a, b, th.mean(1), *np.ascontiguousarray(om.T),
                                               td, ratio, de), cnt)
    assert np.array_equal(f, batch.force_body_N) and np.array_equal(m, batch.moment_body_Nm)
    assert np.array_equal(pw, batch.power_W) and np.array_equal(rpm, batch.rpm)


def test_parallel_batch_equals_serial_bit_for_bit(lin):
    """Batches >= PARALLEL_MIN_BATCH run on all threads: same bits as one vehicle at a time."""
    tab, _ = lin
    rng = np.random.default_rng(10)
    n = PARALLEL_MIN_BATCH + 37
    vel, om = rng.normal(size=(n, 3)) * 25, rng.normal(size=(n, 3))
    th, de = rng.uniform(-0.1, 1.1, (n, 2)), rng.uniform(-0.6, 0.6, (n, 4))
    batch = tab.forces(vel, om, th, de, 1.0)
    serial = [tab.forces(vel[i:i + 1], om[i:i + 1], th[i:i + 1], de[i:i + 1], 1.0)
              for i in range(n)]
    for k in range(5):
        assert np.array_equal(np.concatenate([s[k] for s in serial]), batch[k])
    V, a, b = flight_condition(vel)
    inputs = LookupInputs(V, a, b, th.mean(1), *np.ascontiguousarray(om.T),
                          th[:, 1] - th[:, 0], np.full(n, 1.0 / 1.225), de)
    outs = [AeroLoads(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 2)), np.empty((n, 2)),
                      np.zeros(n, np.int64)) for _ in range(2)]
    lookup_kernel_into(tab.kernel_tables, inputs, outs[0])
    lookup_kernel_parallel_into(tab.kernel_tables, inputs, outs[1])
    for x, y, z in zip(outs[0], outs[1], batch, strict=True):
        assert np.array_equal(x, y) and np.array_equal(x, z)


def test_forces_rejects_bad_shapes(lin):
    tab, _ = lin
    ok = dict(velocity_body_mps=np.zeros((2, 3)), omega_body_radps=np.zeros((2, 3)),
              throttle=np.zeros((2, 2)), deflection_rad=np.zeros((2, 4)))
    assert tab.forces(**ok).force_body_N.shape == (2, 3)
    for key, bad in (("velocity_body_mps", np.zeros((3, 2))), ("throttle", np.zeros((2, 3))),
                     ("deflection_rad", np.zeros(4)), ("omega_body_radps", np.zeros((1, 3)))):
        with pytest.raises(ValueError, match=key):
            tab.forces(**{**ok, key: bad})
    with pytest.raises(ValueError, match="density"):
        tab.forces(**ok, density_kgpm3=np.ones(3))


@nb.njit(cache=True)
def _from_compiled_code(tables, V, a, b, t, defl, out):
    z = np.zeros_like(V)
    one = np.ones_like(V)
    inputs = LookupInputs(V, a, b, t, z, z, z, z, one, defl)
    for _ in range(3):
        lookup_kernel_into(tables, inputs, out)
    return lookup_kernel(tables, inputs, out.out_of_table)


def test_kernel_callable_from_njit(lin):
    tab, _ = lin
    V, a, b, t = (np.array([x]) for x in (5.0, 0.2, 0.1, 2.0))  # throttle clamped
    defl = np.zeros((1, 4))
    out = AeroLoads(np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 2)), np.empty((1, 2)),
                    np.zeros(1, np.int64))
    f, m, rpm, pw = _from_compiled_code(tab.kernel_tables, V, a, b, t, defl, out)
    ref = _kernel(tab, V, a, b, t)
    assert np.array_equal(f, ref[0]) and np.array_equal(out.force_body_N, ref[0])
    assert out.out_of_table[0] == 4


def test_reads_the_builders_test_database():
    """Integration: the builder's cached test database (aero/database.py) loads, and the lookup
    at its grid nodes returns the stored viscous loads and rpm."""
    aero_cache = pytest.importorskip("twing_sim.database.cache")
    path = aero_cache.test_database()
    tab = AeroTables.load(path)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        for reg in ("low", "high"):
            grid = [f"{a}_{reg}" for a in ("V", "alpha", "beta", "throttle")]
            V, a, b, t = (x.ravel() for x in np.meshgrid(*tab.axes[reg], indexing="ij"))
            keep = (V > tab.V_top_low_mps) if reg == "high" else np.ones(V.size, bool)
            f, m, rpm, _, cnt = _kernel(tab, V[keep], a[keep], b[keep], t[keep])
            ref_f = ds[f"force_viscous_{reg}"].transpose(*grid, "axis").values.reshape(-1, 3)
            ref_m = ds[f"moment_viscous_{reg}"].transpose(*grid, "axis").values.reshape(-1, 3)
            ref_rpm = ds[f"prop_rpm_{reg}"].transpose(*grid, "propeller").values
            _close(f, ref_f[keep])
            _close(m, ref_m[keep])
            _close(rpm, ref_rpm.reshape(-1, len(tab.propellers))[keep])
            assert np.all(cnt == 0)
    ld = tab.forces([[0.0, 0.0, -6.096]], [[0.0, 0.0, 0.0]], [[0.57, 0.57]], np.zeros((1, 4)))
    assert np.all(np.isfinite(ld.force_body_N)) and ld.force_body_N[0, 0] > 0  # thrust


@pytest.mark.parametrize("n_nodes", [2, 3, 13, 48, 49, 120])  # counted up to 48, bisected above
def test_locate_matches_searchsorted(n_nodes):
    from twing_sim.database.lookup import _locate

    rng = np.random.default_rng(n_nodes)
    axis = np.sort(rng.uniform(-2.0, 2.0, n_nodes))
    xs = np.concatenate([rng.uniform(-2.5, 2.5, 2000), axis, [np.nan]])
    for x in xs:
        i0, i1, f, clamped = _locate(x, axis)
        xc = min(max(x, axis[0]), axis[-1]) if x == x else axis[0]
        want = min(max(np.searchsorted(axis, xc, side="right") - 1, 0), n_nodes - 2)
        assert (i0, i1) == (want, want + 1), x
        assert axis[i0] + f * (axis[i1] - axis[i0]) == pytest.approx(xc, abs=1e-12)
        assert clamped == (not axis[0] <= x <= axis[-1])
