"""The flat variants for generic RL code: a Box action and a Box observation, by id alone.

``kinexplore/LinkageFlat-v0`` (and ``ScissorsFlat-v0``, ``GlassesFlat-v0``, or any id with
``gym.make(id, flat=True)``) takes ``Box(-1, 1, (8,))`` actions (the first four > 0 select the
servoed joints, the last four are their speeds) and gives the observation flattened and scaled
to [-1, 1].  So Gymnasium's generic wrappers take it as they are, one env or vectorized, as
CleanRL's continuous PPO wraps its envs; ``env.unwrapped`` is still the environment with its
public robot model.

    python examples/flat_spaces.py               # 4 envs, 200 steps
    python examples/flat_spaces.py --steps 20    # quicker
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import kinexplore  # noqa: F401  (registers the environments)

ENV_ID = "kinexplore/LinkageFlat-v0"
GAMMA = 0.99


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=4, help="vectorized envs (default 4)")
    parser.add_argument("--steps", type=int, default=200, help="vector steps (default 200)")
    args = parser.parse_args(argv)

    env = gym.make(ENV_ID)
    print(f"{ENV_ID}: action {env.action_space}, observation {env.observation_space}")

    # the native vector env (physics batched) with Gymnasium's vector wrappers
    vec = gym.wrappers.vector
    envs = gym.make_vec(ENV_ID, num_envs=args.envs)
    envs = vec.RecordEpisodeStatistics(envs)
    envs = vec.ClipAction(envs)
    envs = vec.NormalizeObservation(envs)
    envs = vec.TransformObservation(envs, lambda obs: np.clip(obs, -10, 10))
    envs = vec.NormalizeReward(envs, gamma=GAMMA)
    envs.action_space.seed(0)
    obs, _ = envs.reset(seed=0)
    ended = 0
    for _ in range(args.steps):  # a random policy: any Box-action learner fits here
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        ended += int(np.sum(terminated | truncated))
    print(f"{args.envs} envs x {args.steps} steps: observations {obs.shape}, "
          f"{ended} episodes ended (identified or out of budget)")
    envs.close()


if __name__ == "__main__":
    main()
