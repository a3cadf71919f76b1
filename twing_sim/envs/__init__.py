"""Gymnasium environments of the plant (docs/gym.md): ``twing_sim/Hover-v0`` and
``twing_sim/Transition-v0``, single (:class:`~twing_sim.envs.hover.HoverEnv`,
:class:`~twing_sim.envs.transition.TransitionEnv`) and vectorised over one batched
Simulator (:class:`~twing_sim.envs.vector.TwingVectorEnv`, their ``vector_entry_point``).

Registered (string entry points: nothing heavy imported) when this package is imported.
Gymnasium 1.x loads no entry-point plugins (gymnasium 0.26-0.29 read the ``gymnasium.envs``
group; 1.0 dropped that), so in a fresh interpreter either import it first::

    import gymnasium, twing_sim.envs
    gymnasium.register_envs(twing_sim.envs)   # gymnasium's no-op that marks the import used
    env = gymnasium.make("twing_sim/Hover-v0")

or name the module in the id, which gymnasium imports before the registry lookup::

    env = gymnasium.make("twing_sim.envs:twing_sim/Hover-v0")   # also gymnasium.make_vec

``import twing_sim`` alone registers nothing (it loads no gymnasium). No ``gymnasium.envs``
entry point is declared: no installed tool reads one. Observation, action and reward:
``HoverEnv``'s docstring.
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
