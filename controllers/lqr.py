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

import numba as nb
import numpy as np

from controllers.design import Schedule
from controllers.mixer import Mixer, mix_kernel
from twing_sim.sim.simulator import compiled_entry

__all__ = ["ScheduledLqr"]


@nb.njit(cache=True)
def _quat_mul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def law_kernel(x, x_ref, psi, gains, v_trims, i0, i1, w, kept, integrated, integral,
               actuator, lag, matrix, inverse, lower, upper, port, stbd, dt, limit, inputs,
               applied):
    """One update of the law (module docstring); integral and actuator advance in place."""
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
    limited = mix_kernel(v, matrix, inverse, lower, upper, port, stbd, inputs, applied)
    if not limited:
        for m in range(ni):
            integral[m] = min(max(integral[m] + e[integrated[m]] * dt, -limit), limit)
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
        self._lag = 1.0 - np.exp(-self.dt_s / schedule.tau_s)
        self._kept = np.array(self.kept, dtype=np.int64)
        self._integrated = np.array(self.integrated, dtype=np.int64)
        self._inverse = np.linalg.inv(mixer.matrix)
        self._inputs = np.empty(mixer.matrix.shape[0])
        self.applied = np.empty(6)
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

    @property
    def actuator(self) -> np.ndarray:
        return self._actuator

    @actuator.setter
    def actuator(self, value) -> None:
        self._actuator = np.ascontiguousarray(value, dtype=np.float64).copy()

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
        i, j, w = self.schedule.weights(s)
        m = self.mixer
        args = (np.ascontiguousarray(x, dtype=np.float64),
                np.ascontiguousarray(x_ref, dtype=np.float64), float(psi_rad), self._gains,
                self._v_trim, int(i), int(j), float(w), self._kept, self._integrated,
                self.integral, self.actuator, self._lag, m.matrix, self._inverse, m.lower,
                m.upper, int(m.throttle_ports[0]), int(m.throttle_ports[1]), self.dt_s,
                self.integral_limit, self._inputs, self.applied)
        if self._kernel is None:  # skip numba's per-call dispatch from the second call on
            self._kernel = compiled_entry(law_kernel, args)
        self.limited = self._kernel(*args)
        return self._inputs.copy()
