"""Wind: steady wind, 1 - cos discrete gusts and Dryden turbulence (MIL-F-8785C low altitude).

wind_ned(t) = steady + sum of gusts(t) + turbulence(t), in earth NED, m/s (the velocity of the
air; a vehicle's relative air velocity is ``velocity_ned - wind_ned``).

**Steady wind**: a NED vector, or a speed and the direction it blows *from* (meteorological,
degrees from north, clockwise): from 270 deg (west) gives +east.

**Gusts** (MIL-F-8785C 3.7.4, specified in time): v = (V_m / 2)(1 - cos(pi tau / d_m)) for
0 <= tau <= d_m, tau = t - start, d_m = duration / 2 (the spec's gust length d_m travelled at
the vehicle's speed, here a rise time); then the peak V_m for ``hold_s`` (default 0), then the
mirror image back to zero over d_m. ``hold_s = inf`` is the spec's ramp that stays at V_m.
``peak_ned_mps`` is the vector V_m.

**Dryden turbulence**, MIL-F-8785C / MIL-HDBK-1797 low-altitude form, converted to SI
(h in m above the ground; the spec writes h in ft: L_u = h / (0.177 + 0.000823 h)^1.2 ft):

* L_w = h, L_u = L_v = h / (0.177 + 0.0027001 h)^1.2 (0.0027001 = 0.000823 / 0.3048);
* sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.0027001 h)^0.4;
* W20 (wind speed at 6.1 m = 20 ft): light 15 kt = 7.717 m/s, moderate 30 kt = 15.433 m/s,
  severe 45 kt = 23.150 m/s, or any value given;
* shaping filters (unit white noise in, one-sided PSD in rad/s, integral = sigma^2):
  H_u = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s),
  H_v,w = sigma sqrt(L / (pi V)) (1 + sqrt(3) T s) / (1 + T s)^2, with T = L / V.

Discretisation: exact for each step (V and h held over the step). The first-order filter is
u = sigma_u x, x' = e^-k x + sqrt(1 - e^-2k) n with k = dt V / L_u. A second-order filter in
states scaled to unit stationary variance (the Lyapunov solution of the double pole is
diagonal) is z' = A z + G n with A = e^-k [[1 + k, k], [-k, 1 - k]], G G^T = I - A A^T, and
output sigma (z1 + sqrt(3) z2) / 2: the sampled sequence has exactly the Dryden
autocorrelation, its PSD is the Dryden PSD aliased at the step rate. The states have unit
variance whatever V and h, so a changing V or h changes the time scales and sigma(h) at once
without transients; the initial state is drawn from the stationary distribution.

Floors (documented, configurable): the airspeed in L/V is V = max(|v - v_mean_wind|, 1 m/s).
L/V comes from Taylor's frozen-turbulence hypothesis (V >> sigma); in hover it would grow
without bound and the filters would freeze. 1 m/s is about sigma_w of light turbulence (0.77
m/s), the scale below which the hypothesis fails anyway, and it bounds the time scales at
L/(1 m/s): T_u = 23 s, T_w = 3 s at the 3 m floor, of the order of the Eulerian integral
time scales measured near the surface (tens of seconds for u, seconds for w); they grow with L
higher up (T_u = 202 s at 50 m). The altitude is clamped to 3.048 m (10 ft, the lower limit
of the spec's low-altitude model; L_w = h -> 0 would make w white) .. 304.8 m (1000 ft, where
L_u = L_v = L_w = h and sigma_u = sigma_w: the model is isotropic at its top, continuous with
the medium-altitude form; higher altitudes use the 1000 ft values).

Axes: the turbulence is generated in the spec's low-altitude axes, aligned with the mean wind:
u along the horizontal steady wind (towards where it blows; north if it is below 0.1 m/s), v
horizontal 90 deg to its right, w down; then rotated into NED. Rotational (p, q, r) gusts and
a wind-shear profile are not modelled. Random numbers: one stream ``"wind.turbulence"`` per
vehicle (:mod:`twing_sim.plant.random_streams`), one row of 5 normals per step and per reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from aero.kernel_cache import JIT
from twing_sim.database.borrow import INNER, NO_NRT
from twing_sim.plant.arrays import kernel_array
from twing_sim.plant.random_streams import (
    NormalBlocks,
    SeedLike,
    stream_generator,
    vehicle_seed_sequences,
)

__all__ = ["Gust", "W20_MPS", "Wind", "WindKernel", "WindKernelParams", "WindKernelState",
           "WindParams", "dryden_psd", "dryden_scales", "wind_kernel"]

KT = 1852.0 / 3600.0
W20_MPS = {"none": 0.0, "light": 15.0 * KT, "moderate": 30.0 * KT, "severe": 45.0 * KT}
ALTITUDE_CEILING_M = 304.8
_C1 = 0.000823 / 0.3048
_SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True)
class Gust:
    """One 1 - cos gust: ``start_s``, ``duration_s`` (rise + fall), ``peak_ned_mps``, ``hold_s``."""

    start_s: float
    duration_s: float
    peak_ned_mps: tuple[float, float, float]
    hold_s: float = 0.0


class WindKernelParams(NamedTuple):
    """``WindParams`` of N vehicles as ``wind_kernel`` takes them (``WindParams.kernel_args``),
    with the NED z of the ground plane (the turbulence uses the height above it)."""

    steady_ned_mps: np.ndarray  # (N, 3)
    gust_start_s: np.ndarray  # (N, G)
    gust_duration_s: np.ndarray  # (N, G)
    gust_hold_s: np.ndarray  # (N, G)
    gust_peak_ned_mps: np.ndarray  # (N, G, 3)
    w20_mps: np.ndarray  # (N,)
    airspeed_floor_mps: float
    altitude_floor_m: float
    ground_z_ned_m: float


class WindKernelState(NamedTuple):
    """The turbulence state of N vehicles, updated in place by ``wind_kernel``."""

    z: np.ndarray  # (N, 5) unit-variance filter states
    noise: np.ndarray  # (N, 1, rows, >= 5) pre-drawn normals (``NormalBlocks.buffer``)
    cursor: np.ndarray  # (N, 1) int64, the next row of ``noise``
    turbulence_ned_mps: np.ndarray  # (N, 3) turbulence part of the last wind


class WindKernel(NamedTuple):
    """``wind_kernel``'s parameters and state (``Wind.kernel_args``)."""

    params: WindKernelParams
    state: WindKernelState


@dataclass(frozen=True)
class WindParams:
    """Wind of N vehicles (leading axis N): steady (N, 3); gusts (N, G) / (N, G, 3), padded
    with zero-peak gusts; ``w20_mps`` (N,) (0: no turbulence); floors in m/s and m."""

    steady_ned_mps: np.ndarray
    gust_start_s: np.ndarray
    gust_duration_s: np.ndarray
    gust_hold_s: np.ndarray
    gust_peak_ned_mps: np.ndarray
    w20_mps: np.ndarray
    airspeed_floor_mps: float = 1.0
    altitude_floor_m: float = 3.048

    def __post_init__(self) -> None:
        n = self.steady_ned_mps.shape[0]
        g = self.gust_start_s.shape[1] if self.gust_start_s.ndim == 2 else -1
        shapes = {"steady_ned_mps": (n, 3), "gust_start_s": (n, g), "gust_duration_s": (n, g),
                  "gust_hold_s": (n, g), "gust_peak_ned_mps": (n, g, 3), "w20_mps": (n,)}
        for name, shape in shapes.items():
            a = getattr(self, name)
            if a.shape != shape or a.dtype != np.float64:
                raise ValueError(f"WindParams.{name}: shape {a.shape} {a.dtype}, "
                                 f"expected {shape} float64")
        checks = [("steady_ned_mps", np.isfinite(self.steady_ned_mps), "finite"),
                  ("gust_start_s", np.isfinite(self.gust_start_s), "finite"),
                  ("gust_duration_s", self.gust_duration_s > 0, "> 0 s"),
                  ("gust_hold_s", self.gust_hold_s >= 0, ">= 0 s (inf: hold for ever)"),
                  ("gust_peak_ned_mps", np.isfinite(self.gust_peak_ned_mps), "finite"),
                  ("w20_mps", (self.w20_mps >= 0) & np.isfinite(self.w20_mps), ">= 0 m/s")]
        for name, ok, allowed in checks:
            if not np.all(ok):
                bad = getattr(self, name)[~ok].ravel()[0]
                raise ValueError(f"WindParams.{name}: value {bad!r}, must be {allowed}")
        if not (0.1 <= self.airspeed_floor_mps <= 50.0):
            raise ValueError(f"airspeed_floor_mps = {self.airspeed_floor_mps!r}: 0.1 .. 50 m/s")
        if not (0.1 <= self.altitude_floor_m <= ALTITUDE_CEILING_M):
            raise ValueError(f"altitude_floor_m = {self.altitude_floor_m!r}: 0.1 .. 304.8 m")

    @property
    def batch(self) -> int:
        return self.steady_ned_mps.shape[0]

    def kernel_args(self, ground_z_ned_m: float = 0.0) -> WindKernelParams:
        """The ``params`` record of ``wind_kernel`` over a ground plane at ``ground_z_ned_m``;
        its arrays writeable and C-contiguous (``kernel_array``), so that the record's numba
        type is the same for every ``WindParams`` of a batch."""
        return WindKernelParams(*(kernel_array(a) for a in (
            self.steady_ned_mps, self.gust_start_s, self.gust_duration_s, self.gust_hold_s,
            self.gust_peak_ned_mps, self.w20_mps)), float(self.airspeed_floor_mps),
            float(self.altitude_floor_m), float(ground_z_ned_m))

    @classmethod
    def from_config(cls, *, steady_ned_mps: tuple[float, float, float] | None = None,
                    speed_mps: float | None = None, direction_from_deg: float | None = None,
                    gusts: tuple[Gust, ...] | list[Gust] = (), turbulence: str = "none",
                    w20_mps: float | None = None, batch: int = 1,
                    airspeed_floor_mps: float = 1.0,
                    altitude_floor_m: float = 3.048) -> WindParams:
        """The same wind for ``batch`` vehicles. Steady wind: ``steady_ned_mps`` or
        ``speed_mps`` + ``direction_from_deg``; ``turbulence`` one of none / light / moderate /
        severe, or an explicit ``w20_mps``."""
        if steady_ned_mps is not None and (speed_mps is not None
                                           or direction_from_deg is not None):
            raise ValueError("wind: give steady_ned_mps or speed_mps + direction_from_deg")
        if steady_ned_mps is None:
            if (speed_mps is None) != (direction_from_deg is None):
                raise ValueError("wind: speed_mps and direction_from_deg go together")
            if speed_mps is not None and not speed_mps >= 0.0:
                raise ValueError(f"wind.speed_mps = {speed_mps!r}: must be >= 0")
            psi = math.radians(direction_from_deg or 0.0)
            s = speed_mps or 0.0
            steady_ned_mps = (-s * math.cos(psi), -s * math.sin(psi), 0.0)
        if turbulence not in W20_MPS:
            raise ValueError(f"wind.turbulence = {turbulence!r}: one of {', '.join(W20_MPS)}")
        w20 = W20_MPS[turbulence] if w20_mps is None else float(w20_mps)
        gusts = list(gusts)
        g = np.array([[x.start_s, x.duration_s, x.hold_s] for x in gusts]).reshape(-1, 3)
        peaks = np.array([x.peak_ned_mps for x in gusts], dtype=float).reshape(-1, 3)
        return cls(np.tile(np.asarray(steady_ned_mps, dtype=float), (batch, 1)),
                   np.tile(g[:, 0], (batch, 1)), np.tile(g[:, 1], (batch, 1)),
                   np.tile(g[:, 2], (batch, 1)), np.tile(peaks, (batch, 1, 1)),
                   np.full(batch, w20), airspeed_floor_mps, altitude_floor_m)

    @classmethod
    def stack(cls, params: list[WindParams]) -> WindParams:
        """Concatenate along the batch axis (gust lists padded with zero-peak gusts)."""
        g = max(p.gust_start_s.shape[1] for p in params)

        def pad(a: np.ndarray, fill: float) -> np.ndarray:
            width = [(0, 0), (0, g - a.shape[1])] + [(0, 0)] * (a.ndim - 2)
            return np.pad(a, width, constant_values=fill)
        floors = {(p.airspeed_floor_mps, p.altitude_floor_m) for p in params}
        if len(floors) != 1:
            raise ValueError("WindParams.stack: the floors must be the same for all vehicles")
        return cls(np.concatenate([p.steady_ned_mps for p in params]),
                   np.concatenate([pad(p.gust_start_s, 0.0) for p in params]),
                   np.concatenate([pad(p.gust_duration_s, 1.0) for p in params]),
                   np.concatenate([pad(p.gust_hold_s, 0.0) for p in params]),
                   np.concatenate([pad(p.gust_peak_ned_mps, 0.0) for p in params]),
                   np.concatenate([p.w20_mps for p in params]), *floors.pop())


@numba.njit(**INNER)
def _scales(h_m: float, w20: float, floor_m: float) -> tuple[float, float, float, float]:
    """(L_u = L_v, L_w, sigma_u = sigma_v, sigma_w) at height h (clamped)."""
    h = min(max(h_m, floor_m), ALTITUDE_CEILING_M)
    b = 0.177 + _C1 * h
    sigma_w = 0.1 * w20
    return h / b ** 1.2, h, sigma_w / b ** 0.4, sigma_w


@numba.njit(**NO_NRT)
def _second_order(k: float, z: np.ndarray, j: int, n1: float, n2: float) -> None:
    """Advance the unit-variance double-pole state z[j], z[j + 1] by k = dt V / L (exact)."""
    e = math.exp(-k)
    x = 2.0 * k
    a1 = e * ((1.0 + k) * z[j] + k * z[j + 1])
    a2 = e * (-k * z[j] + (1.0 - k) * z[j + 1])
    e2 = e * e
    if x < 0.5:  # q11 = e^-x (e^x - 1 - x - x^2/2): the series avoids the cancellation
        term, s, m = x * x * x / 6.0, 0.0, 4.0
        while term > 1e-17 * s:
            s += term
            term *= x / m
            m += 1.0
        q11 = e2 * s
    else:
        q11 = 1.0 - e2 * (1.0 + x + 0.5 * x * x)
    q12 = 2.0 * k * k * e2
    q22 = -math.expm1(-x) + e2 * (x - 0.5 * x * x)
    g11 = math.sqrt(max(q11, 0.0))
    g21 = q12 / g11 if g11 > 0.0 else 0.0
    g22 = math.sqrt(max(q22 - g21 * g21, 0.0))
    z[j] = a1 + g11 * n1
    z[j + 1] = a2 + g21 * n1 + g22 * n2


@numba.njit(**NO_NRT)
def wind_kernel(t_s: np.ndarray, pos: np.ndarray, vel: np.ndarray, dt_s: float,
                wind: WindKernel, wind_out: np.ndarray) -> int:
    """Wind of N vehicles at their times ``t_s`` (N,) and NED positions / velocities (N, 3)
    into ``wind_out`` (N, 3, NED); then advance the turbulence states ``wind.state.z`` by
    ``dt_s``, reading one row of ``noise`` per vehicle at ``cursor``, and write its
    turbulence part to ``turbulence_ned_mps``. Returns the largest cursor afterwards."""
    pr, st = wind.params, wind.state
    steady, g_start, g_dur, g_hold, g_peak, w20 = pr.steady_ned_mps, pr.gust_start_s, \
        pr.gust_duration_s, pr.gust_hold_s, pr.gust_peak_ned_mps, pr.w20_mps
    v_floor, h_floor, ground_z_ned_m = pr.airspeed_floor_mps, pr.altitude_floor_m, \
        pr.ground_z_ned_m
    z, noise, cursor, turb_out = st.z, st.noise, st.cursor, st.turbulence_ned_mps
    worst = 0
    for i in range(pos.shape[0]):
        m0, m1, m2 = steady[i, 0], steady[i, 1], steady[i, 2]
        t = t_s[i]
        for g in range(g_start.shape[1]):
            tau, d = t - g_start[i, g], 0.5 * g_dur[i, g]
            if tau <= 0.0:
                continue
            if tau < d:
                f = 0.5 * (1.0 - math.cos(math.pi * tau / d))
            elif tau < d + g_hold[i, g]:
                f = 1.0
            elif tau < 2.0 * d + g_hold[i, g]:
                f = 0.5 * (1.0 + math.cos(math.pi * (tau - d - g_hold[i, g]) / d))
            else:
                continue
            m0 += f * g_peak[i, g, 0]
            m1 += f * g_peak[i, g, 1]
            m2 += f * g_peak[i, g, 2]
        lu, lw, su, sw = _scales(ground_z_ned_m - pos[i, 2], w20[i], h_floor)
        u = su * z[i, 0]
        v = 0.5 * su * (z[i, 1] + _SQRT3 * z[i, 2])
        w = 0.5 * sw * (z[i, 3] + _SQRT3 * z[i, 4])
        sh = math.hypot(steady[i, 0], steady[i, 1])
        cn, ce = (steady[i, 0] / sh, steady[i, 1] / sh) if sh > 0.1 else (1.0, 0.0)
        turb_out[i, 0] = cn * u - ce * v
        turb_out[i, 1] = ce * u + cn * v
        turb_out[i, 2] = w
        wind_out[i, 0] = m0 + turb_out[i, 0]
        wind_out[i, 1] = m1 + turb_out[i, 1]
        wind_out[i, 2] = m2 + w
        airspeed = math.sqrt((vel[i, 0] - m0) ** 2 + (vel[i, 1] - m1) ** 2
                             + (vel[i, 2] - m2) ** 2)
        airspeed = max(airspeed, v_floor)
        row = noise[i, 0, cursor[i, 0]]
        cursor[i, 0] += 1
        worst = max(worst, cursor[i, 0])
        ku = dt_s * airspeed / lu
        z[i, 0] = math.exp(-ku) * z[i, 0] + math.sqrt(-math.expm1(-2.0 * ku)) * row[0]
        _second_order(ku, z[i], np.int64(1), row[1], row[2])  # int64: one compile, not two
        _second_order(dt_s * airspeed / lw, z[i], np.int64(3), row[3], row[4])
    return worst


@numba.njit(**JIT)
def turbulence_reset_kernel(mask: np.ndarray, z: np.ndarray, noise: np.ndarray,
                            cursor: np.ndarray) -> int:
    """Draw stationary (unit-variance) turbulence states for the vehicles in ``mask``."""
    worst = 0
    for i in range(z.shape[0]):
        if mask[i]:
            for c in range(5):
                z[i, c] = noise[i, 0, cursor[i, 0], c]
            cursor[i, 0] += 1
        worst = max(worst, cursor[i, 0])
    return worst


def dryden_scales(altitude_agl_m: float | np.ndarray, w20_mps: float | np.ndarray,
                  altitude_floor_m: float = 3.048) -> tuple[np.ndarray, ...]:
    """(L_u, L_v, L_w, sigma_u, sigma_v, sigma_w) in m and m/s (floors applied)."""
    h = np.clip(np.asarray(altitude_agl_m, dtype=float), altitude_floor_m, ALTITUDE_CEILING_M)
    b = 0.177 + _C1 * h
    sigma_w = 0.1 * np.asarray(w20_mps, dtype=float)
    lu, su = h / b ** 1.2, sigma_w / b ** 0.4
    return lu, lu, h, su, su, sigma_w * np.ones_like(h)


def dryden_psd(component: str, f_hz: np.ndarray, airspeed_mps: float, length_m: float,
               sigma_mps: float) -> np.ndarray:
    """Continuous Dryden PSD, one-sided in Hz ((m/s)^2/Hz; its integral over f >= 0 is
    sigma^2), for ``component`` "u" (first order) or "v" / "w" (second order)."""
    x = 2.0 * np.pi * np.asarray(f_hz, dtype=float) * length_m / airspeed_mps
    scale = sigma_mps ** 2 * length_m / airspeed_mps
    if component == "u":
        return 4.0 * scale / (1.0 + x * x)
    if component in ("v", "w"):
        return 2.0 * scale * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2
    raise ValueError(f"dryden_psd: component {component!r} must be 'u', 'v' or 'w'")


class Wind:
    """Stateful wind of ``params.batch`` vehicles stepped at a fixed ``dt_s``.

    ``step(t_s, position_ned_m, velocity_ned_mps)`` returns the wind (N, 3) NED at ``t_s``
    (scalar or (N,)) and advances the turbulence by ``dt_s``; ``turbulence_ned_mps`` holds the
    turbulence part of the last step. ``ground_z_ned_m`` is the NED z of the ground plane (the
    turbulence uses the height above it). Seeds as :mod:`twing_sim.plant.random_streams`.
    """

    STREAM = "wind.turbulence"

    def __init__(self, params: WindParams, dt_s: float, seed: SeedLike = None,
                 ground_z_ned_m: float = 0.0, rows: int = 256) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise ValueError(f"Wind: dt_s = {dt_s!r} must be > 0")
        self.params, self.dt_s, self.ground_z_ned_m = params, float(dt_s), float(ground_z_ned_m)
        n = params.batch
        gens = [[stream_generator(ss, self.STREAM)] for ss in vehicle_seed_sequences(seed, n)]
        self.blocks = NormalBlocks(gens, (5,), rows)
        self.state = np.zeros((n, 5))
        self.turbulence_ned_mps = np.zeros((n, 3))
        self.reset()

    def reset(self, seed: SeedLike = None, mask: np.ndarray | None = None) -> None:
        """Redraw the stationary turbulence state of all vehicles (or those in ``mask``);
        ``seed`` (one per masked vehicle) restarts their streams."""
        n = self.params.batch
        mask = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if seed is not None:
            idx = np.flatnonzero(mask)
            for i, ss in zip(idx, vehicle_seed_sequences(seed, len(idx)), strict=True):
                self.blocks.reseed(int(i), [stream_generator(ss, self.STREAM)])
        worst = turbulence_reset_kernel(mask, self.state, self.blocks.buffer,
                                        self.blocks.cursor)
        if worst >= self.blocks.rows - 2:
            self.blocks.refill()

    def kernel_args(self) -> WindKernel:
        """``wind_kernel``'s record of the current parameters and the (shared, live) state."""
        return WindKernel(self.params.kernel_args(self.ground_z_ned_m),
                          WindKernelState(self.state, self.blocks.buffer, self.blocks.cursor,
                                          self.turbulence_ned_mps))

    def step(self, t_s: float | np.ndarray, position_ned_m: np.ndarray,
             velocity_ned_mps: np.ndarray) -> np.ndarray:
        n = self.params.batch
        pos = kernel_array(position_ned_m, (n, 3))  # writeable, as the step passes them
        vel = kernel_array(velocity_ned_mps, (n, 3))
        t = kernel_array(t_s, (n,))
        out = np.empty((n, 3))
        worst = wind_kernel(t, pos, vel, self.dt_s, self.kernel_args(), out)
        if worst >= self.blocks.rows - 2:
            self.blocks.refill()
        return out
