"""Autopilot output channels to plant commands, through a vehicle's output table.

:class:`OutputMixer` turns a :class:`~twing_sim.vehicle.bridge_spec.OutputMap` into one weight
matrix per actuator kind (row = actuator in vehicle-file order, column = channel, each row the
mean of its channels), so a message's channel vector becomes ``Commands`` with two small
matrix products: throttle = clip(W_t u * scale + offset, 0, 1), surfaces_rad = W_s u * scale +
offset (the servo model applies the position limits). Unmapped actuators: idle / neutral.
"""

from __future__ import annotations

import numpy as np

from twing_sim.sim.simulator import Commands
from twing_sim.vehicle.bridge_spec import AUTOPILOT_CHANNELS, OutputMap, resolve_output_map

__all__ = ["OutputMixer"]


class OutputMixer:
    """Channel vector (normalised: motors 0..1, servos -1..1) -> :class:`Commands`."""

    def __init__(self, table: OutputMap, propellers: tuple[str, ...],
                 surfaces: tuple[str, ...]) -> None:
        self.table = table
        self.n_channels = AUTOPILOT_CHANNELS[table.autopilot]
        parts = []
        for names in (propellers, surfaces):
            w = np.zeros((len(names), self.n_channels))
            scale, offset = np.zeros(len(names)), np.zeros(len(names))
            for m in table.outputs:
                if m.actuator in names:
                    i = names.index(m.actuator)
                    w[i, list(m.channels)] = 1.0 / len(m.channels)
                    scale[i], offset[i] = m.scale, m.offset
            parts.append((w * scale[:, None], offset))
        (self._wt, self._ot), (self._ws, self._os) = parts
        self.idle = Commands(throttle=np.zeros(len(propellers)),
                             surfaces_rad=np.zeros(len(surfaces)))

    @classmethod
    def for_vehicle(cls, vehicle, autopilot: str) -> OutputMixer:
        """The vehicle's ``[bridge.<autopilot>]`` table, or the built-in default."""
        table = resolve_output_map(vehicle.bridge, autopilot, vehicle.propeller_names,
                                   vehicle.surface_names, str(vehicle.source_path))
        return cls(table, vehicle.propeller_names, vehicle.surface_names)

    def commands(self, u: np.ndarray, armed: bool = True) -> Commands:
        """``u`` (n_channels,) or fewer (missing channels 0); disarmed: idle and neutral."""
        if not armed:
            return self.idle
        v = np.zeros(self.n_channels)
        u = np.asarray(u, dtype=float)[: self.n_channels]
        v[: len(u)] = u
        v[~np.isfinite(v)] = 0.0  # a NaN output (PX4: disabled channel) counts as 0
        return Commands(throttle=np.minimum(np.maximum(self._wt @ v + self._ot, 0.0), 1.0),
                        surfaces_rad=self._ws @ v + self._os)
