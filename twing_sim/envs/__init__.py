"""Gymnasium environments of the plant (docs/gym.md): ``twing_sim/Hover-v0`` and
``twing_sim/Transition-v0``, single (:class:`~twing_sim.envs.hover.HoverEnv`,
:class:`~twing_sim.envs.transition.TransitionEnv`) and vectorised over one batched
Simulator (:class:`~twing_sim.envs.vector.TwingVectorEnv`, their ``vector_entry_point``).

Registered, with string entry points (nothing heavy imported), when ``twing_sim`` is
imported and gymnasium is installed, or by ``gymnasium.make("twing_sim.envs:twing_sim/
Hover-v0")`` without a prior import. Observation, action and reward: ``HoverEnv``'s
docstring.
"""

from __future__ import annotations

ENV_IDS = {
    "twing_sim/Hover-v0": ("twing_sim.envs.hover:HoverEnv", "twing_sim.envs.vector:hover_vector"),
    "twing_sim/Transition-v0": ("twing_sim.envs.transition:TransitionEnv",
                                "twing_sim.envs.vector:transition_vector"),
}


def register_envs() -> None:
    """Register the ids with gymnasium (idempotent; imports only gymnasium)."""
    import gymnasium

    for env_id, (entry, vector_entry) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=entry, vector_entry_point=vector_entry)


register_envs()
