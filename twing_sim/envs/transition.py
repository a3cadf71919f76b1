"""``twing_sim/Transition-v0``: hover → cruise → hover along a moving reference."""

from __future__ import annotations

from twing_sim.envs.core import Task
from twing_sim.envs.hover import SPACES_DOC, TwingEnv


class TransitionEnv(TwingEnv):
    """Follow a reference that hovers 30 m above the start for 2 s, accelerates north at a
    constant 3 m/s^2 to 15 m/s (5 s), cruises 5 s, decelerates over 5 s and hovers again
    to the end of the 20 s episode (p_ref integrates v_ref; the tail-sitter has to pitch
    over into wing-borne flight and back). Same start, wind and randomisation as
    ``twing_sim/Hover-v0``; the observation's last three entries carry v_ref (bound ±15
    m/s).
    """

    TASK = Task("transition", altitude_m=30.0, hover_s=2.0, accel_s=5.0, cruise_s=5.0,
                decel_s=5.0, cruise_speed_mps=15.0)
    EPISODE_LENGTH_S = 20.0


TransitionEnv.__doc__ += SPACES_DOC  # pyright: ignore[reportOperatorIssue] (it has one)
