"""Registers the environments with Gymnasium (run on ``import kinexplore``)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENTRY_POINT = "kinexplore.envs.linkage_env:LinkageEnv"
MAX_EPISODE_STEPS = 500
"""Default episode length: 500 steps of 0.04 s (20 s)."""

ENV_IDS = ("kinexplore/Scissors-v0", "kinexplore/Glasses-v0", "kinexplore/Linkage-v0")


def register_envs() -> None:
    """Register Scissors-v0 (Example 1), Glasses-v0 (Example 2) and Linkage-v0 (random)."""
    for env_id, linkage in zip(ENV_IDS, ("scissors", "glasses", "random"), strict=True):
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, kwargs={"linkage": linkage},
                     max_episode_steps=MAX_EPISODE_STEPS)
