"""A safety shield for learned agents, from the observation alone: the scripted agents' two
safety rules applied to whatever action a policy proposes.

A policy rewarded for swinging the object's joint widely learns to press it into its unknown
limit, where two servos at their torque saturation break the object (issue 5's runs).  The
scripted explorers never do, because they back off when a primary joint strains (the robot's
``actuation.strain_effort``) and brake when a compliant joint whips
(:func:`~kinexplore.baselines.motion.govern`).  The shield gives a learned agent the same
reflexes: it *releases* (makes secondary, so it exerts no torque) each primary joint whose
measured effort is over the strain effort unless the policy is already moving it away from
its strain, then applies the brake.  Releasing rather than stopping matters: a stopped servo
keeps its reference up to ``max_lag`` ahead of a blocked joint and holds its full torque.

The same function runs in training (:class:`ShieldedActions`) and when the policy is scored
(:class:`ShieldedAgent`, around the policy's agent), so the policy is scored exactly as it
learned.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from ..baselines.contract import Agent, AgentFactory
from ..baselines.motion import govern
from ..envs.prior import PublicPrior
from ..envs.robot import robot_of
from ..identification.chain import DEFAULT_CANDIDATES
from ..identification.kinematics import Actuation, DualArmRobot
from .evaluation.privileged import refuse_privileged


def shield(action: dict[str, np.ndarray], obs: dict,
           actuation: Actuation) -> dict[str, np.ndarray]:
    """The Dict action with strained primary joints (|effort| above the arms'
    ``actuation.strain_effort``) released, then braked by ``govern``."""
    pas = np.asarray(action["pas"]).astype(bool)
    move = np.asarray(action["move"], dtype=np.float32)
    effort = np.asarray(obs["joint_effort"], dtype=float)
    backing_off = move * effort < 0.0
    strained = pas & (np.abs(effort) > actuation.strain_effort) & ~backing_off
    released = {"pas": (pas & ~strained).astype(np.int8), "move": move}
    return govern(released, obs)


class ShieldedActions(gym.Wrapper):
    """Dict-action wrapper: every action passes :func:`shield` with the latest observation
    and the wrapped environment's actuation (``env.unwrapped.robot.actuation``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actuation = robot_of(env).actuation

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action: dict[str, np.ndarray]
             ) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        result = self.env.step(shield(action, self._obs, self.actuation))
        self._obs = result[0]
        return result


class ShieldedAgent:
    """Any agent with its actions passed through :func:`shield`: the same reflexes on a
    scripted agent, to tell what the shield does from what a policy learned.  ``robot`` is the
    public model the agent was built from (its actuation sets the strain effort); ``reset``
    and ``found_mobility`` are the agent's own."""

    def __init__(self, agent: Agent, robot: DualArmRobot) -> None:
        self.agent = agent
        self._actuation = robot.actuation

    def reset(self) -> None:
        self.agent.reset()

    def found_mobility(self) -> int | None:
        return self.agent.found_mobility()

    def predict(self, observation: dict[str, np.ndarray], state: Any = None,
                episode_start: Any = None,
                deterministic: bool = True) -> tuple[dict[str, np.ndarray], Any]:
        action, state = self.agent.predict(observation, state=state,
                                            episode_start=episode_start,
                                            deterministic=deterministic)
        if np.ndim(observation["joint_pos"]) == 2:  # a batch of one, as SB3's VecEnv gives
            one = shield({k: np.asarray(v).reshape(-1) for k, v in action.items()},
                         {k: np.asarray(v)[0] for k, v in observation.items()},
                         self._actuation)
            return {k: v[None] for k, v in one.items()}, state
        return shield(action, observation, self._actuation), state


class shielded_factory:  # noqa: N801  (used like a function)
    """An agent factory whose agents are shielded (picklable, for parallel evaluation)."""

    shielded = True

    def __init__(self, factory: AgentFactory) -> None:
        refuse_privileged(factory, "the shield")  # it already plans within the true limits
        self.factory = factory

    def __call__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = DEFAULT_CANDIDATES,
                 prior: PublicPrior | None = None) -> ShieldedAgent:
        return ShieldedAgent(self.factory(robot, seed=seed, candidates=candidates,
                                          prior=prior), robot)
