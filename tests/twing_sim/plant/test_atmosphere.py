"""ISA 1976 against the standard table (U.S. Standard Atmosphere 1976, Table I)."""

from __future__ import annotations

import numpy as np
import pytest

from twing_sim.plant.atmosphere import AtmosphereParams, geopotential_altitude, isa


def test_sea_level():
    s = isa(0.0)
    assert s.temperature_K == pytest.approx(288.15, abs=1e-9)
    assert s.pressure_Pa == pytest.approx(101325.0, abs=1e-6)
    assert s.density_kgpm3 == pytest.approx(1.225, abs=1e-4)
    assert s.speed_of_sound_mps == pytest.approx(340.294, abs=1e-3)


@pytest.mark.parametrize(("h", "t", "p", "rho"), [
    (1000.0, 281.65, 89874.6, 1.1117),   # geopotential 1 km
    (5000.0, 255.65, 54019.9, 0.73612),
    (11000.0, 216.65, 22632.1, 0.36392),  # tropopause
    (15000.0, 216.65, 12044.6, 0.19367),
    (20000.0, 216.65, 5474.89, 0.088035),
])
def test_table_values_geopotential(h, t, p, rho):
    s = isa(h)
    assert s.temperature_K == pytest.approx(t, abs=0.005)
    assert s.pressure_Pa == pytest.approx(p, rel=2e-5)
    assert s.density_kgpm3 == pytest.approx(rho, rel=1e-4)


def test_geometric_altitude():
    # 1976 table by geometric altitude, 1000 m: 281.651 K, 8.98763e4 Pa, 1.11166 kg/m^3
    assert geopotential_altitude(1000.0) == pytest.approx(999.843, abs=1e-3)
    s = isa(1000.0, geometric=True)
    assert s.temperature_K == pytest.approx(281.651, abs=1e-3)
    assert s.pressure_Pa == pytest.approx(89876.3, abs=0.1)
    assert s.density_kgpm3 == pytest.approx(1.11166, abs=1e-5)
    s5 = isa(5000.0, geometric=True)  # table: 255.676 K, 5.40482e4 Pa, 0.73643 kg/m^3
    assert (s5.temperature_K, s5.pressure_Pa) == (pytest.approx(255.676, abs=1e-3),
                                                  pytest.approx(54048.2, abs=0.2))
    assert s5.density_kgpm3 == pytest.approx(0.73643, abs=1e-5)
    atm = AtmosphereParams(origin_altitude_m=1000.0)
    assert atm.state(np.array([0.0, 0.0, 0.0])).pressure_Pa == pytest.approx(89876.3, abs=0.1)


def test_batched_monotone_and_clamped():
    h = np.linspace(-1000.0, 25000.0, 260).reshape(13, 20)
    s = isa(h)
    assert s.pressure_Pa.shape == (13, 20)
    p = s.pressure_Pa.ravel()
    inside = h.ravel() <= 20000.0
    assert np.all(np.diff(p[inside]) < 0)
    assert np.all(p[~inside] == isa(20000.0).pressure_Pa)  # clamped above 20 km
    assert np.allclose(s.density_kgpm3 * 287.0531 * s.temperature_K, s.pressure_Pa, rtol=1e-6)
    with pytest.raises(ValueError, match="finite"):
        isa(np.nan)
    with pytest.raises(ValueError, match="origin_altitude_m"):
        AtmosphereParams(origin_altitude_m=30000.0)
