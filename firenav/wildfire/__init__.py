"""Wildland scenario: terrain worlds, fuel models, a wind- and slope-driven spread kernel, smoke drifting
downwind, and `firenav/Wildfire-v0`, which runs the building env's agents, sensors, planners and benchmark.

Kept light: importing the package only registers the env id; the kernels load with `firenav.wildfire.env`.
"""

from __future__ import annotations

ENV_ID = "firenav/Wildfire-v0"


def register_wildfire() -> None:
    """Register `firenav/Wildfire-v0` with Gymnasium (idempotent)."""
    import gymnasium as gym

    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID,
            entry_point="firenav.wildfire.env:WildfireEnv",
            vector_entry_point="firenav.wildfire.env:WildfireVectorEnv",
            kwargs={"plan": "wildfire"},
            max_episode_steps=None,
        )


__all__ = ["ENV_ID", "register_wildfire"]
