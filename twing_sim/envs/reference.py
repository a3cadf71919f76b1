"""The designed hover controller (``controllers.HoverController``: LQR from the plant's trim
+ linearisation) as a policy of ``twing_sim/Hover-v0`` in the ``"actuators"`` action mode:
the yardstick a trained policy is compared with (``examples/train_hover.py``).

It reads the vehicle's true state from the env's simulator (the perfect-state estimate the
scenarios use too) and answers with the env's normalised actions.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DesignedHoverPolicy"]


class DesignedHoverPolicy:
    """``policy(obs) -> action`` for a single ``Hover-v0`` env made with
    ``action_mode="actuators"``; call ``reset()`` after each ``env.reset``."""

    def __init__(self, env) -> None:
        from controllers.hover import HoverController
        from twing_sim.sim.trim import PlantModel

        self.core = env.unwrapped.core
        if self.core.mode != 0 or self.core.n != 1:
            raise ValueError("DesignedHoverPolicy needs a single env with action_mode="
                             "'actuators'")
        sim = self.core.sim
        self.controller = HoverController.design(PlantModel.from_simulator(sim), sim.vehicle,
                                                 self.core.dt_s)

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, obs) -> np.ndarray:
        from controllers.hover import HoverReference
        from twing_sim.sim.simulator import State

        core, sim = self.core, self.core.sim
        x = sim.state_array[0]
        est = State(0.0, x[0:3], x[3:6], x[6:10], x[10:13], sim.rpm_array[0],
                    sim.deflection_array[0])
        cmd = self.controller.update(0.0, est, HoverReference(core.origin[0].copy(), 0.0))
        return np.concatenate([2.0 * cmd.throttle - 1.0,
                               (cmd.surfaces_rad - core.surf_mid) / core.surf_half]
                              ).astype(np.float32)
