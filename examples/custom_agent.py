"""Write your own agent and score it with the evaluation harness.

An agent is any object with the stable-baselines3 ``predict`` contract:

    predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)

where ``observation`` is the environment's Dict observation and ``action`` its Dict action
(``pas``: which arm joints are servoed, ``move``: their speeds as a fraction of the maximum).
The harness builds one agent per episode from a factory ``f(robot, seed=...)`` that receives the
public robot model only (never the hidden object); a class with that constructor is a factory.
Without a ``report()`` method the harness scores the environment's own identification back end,
as it does for learned policies.

    python examples/custom_agent.py             # 2 episodes on Scissors and Glasses
    python examples/custom_agent.py --quick     # 1 episode on Scissors
"""

from __future__ import annotations

import argparse

import numpy as np

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.evaluation.summary import format_table

PERIOD = 100
"""Steps per circle of the arm-1 motion (4 s at 0.04 s a step)."""

SPEED = 0.6
"""Joint speed of the motion, as a fraction of the arms' maximum joint speed."""


class CircleAgent:
    """The paper's Example 1 by hand: arm 1's two joints are servoed along a circle in joint
    space (the primary actuator set), arm 2's joints are free and follow the closed chain.

    The agent contract (:class:`kinexplore.baselines.contract.Agent`): ``predict``, ``reset``
    and ``found_mobility``; the harness builds it with ``CircleAgent(robot, seed=...,
    candidates=..., prior=...)`` from what the environment makes public (``prior``: the
    environment's distribution of objects, never the draw).
    """

    def __init__(self, robot, seed: int | None = None, candidates=(), prior=None) -> None:
        self.robot = robot  # the public model: kinematics, actuation, timing (unused here)
        self.t = 0

    def reset(self) -> None:
        self.t = 0

    def found_mobility(self) -> int | None:
        return None  # it does not search for the mobility: the identifier's structure says

    def predict(self, observation: dict, state=None, episode_start=None,
                deterministic: bool = True):
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()  # a new episode (SB3 may pass an array of one flag)
        phase = 2 * np.pi * self.t / PERIOD
        self.t += 1
        pas = np.array([1, 1, 0, 0], dtype=np.int8)
        move = np.array([SPEED * np.cos(phase), SPEED * np.sin(phase), 0.0, 0.0], np.float32)
        return {"pas": pas, "move": move}, state


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="score a hand-written agent")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per environment")
    parser.add_argument("--quick", action="store_true", help="one episode on Scissors only")
    args = parser.parse_args(argv)
    env_ids = ["kinexplore/Scissors-v0"] if args.quick else ["kinexplore/Scissors-v0",
                                                             "kinexplore/Glasses-v0"]
    episodes = 1 if args.quick else args.episodes
    results, summary = evaluate({"circle": CircleAgent}, env_ids, episodes, seed=0,
                                progress=False)
    print(format_table(summary))


if __name__ == "__main__":
    main()
