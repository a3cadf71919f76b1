"""``twing-sim aero plot``: Figs. 26-28 of the (cached) test database, and the spanwise-load
sheet of ``--condition`` (aero/plotting/span.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aero.cases import CaseSettings, FlightCondition, solve_condition
from aero.plotting.span import spanwise_loads
from twing_sim.cli import main
from twing_sim.database import cache as aero_cache
from twing_sim.vehicle.model import load_vehicle


def test_aero_plot_writes_figs_26_to_28(tmp_path, capsys):
    db = aero_cache.test_database()
    assert main(["aero", "plot", str(db), "--plot", str(tmp_path)]) == 0
    names = ("fig26_body_x_force.png", "fig27_body_z_force.png",
             "fig28_elevon_pitch_derivative.png")
    for name in names:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000
    assert "fig28" in capsys.readouterr().err


def test_aero_plot_refuses_a_foreign_file(tmp_path, capsys):
    bad = tmp_path / "bad.nc"
    bad.write_bytes(b"not a netcdf file")
    assert main(["aero", "plot", str(bad), "--plot", str(tmp_path / "out")]) == 2
    assert "bad.nc" in capsys.readouterr().err


# --------------------------------------------------------------------------- spanwise sheet
def test_spanwise_sheet_integrates_to_the_solutions_lift():
    """The sheet's lines integrate (sum of lift per unit span x strip width) to the solved
    panel forces along the strips' lift directions e_L: exactly c_l,i q A for the inviscid
    line, and c_l,v q A for the viscous one since the viscous extra load of a strip lies
    along e_L, e_D with panel shares summing to one (aero.viscous, step 5): 1e-9 relative
    (rounding). Cruise-like condition with sideslip, so port and starboard differ."""
    vehicle = load_vehicle("twing")
    r = solve_condition(vehicle.aero, FlightCondition(20.0, np.radians(6.0), np.radians(5.0),
                                                      0.5), CaseSettings(grid="coarse"))
    visc, mesh = r.strips["viscous"], r.mesh
    loads = spanwise_loads(mesh, visc, [s.name for s in vehicle.aero.surfaces])
    assert [(ld.surface, ld.side, ld.coordinate) for ld in loads] == [
        ("wing", "", "y"), ("canard", "", "y"), ("fin", "port", "-z"),
        ("fin", "starboard", "-z")]
    panel_lift = {}
    for kind, forces in (("inviscid", r.strips["inviscid_panel_force"][0]),
                         ("viscous", visc.panel_force_N[0])):
        panel_lift[kind] = np.einsum("pc,pc->p", forces, visc.lift_dir[0, mesh.strip])
    covered = np.zeros(mesh.n_strips, bool)
    for ld in loads:
        assert np.all(np.diff(ld.span_m) > 0) and not covered[ld.strips].any()
        covered[ld.strips] = True
        panels = np.isin(mesh.strip, ld.strips)
        for kind, total in (("inviscid", ld.total_inviscid_N), ("viscous", ld.total_viscous_N)):
            want = panel_lift[kind][panels].sum()
            assert total == pytest.approx(want, rel=1e-9, abs=1e-9), (ld.surface, ld.side, kind)
    wing = loads[0]
    assert wing.total_viscous_N > 50.0  # the wing lifts at 6 deg, 20 m/s
    assert abs(wing.total_viscous_N - wing.total_inviscid_N) > 1e-3  # Eq. 6 did something
    fins = [ld for ld in loads if ld.surface == "fin"]
    assert abs(fins[0].total_viscous_N - fins[1].total_viscous_N) > 1e-3  # sideslip
    body = [i for i, s in enumerate(mesh.surfaces) if s.startswith("body")]
    assert not covered[np.isin(mesh.strip_surface, body)].any()  # body plates not drawn


def test_aero_plot_condition_draws_the_spanwise_sheet(tmp_path, capsys):
    db = aero_cache.test_database()
    argv = ["aero", "plot", str(db), "--plot", str(tmp_path), "--condition", "20,6,5,0.5",
            "--condition=-3,80,0,0.57", "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["figures"]) == 5 and len(doc["spanwise"]) == 2
    sheet = doc["spanwise"][0]
    assert sheet["condition"] == {"airspeed_mps": 20.0, "alpha_deg": 6.0, "beta_deg": 5.0,
                                  "throttle": 0.5}
    assert sheet["grid"] == "coarse"
    path = tmp_path / "spanwise_V20_a6_b5_t0.5.png"
    assert sheet["file"] == str(path) and (tmp_path / "spanwise_V-3_a80_b0_t0.57.png").is_file()
    data = path.read_bytes()
    assert data.startswith(b"\x89PNG") and len(data) > 20_000
    # the totals are those of the same condition solved directly on the database's grid
    vehicle = load_vehicle("twing")
    r = solve_condition(vehicle.aero, FlightCondition(20.0, np.radians(6.0), np.radians(5.0),
                                                      0.5), CaseSettings(grid="coarse"))
    loads = spanwise_loads(r.mesh, r.strips["viscous"], [s.name for s in vehicle.aero.surfaces])
    assert [s["lift_viscous_N"] for s in sheet["surfaces"]] == pytest.approx(
        [ld.total_viscous_N for ld in loads], rel=1e-12)


@pytest.mark.parametrize("extra, words", [
    (["--condition", "20,6,5"], "expected 4 numbers"),
    (["--condition", "20,95,0,0.5"], "-90..90"),
    (["--condition", "20,6,0,1.5"], "throttle 1.5"),
    (["--condition", "20,6,0,0.5", "--vehicle", "twing-nofins"], "aero_hash"),
])
def test_aero_plot_condition_errors(tmp_path, capsys, extra, words):
    db = aero_cache.test_database()
    assert main(["aero", "plot", str(db), "--plot", str(tmp_path), *extra]) == 2
    assert words in capsys.readouterr().err
    assert not list(tmp_path.glob("spanwise_*.png"))
