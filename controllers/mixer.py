"""The mixer: body-axis demands as six virtual inputs <-> the vehicle's actuators.

Virtual inputs (``VIRTUAL_INPUTS``; differential = starboard - port, each side +- half):

=================  ======================================  ==================================
name               actuators                               acts about (hover / wing-borne)
=================  ======================================  ==================================
throttle_mean      both throttles                          thrust along body X
throttle_diff      stbd - port throttle                    body Z (yaw in hover frame)
elevon_sym         both elevons, trailing edge down +      body Y (pitch)
elevon_diff        stbd - port elevon                      body X (the thrust axis / roll)
rudder_sym         both rudders, trailing edge to port +   body Z
rudder_diff        stbd - port rudder                      body X (small)
=================  ======================================  ==================================

Saturation: the throttle pair keeps its difference (attitude authority first) and shifts its
mean into 0..1; then every actuator is clipped to its limits. ``mix`` reports which virtual
inputs were limited, so the controllers can stop their integrators (no wind-up).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from aero.kernel_cache import JIT

__all__ = ["VIRTUAL_INPUTS", "MixResult", "Mixer", "MixerArrays", "actuator_limits",
           "mix_kernel"]

VIRTUAL_INPUTS = ("throttle_mean", "throttle_diff", "elevon_sym", "elevon_diff", "rudder_sym",
                  "rudder_diff")


@dataclass(frozen=True)
class MixResult:
    """Per-actuator commands (throttles 0..1, then deflections rad), the virtual inputs
    actually applied, and which virtual inputs were limited."""

    inputs: np.ndarray  # (n_u,)
    applied: np.ndarray  # (6,)
    saturated: np.ndarray  # (6,) bool


def actuator_limits(model) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of the per-actuator inputs: throttles 0..1, then the surface limits."""
    o = model.n_prop
    return (np.concatenate([np.zeros(o), model.surface_limits_rad[:, 0]]),
            np.concatenate([np.ones(o), model.surface_limits_rad[:, 1]]))


class MixerArrays(NamedTuple):
    """``mix_kernel``'s view of a ``Mixer`` (``Mixer.kernel_args()``)."""

    matrix: np.ndarray  # (n_u, 6): per-actuator inputs = matrix @ virtual inputs
    inverse: np.ndarray  # (6, n_u)
    lower: np.ndarray  # (n_u,)
    upper: np.ndarray  # (n_u,)
    port: int  # index of the port throttle in the inputs
    stbd: int  # index of the starboard throttle


@dataclass(frozen=True, eq=False)
class Mixer:
    """``matrix`` (n_u x 6): per-actuator inputs = matrix @ virtual inputs."""

    matrix: np.ndarray
    lower: np.ndarray  # (n_u,)
    upper: np.ndarray  # (n_u,)
    throttle_ports: tuple[int, int]  # (port, starboard) indices into the inputs

    @classmethod
    def from_model(cls, model) -> Mixer:
        """From a ``twing_sim.sim.trim.PlantModel`` (a twin with two elevons and two rudders)."""
        from twing_sim.sim.trim import inputs_from_combinations

        port = [i for i, p in enumerate(model.propeller_names) if "port" in p]
        stbd = [i for i, p in enumerate(model.propeller_names) if "port" not in p]
        if len(port) != 1 or len(stbd) != 1:
            raise ValueError(f"mixer: expected one port and one starboard propeller, got "
                             f"{model.propeller_names}")
        # column j: the actuators of unit virtual input j, by the trim's own definition of the
        # combinations (one convention for trim, design and mixing)
        m = inputs_from_combinations(model, *np.eye(6)).T
        lower, upper = actuator_limits(model)
        return cls(np.ascontiguousarray(m), lower, upper, (port[0], stbd[0]))

    def to_virtual(self, inputs) -> np.ndarray:
        """Per-actuator inputs -> the six virtual inputs (exact: the matrix is square)."""
        return np.linalg.solve(self.matrix, np.asarray(inputs, dtype=float))

    def kernel_args(self) -> MixerArrays:
        """The mixer as ``mix_kernel`` takes it (C-contiguous float64 arrays)."""
        f64 = np.ascontiguousarray
        return MixerArrays(f64(self.matrix, dtype=np.float64),
                           f64(np.linalg.inv(self.matrix), dtype=np.float64),
                           f64(self.lower, dtype=np.float64), f64(self.upper, dtype=np.float64),
                           int(self.throttle_ports[0]), int(self.throttle_ports[1]))

    def mix(self, virtual) -> MixResult:
        """The virtual inputs -> per-actuator commands with the saturation handling of the
        module docstring (``mix_kernel``, which the compiled control law calls too)."""
        v = np.ascontiguousarray(virtual, dtype=np.float64)
        inputs, applied = np.empty(self.matrix.shape[0]), np.empty(6)
        mix_kernel(v, self.kernel_args(), inputs, applied)
        return MixResult(inputs, applied, np.abs(applied - v) > 1e-9)


@nb.njit(**JIT)
def mix_kernel(v, mixer, inputs, applied):
    """``Mixer.mix`` compiled: per-actuator ``inputs`` and the ``applied`` virtual inputs
    of the virtual inputs ``v`` (6,) through ``mixer`` (a ``MixerArrays``); returns True
    when any virtual input was limited."""
    matrix, inverse, lower, upper = mixer.matrix, mixer.inverse, mixer.lower, mixer.upper
    port, stbd = mixer.port, mixer.stbd
    nu = matrix.shape[0]
    for r in range(nu):
        acc = 0.0
        for c in range(6):
            acc += matrix[r, c] * v[c]
        inputs[r] = acc
    span = upper[stbd] - lower[stbd]
    diff = min(max(inputs[stbd] - inputs[port], -span), span)
    mean = 0.5 * (inputs[port] + inputs[stbd])
    mean = min(max(mean, lower[port] + 0.5 * abs(diff)), upper[port] - 0.5 * abs(diff))
    inputs[port], inputs[stbd] = mean - 0.5 * diff, mean + 0.5 * diff
    for r in range(nu):
        inputs[r] = min(max(inputs[r], lower[r]), upper[r])
    limited = False
    for r in range(6):
        acc = 0.0
        for c in range(nu):
            acc += inverse[r, c] * inputs[c]
        applied[r] = acc
        if abs(acc - v[r]) > 1e-9:
            limited = True
    return limited
