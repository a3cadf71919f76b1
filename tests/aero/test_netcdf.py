"""``aero.netcdf``: the database files read without xarray give what xarray reads (the
reference reader here: ``xarray.open_dataset`` with its default CF decoding)."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
import xarray as xr

import aero.netcdf as netcdf
from aero.netcdf import StoredFile, read_netcdf


def _dataset() -> xr.Dataset:
    """Every kind of content the database writer stores (aero.database.assemble): float
    variables with the default NaN fill and NaN values, one with another fill value, int8,
    string coordinates, a non-dimension coordinate, attributes of several types."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(3, 4, 2))
    a[1, 2, 0] = np.nan
    ds = xr.Dataset(
        {"loads": (("case", "V", "axis"), a, {"units": "N"}),
         "filled": (("V",), np.array([1.0, -999.0, 3.0, 4.0])),
         "solved": (("V",), np.array([1, 0, 1, 1], dtype=np.int8), {"units": "1"})},
        coords={"case": ("case", ["p", "q", "r"]), "V": ("V", np.linspace(0.0, 3.0, 4),
                                                        {"units": "m/s"}),
                "axis": ("axis", ["x", "y"]),
                "case_scale": ("case", [1.0, 2.0, 3.0], {"units": "1"})},
        attrs={"format": "twing-sim-aero-db", "format_version": 1, "density_kgpm3": 1.225,
               "mirrored": np.int64(0), "text": "a\nb"})
    ds["filled"].encoding["_FillValue"] = -999.0
    return ds


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    path = tmp_path_factory.mktemp("nc") / "file.nc"
    _dataset().to_netcdf(path, engine="h5netcdf")
    return path


def _assert_reads_as_xarray(path, ours: StoredFile) -> None:
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ref = StoredFile.from_dataset(ds.load())
    assert ours.variables.keys() == ref.variables.keys()
    for name, var in ours.variables.items():
        want = ref[name]
        assert var.dims == want.dims, name
        assert var.dtype == want.dtype, name
        assert np.array_equal(var.values, want.values, equal_nan=var.dtype.kind == "f"), name
        assert dict(var.attrs) == dict(want.attrs), name
    assert ours.coords == ref.coords
    assert {k: (type(v), v) for k, v in ours.attrs.items()} == \
        {k: (type(v), v) for k, v in ref.attrs.items()}


def test_reads_what_xarray_reads(written, monkeypatch):
    # h5netcdf's dimension lookup is not what reads this file: the netCDF-4 dimension ids do
    monkeypatch.setattr(netcdf, "_read_h5netcdf", lambda path: pytest.fail("h5netcdf path"))
    ours = read_netcdf(written)
    _assert_reads_as_xarray(written, ours)
    assert ours.coords == {"case_scale"}
    assert set(ours.data_vars) == {"loads", "filled", "solved"}
    assert np.isnan(ours["filled"].values[1]) and np.isnan(ours["loads"].values[1, 2, 0])
    assert list(ours["case"].values) == ["p", "q", "r"]


def test_ordered_is_xarrays_selection_and_transpose(written):
    ours = read_netcdf(written)["loads"]
    with xr.open_dataset(written, engine="h5netcdf") as ds:
        want = ds["loads"].sel(case=["r", "p"]).transpose("axis", "case", "V").values
    got = ours.ordered(("axis", "case", "V"), {"case": [2, 0]})
    assert np.array_equal(got, want, equal_nan=True)
    with pytest.raises(ValueError, match="reordering"):
        ours.ordered(("axis", "V"))


def test_unsupported_encodings_are_refused(tmp_path):
    path = tmp_path / "packed.nc"
    ds = xr.Dataset({"packed": (("x",), np.array([0.5, 1.5]))})
    ds["packed"].encoding.update(dtype="int16", scale_factor=0.5, _FillValue=-1)
    ds.to_netcdf(path, engine="h5netcdf")
    with pytest.raises(ValueError, match="packed.*scale_factor"):
        read_netcdf(path)
    masked = tmp_path / "masked.nc"
    ds = xr.Dataset({"count": (("x",), np.array([1, 2], dtype=np.int16))})
    ds["count"].encoding["_FillValue"] = 2
    ds.to_netcdf(masked, engine="h5netcdf")
    with pytest.raises(ValueError, match="count.*integer"):
        read_netcdf(masked)


def _without_dimension_ids(src, dst, variable):
    """A copy of the file ``src`` whose ``variable`` lacks netCDF-4's ``_Netcdf4Coordinates``
    (as netCDF-C writes a variable that does not need it)."""
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        del f[variable].attrs["_Netcdf4Coordinates"]
    return dst


def test_a_file_without_dimension_ids_is_read_through_h5netcdf(written, tmp_path,
                                                                monkeypatch):
    bare = _without_dimension_ids(written, tmp_path / "bare.nc", "loads")
    calls, real = [], netcdf._read_h5netcdf
    monkeypatch.setattr(netcdf, "_read_h5netcdf", lambda path: calls.append(path) or real(path))
    ours = read_netcdf(bare)
    assert calls == [bare]
    _assert_reads_as_xarray(bare, ours)
    assert ours["loads"].dims == ("case", "V", "axis")


def test_a_dimension_without_coordinates_is_not_a_variable(tmp_path, monkeypatch):
    path = tmp_path / "pure.nc"
    ds = xr.Dataset({"samples": (("sample", "axis"), np.arange(6.0).reshape(3, 2))},
                    coords={"axis": ("axis", ["x", "y"])})
    ds.to_netcdf(path, engine="h5netcdf")
    general = netcdf._read_h5netcdf(path)
    monkeypatch.setattr(netcdf, "_read_h5netcdf", lambda path: pytest.fail("h5netcdf path"))
    ours = read_netcdf(path)
    assert set(ours.variables) == {"samples", "axis"} == set(general.variables)
    assert ours["samples"].dims == ("sample", "axis")
    _assert_reads_as_xarray(path, ours)


def test_both_readers_give_a_database_file_alike(database):
    fast, general = read_netcdf(database), netcdf._read_h5netcdf(database)
    assert fast.attrs.keys() == general.attrs.keys() and fast.coords == general.coords
    assert {k: type(v) for k, v in fast.attrs.items()} == \
        {k: type(v) for k, v in general.attrs.items()}
    assert fast.variables.keys() == general.variables.keys()
    for name, var in fast.variables.items():
        want = general[name]
        assert var.dims == want.dims and var.dtype == want.dtype, name
        assert np.array_equal(var.values, want.values, equal_nan=var.dtype.kind == "f"), name
        assert {k: str(v) for k, v in var.attrs.items()} == \
            {k: str(v) for k, v in want.attrs.items()}, name
