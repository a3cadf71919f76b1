"""The aero database (aero/database.py, aero/envelope.py), its cache (twing_sim/database/cache.py)
and ``twing-sim aero build`` / ``aero info``: the schema of docs/database_schema.md, stored
values against fresh solutions, the beta mirror, determinism, kill-and-resume, refusing bad
files, envelope validation.

The test database (``aero_cache.test_database()``: twing, coarse grid, ``test`` envelope) is
built once into the user cache and reused between runs; the other builds use a 26-condition
envelope on the coarse grid (a few seconds each on 2 cores).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from aero.cases import CaseSettings, FlightCondition, solve_condition
from aero.database import (
    FORMAT,
    DatabaseError,
    build_database,
    check_database,
    open_database,
    required_variables,
)
from aero.envelope import mirror_map, plan
from twing_sim.cli import main
from twing_sim.database import cache as aero_cache
from twing_sim.vehicle.validation import ConfigError

FT = 0.3048
TINY = """\
name = "tiny"
[low]
V_mps = [0.0, 21.336]
alpha_deg = [0.0, 90.0]
beta_deg = [-30.0, 30.0]
throttle = [0.0, 0.6]
[high]
V_mps = [21.336, 40.0]
alpha_deg = [0.0, 10.0]
beta_deg = [0.0, 20.0]
mirror_beta = true
throttle = [0.5, 1.0]
"""
SCHEMA_ATTRS = ("vehicle_name", "vehicle_hash", "aero_hash", "solver_version", "grid",
                "envelope_toml", "density_kgpm3", "conditions", "format", "format_version")
CLI = [sys.executable, "-m", "twing_sim.cli"]


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def test_ds(database):
    return open_database(database)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("envelope") / "tiny.toml"
    path.write_text(TINY, encoding="utf-8")
    return path


def _build_cli(envelope: Path, out: Path, *extra: str) -> list[str]:
    return [*CLI, "aero", "build", "--vehicle", "twing", "--grid", "coarse", "--envelope",
            str(envelope), "--workers", "2", "--chunk", "4", "--out", str(out), *extra]


@pytest.fixture(scope="module")
def reference(tiny, tmp_path_factory) -> Path:
    """An uninterrupted CLI build of the tiny envelope."""
    out = tmp_path_factory.mktemp("reference") / "tiny.nc"
    done = subprocess.run(_build_cli(tiny, out), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(out)
    return out


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------- schema
def test_test_database_has_the_schema(test_ds, twing):
    ds = test_ds
    for name, dims in required_variables().items():
        assert name in ds.variables and tuple(ds[name].dims) == dims, name
    for attr in SCHEMA_ATTRS:
        assert attr in ds.attrs, attr
    assert ds.attrs["format"] == FORMAT and ds.attrs["format_version"] == 1
    assert ds.attrs["density_kgpm3"] == 1.225
    assert ds.attrs["aero_hash"] == twing.aero_hash and ds.attrs["vehicle_name"] == "twing"
    assert ds.attrs["grid"] == "coarse" and 'name = "test"' in ds.attrs["envelope_toml"]
    # each distinct condition once: the regimes share 70 ft/s, alpha 0, beta 0, throttle 0 and
    # 1; V = 0 is one condition per throttle (135 nodes -> 3), beta = +-90 deg one per V, side
    # and throttle (5 x 2 x 9 x 3 = 270 nodes -> 30)
    assert ds.attrs["conditions"] == 6 * 9 * 5 * 3 + 4 * 5 * 2 * 3 - 2 - 132 - 240 == 556
    assert [ds.sizes[f"{a}_low"] for a in ("V", "alpha", "beta", "throttle")] == [6, 9, 5, 3]
    assert [ds.sizes[f"{a}_high"] for a in ("V", "alpha", "beta", "throttle")] == [4, 5, 3, 3]
    assert list(ds["propeller"].values) == list(twing.propeller_names)
    assert list(ds["control"].values) == list(twing.surface_names)
    assert list(ds["rate_case"].values) == ["p", "q", "r", "throttle_diff"]
    assert list(ds["axis"].values) == ["x", "y", "z"]
    np.testing.assert_allclose(np.degrees(ds["deflection"].values), [-25, -15, -5, 0, 5, 15, 25])
    units = {"V": "m/s", "alpha": "rad", "beta": "rad", "throttle": "1"}
    for regime in ("low", "high"):
        for axis, unit in units.items():
            assert ds[f"{axis}_{regime}"].attrs["units"] == unit
        assert ds[f"force_viscous_{regime}"].attrs["units"] == "N"
        assert ds[f"moment_viscous_{regime}"].attrs["units"] == "N m"
        assert ds[f"prop_rpm_{regime}"].attrs["units"] == "rev/min"
    assert ds["beta_high"].attrs["mirrored_beta"] == 1
    assert ds["beta_low"].attrs["mirrored_beta"] == 0
    assert ds["V_high"].values[0] == ds["V_low"].values[-1] == pytest.approx(70 * FT)
    assert np.all(ds["solved_low"].values == 1)
    beta = ds["beta_high"].values
    np.testing.assert_array_equal(ds["solved_high"].values.any(axis=(0, 1, 3)), beta >= 0)
    assert np.all(ds["control_dforce_low"].sel(deflection=0.0).values == 0.0)
    assert np.all(ds["prop_rpm_low"].values > 0.0)


def _node_values(ds, regime: str, node: dict) -> dict:
    sel = {f"{k}_{regime}": v for k, v in node.items()}
    return {k: ds[f"{k}_{regime}"].isel(sel).values
            for k in ("force_viscous", "moment_viscous", "force_inviscid", "moment_inviscid",
                      "rate_dforce", "rate_dmoment", "control_dforce", "control_dmoment",
                      "prop_force", "prop_moment", "prop_rpm", "prop_power")}


def _fresh_values(twing, ds, regime: str, node: dict) -> dict:
    axes = [float(ds[f"{k}_{regime}"].values[node[k]]) for k in ("V", "alpha", "beta",
                                                                   "throttle")]
    env = aero_cache.load_envelope("test").envelope
    r = solve_condition(twing.aero, FlightCondition(*axes), CaseSettings(
        grid="coarse", deflections_rad=env.deflections_rad))
    der = r.derivatives()
    inc = r.control_increments()
    nonzero = ds["deflection"].values != 0.0
    out = {"force_viscous": r.viscous_force_N[0], "moment_viscous": r.viscous_moment_Nm[0],
           "force_inviscid": r.inviscid_force_N[0], "moment_inviscid": r.inviscid_moment_Nm[0],
           "rate_dforce": np.array([der[c]["force_body"] for c in ("p", "q", "r",
                                                                    "throttle_diff")]),
           "rate_dmoment": np.array([der[c]["moment_body"] for c in ("p", "q", "r",
                                                                      "throttle_diff")])}
    for key, what in (("control_dforce", "force_body_N"), ("control_dmoment", "moment_body_Nm")):
        per = np.zeros((len(inc), nonzero.size, 3))
        per[:, nonzero] = [inc[c][what] for c in twing.surface_names]
        out[key] = per
    sols = r.strips["propellers"]
    out |= {"prop_force": [s.force_body_N[0] for s in sols],
            "prop_moment": [s.moment_body_Nm[0] for s in sols],
            "prop_rpm": [s.rpm[0] for s in sols], "prop_power": [s.power_W[0] for s in sols]}
    return out


def _assert_close(got: dict, want: dict, rtol: float = 1e-9, skip=()) -> None:
    for key, value in want.items():
        if key in skip:
            continue
        value = np.asarray(value, dtype=float)
        scale = float(np.max(np.abs(value))) or 1.0
        np.testing.assert_allclose(got[key], value, rtol=rtol, atol=rtol * scale, err_msg=key)


@pytest.mark.parametrize("regime, node", [
    ("low", {"V": 2, "alpha": 3, "beta": 2, "throttle": 1}),   # 30 ft/s, 45 deg, 90 deg, 0.57
    ("low", {"V": 0, "alpha": 4, "beta": 0, "throttle": 2}),   # -10 ft/s, 90 deg, -90 deg, 1
    ("high", {"V": 1, "alpha": 1, "beta": 2, "throttle": 1}),  # 190 ft/s, 10 deg, 30 deg, 1
])
def test_stored_values_equal_a_fresh_solution(test_ds, twing, regime, node):
    _assert_close(_node_values(test_ds, regime, node), _fresh_values(twing, test_ds, regime,
                                                                      node))


def _swap(name: str) -> str:
    return name.replace("port", "@").replace("starboard", "port").replace("@", "starboard")


def test_high_regime_negative_beta_mirrors_positive_beta(test_ds):
    ds = test_ds
    beta = ds["beta_high"].values
    assert beta[0] == -beta[2] and beta[2] > 0
    neg, pos = ds.isel(beta_high=0), ds.isel(beta_high=2)
    f, m = np.array([1.0, -1.0, 1.0]), np.array([-1.0, 1.0, -1.0])
    for kind in ("viscous", "inviscid"):
        np.testing.assert_array_equal(neg[f"force_{kind}_high"], pos[f"force_{kind}_high"] * f)
        np.testing.assert_array_equal(neg[f"moment_{kind}_high"],
                                      pos[f"moment_{kind}_high"] * m)
    parity = xr.DataArray([-1.0, 1.0, -1.0, -1.0], dims="rate_case")  # p, q, r, throttle_diff
    np.testing.assert_array_equal(neg["rate_dforce_high"], pos["rate_dforce_high"] * parity * f)
    np.testing.assert_array_equal(neg["rate_dmoment_high"],
                                  pos["rate_dmoment_high"] * parity * m)
    for c in ds["control"].values:  # partners by name; rudders (TE to port) flip the sign
        src = pos.sel(control=_swap(str(c)))
        if "rudder" in str(c):
            src = src.isel(deflection=slice(None, None, -1))
        np.testing.assert_array_equal(neg["control_dforce_high"].sel(control=c).values,
                                      src["control_dforce_high"].values * f)
        np.testing.assert_array_equal(neg["control_dmoment_high"].sel(control=c).values,
                                      src["control_dmoment_high"].values * m)
    for p in ds["propeller"].values:
        src = pos.sel(propeller=_swap(str(p)))
        np.testing.assert_array_equal(neg["prop_force_high"].sel(propeller=p).values,
                                      src["prop_force_high"].values * f)
        np.testing.assert_array_equal(neg["prop_moment_high"].sel(propeller=p).values,
                                      src["prop_moment_high"].values * m)
        for key in ("prop_rpm_high", "prop_power_high"):
            np.testing.assert_array_equal(neg[key].sel(propeller=p).values, src[key].values)


def test_mirrored_values_equal_a_fresh_solution_at_negative_beta(test_ds, twing):
    node = {"V": 0, "alpha": 2, "beta": 0, "throttle": 1}  # 70 ft/s, 30 deg, -30 deg, 1
    got = _node_values(test_ds, "high", node)
    want = _fresh_values(twing, test_ds, "high", node)
    _assert_close(got, want, skip=("rate_dforce", "rate_dmoment"))
    # q mirrors exactly; p and r are forward differences, which the mirror turns into
    # backward ones: equal to O(step). (throttle_diff is not compared: at throttle 0 and 1
    # solve_condition clips one engine's perturbation, so its difference is one-sided.)
    _assert_close({"q": got["rate_dmoment"][1]}, {"q": want["rate_dmoment"][1]})
    _assert_close({"q": got["rate_dforce"][1]}, {"q": want["rate_dforce"][1]})
    for i in (0, 2):
        scale = np.max(np.abs(want["rate_dmoment"][i]))
        np.testing.assert_allclose(got["rate_dmoment"][i], want["rate_dmoment"][i],
                                   atol=0.1 * scale)


def test_mirror_map_pairs_and_refuses_an_asymmetric_vehicle(twing):
    m = mirror_map(twing.aero)
    names = twing.surface_names
    assert [names[i] for i in m.control] == [_swap(n) for n in names]
    assert m.control_sign == (1.0, 1.0, -1.0, -1.0)
    assert m.propeller == (1, 0)
    import dataclasses

    one_prop = dataclasses.replace(twing.aero, propellers=twing.aero.propellers[:1])
    with pytest.raises(ValueError, match="no mirror partner"):
        mirror_map(one_prop)


# --------------------------------------------------------------------------- building
def test_two_builds_are_identical(tiny, reference, tmp_path):
    """An API build (2 worker processes) equals the CLI build bit for bit: no clock, no
    dependence on the order in which the workers finish."""
    out = aero_cache.build("twing", tmp_path / "again.nc", grid="coarse", envelope=tiny,
                           workers=2, chunk_size=8, progress=False)
    assert open_database(out).identical(open_database(reference))
    assert _sha(out) == _sha(reference)
    assert not (tmp_path / "again.nc.work").exists()


def test_thread_pool_executor(tiny, reference, tmp_path):
    """Any concurrent.futures.Executor: a thread pool in this process (its BLAS threads round
    the last bits differently, hence the tolerance)."""
    with ThreadPoolExecutor(2) as pool:
        out = aero_cache.build("twing", tmp_path / "threads.nc", grid="coarse", envelope=tiny,
                               executor=pool, progress=False)
    a, b = open_database(out), open_database(reference)
    assert a.attrs == b.attrs and a.sizes == b.sizes
    for v in b.data_vars:
        np.testing.assert_allclose(a[v].values, b[v].values, rtol=1e-9,
                                   atol=1e-9 * float(np.abs(b[v].values).max()), err_msg=v)


def test_the_build_says_when_its_workers_compile(monkeypatch):
    """Before its progress bar stands still for the workers' first compile, the build says
    so, exactly when numba's cache lacks one of the kernels they compile (``compile_pending``:
    tests/twing_sim/sim/test_compile_notice.py)."""
    from aero import database as D

    said: list[str] = []
    monkeypatch.setattr(D, "compile_pending", lambda k: k is D.panel.projected_influence)
    assert D.compile_notice(said.append)
    assert said == [f"compiling the solver kernels in the workers (first run only, "
                    f"~{D.WORKER_COMPILE_S} s before the first conditions are done)"]
    monkeypatch.setattr(D, "compile_pending", lambda k: False)
    assert not D.compile_notice(said.append)
    assert len(said) == 1


def test_warm_up_parts_are_the_kernels_the_cache_lacks(monkeypatch, twing):
    """A local build compiles the kernels its cache lacks first (``warm_up``: the
    blade-element kernel and the panel influence kernel, one part a process), and nothing
    where the cache has them; an unknown part is refused by name."""
    from aero import database as D

    monkeypatch.setattr(D, "compile_pending", lambda k: True)
    assert D.warm_up_parts() == ("propeller", "panel")
    monkeypatch.setattr(D, "compile_pending", lambda k: k is D.panel.projected_influence)
    assert D.warm_up_parts() == ("panel",)
    monkeypatch.setattr(D, "compile_pending", lambda k: False)
    assert D.warm_up_parts() == ()
    settings = CaseSettings(grid="coarse")
    job = D.Job("warm-up-test", twing.aero, settings, D.deflection_axis(twing.aero, settings))
    with pytest.raises(ValueError, match="unknown part 'wing'; expected one of propeller, panel"):
        D.warm_up("wing", job)
    assert D.warm_up("panel", job) == "panel"  # compiled or loaded: the same kernel


def test_a_build_in_a_fresh_numba_cache_equals_one_in_a_warm_cache(tiny, reference, tmp_path):
    """Bit for bit: a fresh install's first build (its kernels compiled first, in processes
    of their own: ``aero.database.warm_up``) and every later one. Until 2026-12-22 the panel
    influence kernel gave other last bits compiled in a worker than loaded from numba's cache
    (1e-16 .. 1e-14 of a load: tests/aero/test_panel_kernel.py)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    said = []
    for run in ("cold", "warm"):
        done = subprocess.run(_build_cli(tiny, tmp_path / f"{run}.nc"), capture_output=True,
                              text=True, timeout=600, env=env)
        assert done.returncode == 0, done.stderr
        said.append("compiling the solver kernels" in done.stderr)
    assert said == [True, False]
    assert _sha(tmp_path / "cold.nc") == _sha(tmp_path / "warm.nc") == _sha(reference)


def test_dask_build_is_identical(tiny, reference, tmp_path):
    """``aero build --dask ADDRESS`` on a local two-worker cluster (worker processes, one
    thread each, as ``dask worker --nthreads 1`` on other hosts) writes the bytes of the local
    build: each task runs one numba and one BLAS thread in whichever worker runs it."""
    distributed = pytest.importorskip("distributed", reason="the dask extra (in dev)")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, worker_dashboard_address=None,
                                  ) as cluster:
        out = tmp_path / "dask.nc"
        code, stdout, err = _run(["aero", "build", "--vehicle", "twing", "--grid", "coarse",
                                  "--envelope", str(tiny), "--chunk", "4", "--out", str(out),
                                  "--dask", cluster.scheduler_address])
    assert code == 0, err
    assert stdout.strip() == str(out)
    assert "executor" in err  # the dask client's executor ran it, not a local pool
    assert open_database(out).identical(open_database(reference))
    assert _sha(out) == _sha(reference)


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find the workers")
# SIGKILL (nothing runs on the way out) in the default run; SIGTERM (the clean interrupt) in
# make test-slow: each variant spawns three build processes (~10-45 s)
@pytest.mark.parametrize("sig", [pytest.param(signal.SIGTERM, marks=pytest.mark.slow),
                                 signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_killed_build_resumes_to_the_same_data(tiny, reference, tmp_path, sig):
    out = tmp_path / "killed.nc"
    work = tmp_path / "killed.nc.work"
    proc = subprocess.Popen(_build_cli(tiny, out), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(work.glob("chunk_*.npz")):
        assert proc.poll() is None, proc.communicate()[1]
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.005)
    workers = _children(proc.pid)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    if sig == signal.SIGTERM:
        assert proc.returncode == 130 and "--resume" in err, err
    else:
        assert proc.returncode == -signal.SIGKILL
    assert not out.exists()  # nothing half-written
    kept = len(list(work.glob("chunk_*.npz")))
    assert 1 <= kept < 8
    deadline = time.monotonic() + 15  # the workers notice that their parent died
    while [w for w in workers if _alive(w)] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [w for w in workers if _alive(w)], "workers left behind"
    # without --resume the checkpoints are not overwritten
    again = subprocess.run(_build_cli(tiny, out), capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and "--resume" in again.stderr
    done = subprocess.run(_build_cli(tiny, out, "--resume"), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    # 26 conditions in chunks of 4 (the last of 2): V = 0 is one condition per throttle
    resumed = re.search(r"resuming: (\d+) of 26 conditions", done.stderr)
    assert resumed and int(resumed[1]) in (4 * kept, 4 * kept - 2), done.stderr
    assert open_database(out).identical(open_database(reference))
    assert _sha(out) == _sha(reference)
    assert not work.exists()


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_resume_refuses_checkpoints_of_another_build(tiny, tmp_path):
    work = tmp_path / "other.nc.work"
    work.mkdir()
    (work / "manifest.json").write_text(json.dumps({"format": "twing-sim-aero-db-checkpoint",
                                                    "key": "x", "chunk_size": 4}))
    (work / "chunk_00000.npz").write_bytes(b"")
    with pytest.raises(DatabaseError, match="another build"):
        aero_cache.build("twing", tmp_path / "other.nc", grid="coarse", envelope=tiny,
                         resume=True, progress=False)


# --------------------------------------------------------------------------- bad files
def test_damaged_and_foreign_files_are_refused(reference, tmp_path):
    truncated = tmp_path / "truncated.nc"
    data = reference.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    garbage = tmp_path / "garbage.nc"
    garbage.write_bytes(os.urandom(4096))
    foreign = tmp_path / "foreign.nc"
    xr.Dataset({"t": ("x", np.arange(3.0))}, attrs={"title": "not ours"}).to_netcdf(
        foreign, engine="h5netcdf")
    gutted = tmp_path / "gutted.nc"
    open_database(reference).drop_vars("force_viscous_low").to_netcdf(gutted,
                                                                      engine="h5netcdf")
    cases = {truncated: "cannot be read", garbage: "cannot be read",
             foreign: "not a twing-sim aero database", gutted: "force_viscous_low",
             tmp_path / "missing.nc": "no such database file"}
    for path, words in cases.items():
        for read in (open_database, check_database):  # with xarray and without
            with pytest.raises(DatabaseError, match=words) as info:
                read(path)
            assert str(path) in str(info.value)
        code, out, err = _run(["aero", "info", str(path), "--json"])
        assert code == 2 and out == "" and words in err and len(err.splitlines()) == 1


def test_info_json(reference):
    code, out, err = _run(["aero", "info", str(reference), "--json"])
    assert code == 0, err
    doc = json.loads(out)
    assert doc["conditions"] == 26  # 32 nodes, V = 0 one condition per throttle (8 -> 2)
    assert set(doc["axes"]) == {f"{a}_{r}" for a in ("V", "alpha", "beta", "throttle")
                                for r in ("low", "high")}
    for axis in doc["axes"].values():
        assert set(axis) == {"min", "max", "n", "unit"}
    assert doc["axes"]["beta_high"] == {"min": -20.0, "max": 20.0, "n": 3, "unit": "deg"}
    assert doc["axes"]["V_low"]["unit"] == "m/s"
    for attr in SCHEMA_ATTRS:
        assert attr in doc, attr
    code, out, _ = _run(["aero", "info", str(reference)])
    assert code == 0 and "26 solved conditions" in out


# --------------------------------------------------------------------------- model forms
def test_the_papers_form_is_a_database_of_its_own(reference, tiny, tmp_path, twing):
    """``aero build --model paper``: the same conditions solved with the paper's form of the
    solver (no blade-polar or disc-upwash corrections) give other loads, the file says which
    form made it, and the cache keeps it apart from the default form's file."""
    out = tmp_path / "paper.nc"
    done = subprocess.run(_build_cli(tiny, out, "--model", "paper"), capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "model paper" in done.stderr
    paper, default = open_database(out), open_database(reference)
    assert paper.attrs["solver_model"] == "paper"
    assert default.attrs["solver_model"] == "default"
    assert json.loads(paper.attrs["case_settings"])["model"] == "paper"
    for regime in ("low", "high"):
        for axis in ("V", "alpha", "beta", "throttle"):
            np.testing.assert_array_equal(paper[f"{axis}_{regime}"], default[f"{axis}_{regime}"])
    # powered conditions: the propellers' loads differ between the forms
    thrust_p, thrust_d = (np.linalg.norm(ds["prop_force_low"].values, axis=-1)
                          for ds in (paper, default))
    powered = np.abs(thrust_d) > 1.0
    assert powered.any()
    assert np.abs(thrust_p - thrust_d)[powered].max() > 0.01 * np.abs(thrust_d).max()
    code, text, err = _run(["aero", "info", str(out), "--json"])
    assert code == 0, err
    doc = json.loads(text)
    assert doc["solver_model"] == "paper"
    assert doc["cache_key"] == aero_cache.cache_key(twing, "coarse", tiny, model="paper")
    assert doc["cache_key"] != aero_cache.cache_key(twing, "coarse", tiny)
    code, text, _ = _run(["aero", "info", str(out)])
    assert code == 0 and "(model paper)" in text


def test_an_unknown_model_is_refused_before_any_solve(tiny, tmp_path, twing):
    env = aero_cache.load_envelope(tiny).envelope
    with pytest.raises(ValueError, match="'default', 'paper'"):
        build_database(twing.aero, env, tmp_path / "x.nc", grid="coarse", model="tuned",
                       progress=False)
    assert not (tmp_path / "x.nc").exists() and not (tmp_path / "x.nc.work").exists()
    code, _, err = _run(["aero", "build", "--vehicle", "twing", "--model", "tuned",
                         "--out", str(tmp_path / "y.nc")])
    assert code == 2 and "--model: invalid choice: 'tuned'" in err and "'paper'" in err


# --------------------------------------------------------------------------- scheduling
def test_solve_order_groups_conditions_that_share_a_rotor_problem(twing):
    """The solve order is a permutation that keeps together the conditions with the same
    throttle and rotor inflow (axial, in-plane): alpha -> -alpha and beta -> -beta (every
    alpha at beta = 90 deg and every alpha and beta at V = 0 are one condition already);
    tasks cover every condition once, within their chunks, cut at group boundaries where a
    group fits."""
    from aero.database import _tasks, solve_order

    p = plan(aero_cache.load_envelope("default").envelope)
    order, group = solve_order(twing.aero, p.conditions)
    assert np.array_equal(np.sort(order), np.arange(len(p.conditions)))
    assert np.all(np.diff(group) >= 0)
    c = p.conditions[order]
    first = {tuple(np.round(row, 9)): g for row, g in zip(c, group, strict=True)}
    v, a, b = 20 * FT, np.radians(30.0), np.radians(60.0)
    assert first[tuple(np.round([v, a, b, 0.8], 9))] == first[tuple(np.round([v, -a, -b, 0.8],
                                                                             9))]
    assert first[tuple(np.round([v, a, b, 0.8], 9))] != first[tuple(np.round([v, a, b, 1.0],
                                                                             9))]
    still = group[c[:, 0] == 0.0]  # V = 0: one condition per throttle (``same_flow``)
    assert still.size == 5 and np.unique(still).size == 5
    chunks = [range(s, min(len(c), s + 64)) for s in range(0, len(c), 64)]
    tasks = _tasks(chunks, group, 12, {1})
    covered = np.concatenate([np.arange(s, e) for _, s, e in tasks])
    assert np.array_equal(covered, np.r_[0:64, 128:len(c)])
    assert all(chunks[k].start <= s < e <= chunks[k].stop and e - s <= 12 for k, s, e in tasks)
    size = np.bincount(group)
    for k, s, _ in tasks:  # a group is cut only where it does not fit in one task or chunk
        if s != chunks[k].start and group[s] == group[s - 1]:
            g = group[s]
            inside = (group == g)[chunks[k].start:chunks[k].stop]
            assert size[g] > 12 or inside.sum() < size[g]


# --------------------------------------------------------------------------- envelopes, cache
def test_default_envelope_is_table_4_extended_to_idle():
    env = aero_cache.load_envelope("default").envelope
    low, high = env.low, env.high
    assert np.array(low.airspeed_mps)[[0, -1]] / FT == pytest.approx([-10.0, 70.0])
    assert np.degrees(low.alpha_rad)[[0, -1]] == pytest.approx([-90.0, 90.0])
    assert np.degrees(low.beta_rad)[[0, -1]] == pytest.approx([-90.0, 90.0])
    assert low.throttle[:2] == (0.0, 0.35) and low.throttle[-1] == 1.0
    assert np.array(high.airspeed_mps)[[0, -1]] / FT == pytest.approx([70.0, 190.0])
    assert np.degrees(high.alpha_rad)[[0, -1]] == pytest.approx([-10.0, 30.0])
    assert np.degrees(high.beta_axis())[[0, -1]] == pytest.approx([-30.0, 30.0])
    assert high.mirror_beta and high.throttle[:2] == (0.0, 0.15) and high.throttle[-1] == 1.0
    p = plan(env)
    assert p.regimes["low"].shape == (9, 13, 7, 5) and p.regimes["high"].shape == (5, 9, 7, 5)
    # 4095 + 900 nodes, 12 shared at 70 ft/s (the paper solved ~4300); one condition per
    # throttle at V = 0 (455 nodes -> 5) and per V, side and throttle at beta = +-90 deg
    # (8 x 2 x 13 x 5 = 1040 nodes -> 80)
    assert len(p.conditions) == 4095 + 900 - 12 - (455 - 5) - (1040 - 80) == 3573


def test_plan_solves_each_flow_once():
    """``same_flow``: at V = 0 the air does not move, at beta = +-90 deg it moves along y
    whatever alpha; those nodes share one condition (alpha = 0, and beta = 0 at V = 0),
    every other node has its own."""
    from aero.envelope import same_flow

    assert same_flow(0.0, 0.3, -0.2) == (0.0, 0.0, 0.0)
    assert same_flow(-3.0, 0.3, -np.pi / 2) == (-3.0, 0.0, -np.pi / 2)
    assert same_flow(5.0, 0.3, np.radians(90.0)) == (5.0, 0.0, np.radians(90.0))
    assert same_flow(5.0, 0.3, 1.5) == (5.0, 0.3, 1.5)
    p = plan(aero_cache.load_envelope("default").envelope)
    low = p.regimes["low"]
    index = low.index
    v0 = np.flatnonzero(low.airspeed_mps == 0.0)[0]
    side = np.flatnonzero(np.isclose(np.abs(low.beta_rad), np.pi / 2))
    for t in range(index.shape[3]):
        assert np.unique(index[v0, :, :, t]).size == 1
        for v in set(range(index.shape[0])) - {v0}:
            for b in side:
                assert np.unique(index[v, :, b, t]).size == 1
    assert np.array_equal(p.conditions[index[v0, 0, 0, :], :3], np.zeros((5, 3)))
    rest = np.ones(index.shape, bool)
    rest[v0] = False
    rest[:, :, side] = False
    assert np.unique(index[rest]).size == rest.sum()  # every other low node: its own
    high = p.regimes["high"]  # the mirror, nothing else, shares high-speed nodes
    assert np.unique(high.index).size == high.index.size - high.mirrored.sum() == 900


def test_nodes_of_one_flow_hold_the_same_values(test_ds):
    """In the built file: every alpha and beta at V = 0 and every alpha at beta = +-90 deg
    hold one condition's loads, bit for bit."""
    v = test_ds["V_low"].values
    beta = test_ds["beta_low"].values
    for name in ("force_viscous", "rate_dmoment", "control_dforce", "prop_rpm"):
        x = test_ds[f"{name}_low"].transpose("V_low", "alpha_low", "beta_low", "throttle_low",
                                             ...).values
        still = x[v == 0.0][0]
        assert np.all(still == still[:1, :1])
        for b in np.flatnonzero(np.isclose(np.abs(beta), np.pi / 2)):
            side = x[v != 0.0][:, :, b]
            assert np.all(side == side[:, :1])


@pytest.mark.parametrize("old, new, words", [
    ("alpha_deg = [0.0, 90.0]", "alpha_deg = { min = -100.0, max = 90.0, n = 5 }",
     "low.alpha_deg.min = -100.0: out of range; allowed: a number in [-90, 90]"),
    ("throttle = [0.0, 0.6]", "thrtle = [0.0, 0.6]", "did you mean 'throttle'"),
    ("throttle = [0.0, 0.6]", "throttle = [0.0, 1.5]", "low.throttle[1] = 1.5: out of range"),
    ("alpha_deg = [0.0, 90.0]", "alpha_deg = [10.0, 0.0]",
     "low.alpha_deg[1] = 0.0: not strictly increasing"),
    ("V_mps = [0.0, 21.336]", "V_fps = [0.0, 70.0]\nV_mps = [0.0, 21.336]",
     "airspeed given twice"),
])
def test_envelope_errors_name_file_key_value_and_range(tmp_path, old, new, words):
    path = tmp_path / "bad.toml"
    path.write_text(TINY.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        aero_cache.load_envelope(path)
    assert str(path) in str(info.value) and words in str(info.value)


def test_envelope_regimes_must_join_and_mirror_needs_positive_beta(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(TINY.replace("V_mps = [21.336, 40.0]", "V_mps = [25.0, 40.0]"))
    with pytest.raises(ConfigError, match=r"high.V_mps = \[25.0, 40.0\].*regimes do not join"):
        aero_cache.load_envelope(path)
    path.write_text(TINY.replace("beta_deg = [0.0, 20.0]", "beta_deg = [-5.0, 20.0]"))
    with pytest.raises(ConfigError, match=r"high.beta_deg\[0\] = -5.0: out of range"):
        aero_cache.load_envelope(path)


def test_cache_path_is_keyed_and_overridable(monkeypatch, tmp_path, twing):
    monkeypatch.setenv("TWING_SIM_CACHE_DIR", str(tmp_path))
    assert aero_cache.cache_dir() == tmp_path
    a = aero_cache.database_path(twing, "coarse", "test")
    assert a.parent == tmp_path and a.suffix == ".nc"
    assert aero_cache.database_path(twing, "18x3", "test") == a
    assert aero_cache.database_path(twing, "medium", "test") != a
    assert aero_cache.database_path(twing, "coarse", "default") != a
    assert aero_cache.database_path("twing-nofins", "coarse", "test") != a


def test_load_or_build_uses_the_cache(monkeypatch, tmp_path, reference, tiny, capsys):
    monkeypatch.setenv("TWING_SIM_CACHE_DIR", str(tmp_path))
    target = aero_cache.database_path("twing", "coarse", tiny)
    shutil.copyfile(reference, target)  # a cached file is loaded, not rebuilt
    assert aero_cache.load_or_build("twing", grid="coarse", envelope=tiny) == target
    assert "building" not in capsys.readouterr().err
    code, out, err = _run(["aero", "build", "--vehicle", "twing", "--grid", "coarse",
                           "--envelope", str(tiny)])
    assert code == 0 and out.strip() == str(target) and "up to date" in err
