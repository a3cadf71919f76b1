"""aero/plotting/propeller.py and ``twing-sim aero prop --plot DIR``: the paper's Figs. 5, 6, 8, 9
are written as valid PNG files, atomically (no temporary files left), and the module is cheap to
import (matplotlib only when a figure is drawn)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from twing_sim.cli import main

ROOT = Path(__file__).resolve().parents[3]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = ("fig05_thrust_difference_port_propeller.png",
           "fig05_thrust_difference_starboard_propeller.png",
           "fig06_inplane_loads_port_propeller.png",
           "fig06_inplane_loads_starboard_propeller.png",
           "fig08_slipstream_axial.png", "fig09_slipstream_tangential.png")


def _assert_png(path: Path, min_bytes: int = 5000) -> None:
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC), path
    assert len(data) > min_bytes, (path, len(data))


@pytest.fixture(scope="module")
def cruise_sideslip():
    """The starboard propeller in the paper's Figs. 5-6 condition: 120 ft/s, 12 deg sideslip,
    solved with the element loads."""
    from aero.propeller import discretise, flight_condition_velocity, solve
    from twing_sim.vehicle.model import load_vehicle

    v = load_vehicle("twing")
    prop = v.aero.propellers[1]
    model = discretise(prop, n_radial=12, n_azimuth=24)
    vel = flight_condition_velocity([36.58, 30.0], 0.0, np.radians(12.0))
    return solve(model, vel, throttle=0.8, cg_m=v.aero.cg_m, store_elements=True)


def test_plot_option_writes_the_figures(tmp_path, capsys):
    folder = tmp_path / "figs" / "nested"
    code = main(["aero", "prop", "--vehicle", "twing", "--airspeed", "6.096,3", "--alpha", "90",
                 "--throttle", "0.57", "--plot", str(folder), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert out.lstrip().startswith("[")  # still exactly the JSON document on stdout
    for name in FIGURES:
        _assert_png(folder / name)
        assert str(folder / name) in err  # paths reported on stderr
    assert sorted(p.name for p in folder.iterdir()) == sorted(FIGURES)  # no temp files


def test_plot_option_for_a_stand_alone_propeller_without_distance(tmp_path, capsys):
    apc = ROOT / "twing_sim" / "vehicle" / "data" / "apce_17x12.toml"
    code = main(["aero", "prop", "--prop", str(apc), "--rpm", "4000", "--airspeed", "5",
                 "--alpha", "30", "--plot", str(tmp_path)])
    _out, err = capsys.readouterr()
    assert code == 0, err
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["fig05_thrust_difference_apce_17x12.png",
                            "fig06_inplane_loads_apce_17x12.png",
                            "fig08_slipstream_axial.png", "fig09_slipstream_tangential.png"])
    for name in names:
        _assert_png(tmp_path / name)


def test_plot_functions_directly(tmp_path, cruise_sideslip):
    from aero.plotting import propeller as plotting
    from aero.propeller import slipstream_at

    sol = cruise_sideslip
    p5 = plotting.plot_thrust_difference(sol, None, tmp_path / "f5.png", index=1)
    p6 = plotting.plot_inplane_loads(sol, tmp_path / "f6.png")
    prof = slipstream_at(sol, 0.488)
    (p89,) = plotting.plot_slipstream_profiles([prof, None], ["blade element", "disc only"],
                                               tmp_path / "f89.png", solutions=[sol, sol])
    for p in (p5, p6, p89):
        _assert_png(p)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_axial_reference_removes_the_inplane_flow(cruise_sideslip):
    """Fig. 5's reference is axisymmetric and equals the classical annulus solution; the
    azimuthal solution loads the top of the starboard disc in sideslip (paper Sec. II)."""
    from aero.plotting import propeller as plotting
    from aero.propeller import solve_axial

    sol = cruise_sideslip
    ref = plotting.axial_reference_solution(sol)
    assert np.ptp(ref.dT_dr_Npm, axis=2).max() < 1e-9 * np.abs(ref.dT_dr_Npm).max()
    axial = solve_axial(sol.model, sol.axial_inflow_mps, sol.rpm)
    assert ref.thrust_N == pytest.approx(axial.thrust_N, rel=1e-6)
    # top of the disc = body -Z = psi 270 deg (psi from e2 = +Y toward e3 = +Z)
    diff = sol.dT_dr_Npm[0] - ref.dT_dr_Npm[0]
    psi_max = np.degrees(sol.model.psi_rad[np.argmax(diff.sum(axis=0))])
    assert psi_max == pytest.approx(270.0, abs=20.0)


def test_disc_view_orientation():
    """Looking forward along +X with the top (-Z) up: starboard (+Y) on the viewer's right."""
    from aero.plotting.propeller import _view_axes
    from aero.propeller import propeller_frame

    right, up, xlabel, ylabel = _view_axes(propeller_frame((1.0, 0.0, 0.0)))
    assert right == pytest.approx([0.0, 1.0, 0.0]) and up == pytest.approx([0.0, 0.0, -1.0])
    assert "starboard" in xlabel and "up" in ylabel


def test_plots_need_element_loads(tmp_path, cruise_sideslip):
    from aero.plotting import propeller as plotting
    from aero.propeller import solve

    sol = solve(cruise_sideslip.model, np.zeros(3), rpm=3000.0)
    with pytest.raises(ValueError, match="store_elements"):
        plotting.plot_inplane_loads(sol, tmp_path / "x.png")
    assert not list(tmp_path.iterdir())


def test_import_is_cheap():
    code = ("import sys, aero.plotting.propeller; "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported eagerly'")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
