"""The run-time law shared by the hover and flight controllers: scheduled LQR tracking.

Per update (rate 1 / dt_s) from the state estimate x and a reference state x_ref:

1. z = [ T(psi) (x (-) x_ref) kept states, integrals, a - v_trim ], with (-) the 12-state error of
   ``twing_sim.sim.trim.error_state`` (quaternion error as a body rotation vector: no Euler
   angles), T the path-frame rotation of the reference heading psi, ``a`` the controller's
   internal model of the actuator lags driven by what the mixer really applied;
2. v = v_trim(s) - K(s) z, K and v_trim interpolated along the schedule variable s;
3. mix (saturation handled in the mixer); integrators advance only when no virtual input was
   limited and stay within +- ``integral_limit`` (no wind-up).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from aero.kernel_cache import JIT, JIT_INNER
from controllers.design import Schedule
from controllers.mixer import Mixer, MixerArrays, mix_kernel
from twing_sim.sim.simulator import compiled_entry

__all__ = ["LawGains", "LawMemory", "LawOutput", "ScheduledLqr", "law_kernel", "path_error"]


@nb.njit(**JIT_INNER)
def _quat_mul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@nb.njit(**JIT)
def path_error(x, x_ref, psi, out):
    """``T(psi) error_state(x, x_ref)`` (``twing_sim.sim.trim.error_state``) into out (12,)."""
    c, s = math.cos(psi), math.sin(psi)
    for base in (0, 3):
        dn, de = x[base] - x_ref[base], x[base + 1] - x_ref[base + 1]
        out[base] = c * dn + s * de
        out[base + 1] = -s * dn + c * de
        out[base + 2] = x[base + 2] - x_ref[base + 2]
    w, i, j, k = _quat_mul(x_ref[6], -x_ref[7], -x_ref[8], -x_ref[9], x[6], x[7], x[8], x[9])
    if w < 0.0:
        w, i, j, k = -w, -i, -j, -k
    n = math.sqrt(i * i + j * j + k * k)
    f = 2.0 * math.atan2(n, w) / n if n > 1e-12 else 2.0
    out[6], out[7], out[8] = f * i, f * j, f * k
    for m in range(3):
        out[9 + m] = x[10 + m] - x_ref[10 + m]


class LawGains(NamedTuple):
    """What ``law_kernel`` holds fixed for one ``Schedule``: the gain points, the states it
    feeds back, the actuator model and the mixer."""

    gains: np.ndarray  # (n_points, 6, n_z) K per schedule point
    v_trims: np.ndarray  # (n_points, 6) the trims' virtual inputs
    kept: np.ndarray  # (n_k,) int64: error-state indices fed back
    integrated: np.ndarray  # (n_i,) int64: error-state indices integrated
    lag: np.ndarray  # (6,) 1 - exp(-dt / tau) of the actuator model per virtual input
    dt_s: float
    integral_limit: float  # +- bound of every integrator (m s)
    mixer: MixerArrays


class LawMemory(NamedTuple):
    """The law's states, advanced in place: integrals (n_i,) and actuator model (6,)."""

    integral: np.ndarray
    actuator: np.ndarray


class LawOutput(NamedTuple):
    """Written by ``law_kernel``: per-actuator ``inputs`` (n_u,), ``applied`` virtual inputs
    (6,)."""

    inputs: np.ndarray
    applied: np.ndarray


@nb.njit(**JIT)
def law_kernel(x, x_ref, psi, blend, law, memory, out):
    """One update of the law (module docstring) from the state x (13,) and reference x_ref
    (13,) at path heading ``psi`` rad, the gains blended by ``blend`` (a ``Blend``); the
    ``memory`` (``LawMemory``) advances in place, ``out`` (``LawOutput``) gets the result;
    returns True when the mixer limited a virtual input."""
    i0, i1, w = blend.lower, blend.upper, blend.weight
    gains, v_trims, kept, integrated = law.gains, law.v_trims, law.kept, law.integrated
    integral, actuator = memory.integral, memory.actuator
    e = np.empty(12)
    path_error(x, x_ref, psi, e)
    nk, ni = kept.shape[0], integrated.shape[0]
    v = np.empty(6)
    for r in range(6):
        vt = (1.0 - w) * v_trims[i0, r] + w * v_trims[i1, r]
        acc = vt
        for c in range(nk + ni + 6):
            g = (1.0 - w) * gains[i0, r, c] + w * gains[i1, r, c]
            if c < nk:
                z = e[kept[c]]
            elif c < nk + ni:
                z = integral[c - nk]
            else:
                a = c - nk - ni
                z = actuator[a] - ((1.0 - w) * v_trims[i0, a] + w * v_trims[i1, a])
            acc -= g * z
        v[r] = acc
    applied = out.applied
    limited = mix_kernel(v, law.mixer, out.inputs, applied)
    if not limited:
        limit, dt = law.integral_limit, law.dt_s
        for m in range(ni):
            integral[m] = min(max(integral[m] + e[integrated[m]] * dt, -limit), limit)
    lag = law.lag
    for a in range(6):
        actuator[a] += lag[a] * (applied[a] - actuator[a])
    return limited


class ScheduledLqr:
    """The law of the module docstring for one ``Schedule``."""

    def __init__(self, schedule: Schedule, mixer: Mixer, dt_s: float,
                 integral_limit: float = 5.0) -> None:
        self.schedule, self.mixer, self.dt_s = schedule, mixer, float(dt_s)
        self.integral_limit = float(integral_limit)
        p0 = schedule.points[0]
        self.kept = list(p0.kept_states)
        self.integrated = list(p0.integrated_states)
        self._gains = np.stack([p.gain for p in schedule.points])
        self._v_trim = np.stack([p.v_trim for p in schedule.points])
        self._law = LawGains(self._gains, self._v_trim, np.array(self.kept, dtype=np.int64),
                             np.array(self.integrated, dtype=np.int64),
                             1.0 - np.exp(-self.dt_s / schedule.tau_s), self.dt_s,
                             self.integral_limit, mixer.kernel_args())
        self._out = LawOutput(np.empty(mixer.matrix.shape[0]), np.empty(6))
        self.applied = self._out.applied
        self.limited = False
        self._kernel = None
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(len(self.integrated))
        self.actuator = self._v_trim[0].copy()

    @property
    def integral(self) -> np.ndarray:
        return self._integral

    @integral.setter
    def integral(self, value) -> None:  # the kernel updates it in place: keep its type
        self._integral = np.ascontiguousarray(value, dtype=np.float64).copy()
        self._memory = None

    @property
    def actuator(self) -> np.ndarray:
        return self._actuator

    @actuator.setter
    def actuator(self, value) -> None:
        self._actuator = np.ascontiguousarray(value, dtype=np.float64).copy()
        self._memory = None

    def gains_at(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        i, j, w = self.schedule.weights(s)
        k = (1.0 - w) * self._gains[i] + w * self._gains[j]
        v = (1.0 - w) * self._v_trim[i] + w * self._v_trim[j]
        return k, v

    def match(self, x: np.ndarray, x_ref: np.ndarray, psi_rad: float, s: float,
              actuator_now: np.ndarray) -> None:
        """Bumpless start: the actuator model at ``actuator_now`` (virtual inputs) and the
        integrators (least squares) such that the next output equals ``actuator_now``."""
        e = np.empty(12)
        path_error(x, x_ref, psi_rad, e)
        gain, v_trim = self.gains_at(s)
        nk, ni = len(self.kept), len(self.integrated)
        self.actuator = np.array(actuator_now, dtype=float)
        rhs = v_trim - self.actuator - gain[:, :nk] @ e[self.kept] \
            - gain[:, nk + ni:] @ (self.actuator - v_trim)
        sol = np.linalg.lstsq(gain[:, nk:nk + ni], rhs, rcond=None)[0]
        self.integral = np.clip(sol, -self.integral_limit, self.integral_limit)

    def update(self, x: np.ndarray, x_ref: np.ndarray, psi_rad: float, s: float
               ) -> np.ndarray:
        """One update; ``x``, ``x_ref`` (13,) states; returns the per-actuator inputs (the
        applied virtual inputs and the saturation flag in ``applied``, ``limited``)."""
        if self._memory is None:  # the states were replaced (reset, match)
            self._memory = LawMemory(self._integral, self._actuator)
        args = (np.ascontiguousarray(x, dtype=np.float64),
                np.ascontiguousarray(x_ref, dtype=np.float64), float(psi_rad),
                self.schedule.weights(s), self._law, self._memory, self._out)
        if self._kernel is None:  # skip numba's per-call dispatch from the second call on
            self._kernel = compiled_entry(law_kernel, args)
        self.limited = self._kernel(*args)
        return self._out.inputs.copy()
