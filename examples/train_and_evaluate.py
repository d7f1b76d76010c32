"""Train a policy with stable-baselines3 PPO and score it with the evaluation harness.

Needs the ``train`` extra (stable-baselines3; install torch first).  Training uses the
package's own builder, :func:`kinexplore.agents.training.train_env.make_training_env` -- the
environment ``kinexplore train`` trains on: Box(8) actions, flat observations scaled to
[-1, 1], and the log-error reward term.  The harness then plays the trained policy on the
Dict-observation environment through :func:`kinexplore.agents.policies.make_policy_agent`,
which scales observations and maps actions back exactly as training did.

A few thousand steps teach nothing useful; this shows the plumbing.  For real runs (vectorized
envs, checkpoints, periodic evaluation, a model ``kinexplore evaluate`` can load) use
``kinexplore train``.

    python examples/train_and_evaluate.py                 # 4096 steps, 2 episodes
    python examples/train_and_evaluate.py --quick         # one PPO update, 1 episode
"""

from __future__ import annotations

import argparse

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.evaluation.summary import format_table
from kinexplore.agents.policies import make_policy_agent
from kinexplore.agents.training.train_env import RewardShaping, make_training_env
from kinexplore.envs.wrappers import ObservationScaler

ENV_ID = "kinexplore/Scissors-v0"
INFORMATION_WEIGHT = 1.0
"""Weight of the training-only information reward (the observed uncertainty's log drop)."""

ROLLOUT = 128
"""PPO's steps per update (small, so that a short run updates several times)."""


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="train PPO briefly, then score it")
    parser.add_argument("--timesteps", type=int, default=4096, help="training steps")
    parser.add_argument("--episodes", type=int, default=2, help="evaluation episodes")
    parser.add_argument("--quick", action="store_true", help="one PPO update and 1 episode")
    args = parser.parse_args(argv)
    timesteps, episodes = (ROLLOUT, 1) if args.quick else (args.timesteps, args.episodes)

    from stable_baselines3 import PPO

    env = make_training_env(ENV_ID, shaping=RewardShaping(information_weight=INFORMATION_WEIGHT))
    model = PPO("MlpPolicy", env, n_steps=ROLLOUT, batch_size=ROLLOUT // 2, seed=0,
                device="cpu", verbose=0)
    model.learn(total_timesteps=timesteps)
    scaler = ObservationScaler(env.unwrapped.observation_space)  # the Dict space it flattens
    env.close()

    def ppo_agent(robot, seed=None, candidates=(), prior=None):
        """A harness factory: the trained policy (scored, like every agent, on the env's own
        identification)."""
        return make_policy_agent(model, scaler, robot)

    _, summary = evaluate({"ppo": ppo_agent}, [ENV_ID], episodes, seed=0, progress=False)
    print(f"trained {model.num_timesteps} steps")
    print(format_table(summary))


if __name__ == "__main__":
    main()
