"""U.S. Standard Atmosphere 1976 (= ICAO ISA below 32 km): troposphere and lower stratosphere.

Layers by geopotential altitude H (m):

* troposphere, H <= 11 000 m: T = 288.15 - 0.0065 H (K),
  p = 101 325 (T / 288.15) ** (g0 / (R L)) with L = 0.0065 K/m, g0 / (R L) = 5.255877;
* lower stratosphere, 11 000 m < H <= 20 000 m: T = 216.65 K,
  p = 22 632.06 exp(-g0 (H - 11 000) / (R T)).

rho = p / (R T), speed of sound a = sqrt(gamma R T), with g0 = 9.80665 m/s^2,
R = R* / M0 = 8.31432 / 0.0289644 = 287.0531 J/(kg K) (the 1976 constants) and gamma = 1.4.
Sea level: 288.15 K, 101 325 Pa, 1.2250 kg/m^3, 340.29 m/s.

H is the geopotential altitude; a vehicle's altitude is geometric (z above mean sea level):
:func:`geopotential_altitude` converts, H = r0 z / (r0 + z) with r0 = 6 356 766 m (0.16 m less
at 1 km). Outside -5 000 m <= H <= 20 000 m the kernels clamp H (documented; never NaN).
The NED origin's altitude above mean sea level is :attr:`AtmosphereParams.origin_altitude_m`,
so a vehicle at ``z_ned`` is at geometric altitude ``origin_altitude_m - z_ned``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from aero.kernel_cache import JIT
from twing_sim.database.borrow import INNER

__all__ = [
    "AtmosphereParams", "G0_MPS2", "GAMMA_AIR", "Isa", "R_AIR_JPKGK", "geopotential_altitude",
    "isa", "isa_kernel", "isa_point",
]

G0_MPS2 = 9.80665
R_AIR_JPKGK = 8.31432 / 0.0289644
GAMMA_AIR = 1.4
EARTH_RADIUS_GEOPOTENTIAL_M = 6356766.0
T0_K, P0_PA, LAPSE_KPM = 288.15, 101325.0, 0.0065
H_TROPOPAUSE_M, T_TROPOPAUSE_K = 11000.0, 216.65
H_MIN_M, H_MAX_M = -5000.0, 20000.0
_EXPONENT = G0_MPS2 / (R_AIR_JPKGK * LAPSE_KPM)
P_TROPOPAUSE_PA = P0_PA * (T_TROPOPAUSE_K / T0_K) ** _EXPONENT


class Isa(NamedTuple):
    """ISA state (arrays of the altitude's shape; scalars from the compiled ``isa_point``)."""

    temperature_K: np.ndarray
    pressure_Pa: np.ndarray
    density_kgpm3: np.ndarray
    speed_of_sound_mps: np.ndarray


@dataclass(frozen=True)
class AtmosphereParams:
    """Where the NED origin lies: its geometric altitude above mean sea level (m)."""

    origin_altitude_m: float = 0.0

    def __post_init__(self) -> None:
        if not (H_MIN_M <= self.origin_altitude_m <= H_MAX_M):
            raise ValueError(f"origin_altitude_m = {self.origin_altitude_m!r}: must be within "
                             f"{H_MIN_M:g} .. {H_MAX_M:g} m")

    def state(self, position_ned_m: np.ndarray) -> Isa:
        """ISA at NED positions (..., 3)."""
        z = np.asarray(position_ned_m, dtype=float)[..., 2]
        return isa(self.origin_altitude_m - z, geometric=True)


@numba.njit(**INNER)
def geopotential_altitude_point(h_geometric_m: float) -> float:
    """Geopotential altitude (m) of a geometric altitude (m)."""
    return EARTH_RADIUS_GEOPOTENTIAL_M * h_geometric_m / (EARTH_RADIUS_GEOPOTENTIAL_M
                                                          + h_geometric_m)


@numba.njit(**INNER)
def isa_point(h_geopotential_m: float) -> Isa:
    """``Isa`` of scalars (T K, p Pa, rho kg/m^3, a m/s) at a geopotential altitude, clamped
    to -5..20 km."""
    h = min(max(h_geopotential_m, H_MIN_M), H_MAX_M)
    if h <= H_TROPOPAUSE_M:
        t = T0_K - LAPSE_KPM * h
        p = P0_PA * (t / T0_K) ** _EXPONENT
    else:
        t = T_TROPOPAUSE_K
        p = P_TROPOPAUSE_PA * math.exp(-G0_MPS2 * (h - H_TROPOPAUSE_M)
                                       / (R_AIR_JPKGK * T_TROPOPAUSE_K))
    return Isa(t, p, p / (R_AIR_JPKGK * t), math.sqrt(GAMMA_AIR * R_AIR_JPKGK * t))


@numba.njit(**JIT)
def isa_kernel(h_m: np.ndarray, geometric: bool, out: np.ndarray) -> None:
    """Batched ISA: ``h_m`` (n,) altitudes (geometric when ``geometric``), ``out`` (n, 4) gets
    T, p, rho, a per row."""
    for i in range(h_m.shape[0]):
        h = geopotential_altitude_point(h_m[i]) if geometric else h_m[i]
        t, p, rho, a = isa_point(h)
        out[i, 0] = t
        out[i, 1] = p
        out[i, 2] = rho
        out[i, 3] = a


def geopotential_altitude(h_geometric_m: np.ndarray | float) -> np.ndarray:
    """Geopotential altitude (m) of geometric altitudes (m), any shape."""
    h = np.asarray(h_geometric_m, dtype=float)
    return EARTH_RADIUS_GEOPOTENTIAL_M * h / (EARTH_RADIUS_GEOPOTENTIAL_M + h)


def isa(altitude_m: np.ndarray | float, geometric: bool = False) -> Isa:
    """ISA 1976 at altitudes (m) of any shape: geopotential by default, geometric (above mean
    sea level) with ``geometric=True``. Clamped to -5 .. 20 km geopotential."""
    h = np.asarray(altitude_m, dtype=float)
    if not np.all(np.isfinite(h)):
        raise ValueError("isa: altitude_m must be finite")
    out = np.empty((h.size, 4))
    isa_kernel(np.ascontiguousarray(h.ravel()), bool(geometric), out)
    return Isa(*(out[:, j].reshape(h.shape) for j in range(4)))
