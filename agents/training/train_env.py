"""The training environment: the package's SB3 wrappers, scaled observations and optional
reward terms (information gain, high load, excursion) that exist only during training."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

from ...baselines.base import read_belief
from ...baselines.contract import Observation
from ...envs.linkage_env import linkage_env_of
from ...envs.wrappers import BoxActionWrapper, flat_observation
from ...identification.kinematics import DualArmRobot
from ...identification.scoring import POSITION_TOLERANCE, PRIOR_STD, worst_std_ratio
from ...identification.se2 import wrap_angle
from ..shield import ShieldedActions
from .train_config import RewardShaping

START_RATIO = PRIOR_STD / POSITION_TOLERANCE
"""Worst std (in tolerances) the information reward counts from before the first fit: the
identifier's prior."""

RATIO_FLOOR = 1e-3
"""Worst std ratios below this count as this (an identification ends the episode near 1/3)."""

StepResult = tuple[Observation, float, bool, bool, dict[str, Any]]
"""What a reward wrapper's ``step`` returns: (observation, reward, terminated, truncated, info)."""


def with_term(obs: Observation, reward: SupportsFloat, terminated: bool, truncated: bool,
              info: dict[str, Any], name: str, extra: float) -> StepResult:
    """A step's result with ``extra`` added to the reward and recorded as
    ``info["reward_terms"][name]`` (the env's info dict itself is left untouched)."""
    info = dict(info)
    info["reward_terms"] = {**info.get("reward_terms", {}), name: extra}
    return obs, float(reward) + extra, terminated, truncated, info


class RewardTerm:
    """A training-only reward term of one environment, computed from its observations, infos
    and public robot model: :meth:`reset` with the reset's observation, then one value per
    step.  :class:`TermReward` adds it to an env's reward; the native vector env's SB3 adapter
    (:mod:`kinexplore.agents.training.vec_env`) adds the same terms to each of its envs."""

    name = ""
    """Its key in ``info["reward_terms"]``."""

    def reset(self, obs: Observation) -> None:
        """Start an episode at its first observation."""

    def __call__(self, obs: Observation, info: dict[str, Any]) -> float:
        raise NotImplementedError


class TermReward(gym.Wrapper):
    """Adds a :class:`RewardTerm` to the wrapped env's reward (see :func:`with_term`)."""

    def __init__(self, env: gym.Env, term: RewardTerm) -> None:
        super().__init__(env)
        self.term = term

    def reset(self, **kwargs: Any) -> tuple[Observation, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.term.reset(obs)
        return obs, info

    def step(self, action: ArrayLike) -> StepResult:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return with_term(obs, reward, terminated, truncated, info, self.term.name,
                         self.term(obs, info))


class InformationTerm(RewardTerm):
    """``weight * (log r_before - log r_after)``, r being the identifier's worst standard
    deviation in units of its tolerance, as the observation publishes it (the top structure's
    ``std`` against 1 mm / 0.5 deg; :data:`START_RATIO` before the first fit).

    It is computed from the observation alone, so the same identifier that scores the policy
    shapes it; the term telescopes to ``weight * log(START_RATIO / r_final)`` and pays every
    halving of the uncertainty alike, which the accuracy term, linear in the error, does not.
    """

    name = "information"

    def __init__(self, weight: float, candidates: tuple[str, ...]) -> None:
        self.weight = float(weight)
        self._candidates = candidates
        self._ratio = START_RATIO

    def _worst(self, obs: Observation) -> float:
        belief = read_belief(obs, self._candidates)
        if belief is None:
            return START_RATIO
        ratio = worst_std_ratio(belief.structure, list(belief.std.values()))
        return min(START_RATIO, max(ratio, RATIO_FLOOR))

    def reset(self, obs: Observation) -> None:
        self._ratio = self._worst(obs)

    def __call__(self, obs: Observation, info: dict[str, Any]) -> float:
        now = self._worst(obs)
        extra = self.weight * math.log(self._ratio / now)
        self._ratio = now
        return extra


class InformationReward(TermReward):
    """:class:`InformationTerm` on the wrapped env's reward, in
    ``info["reward_terms"]["information"]``."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env, InformationTerm(weight, linkage_env_of(env).candidates))


class SweptAngle:
    """The range an angle has covered, unwrapped from its first value (rad): fed one measured
    angle at a time, it follows the short way across the +-pi wrap."""

    def __init__(self, angle: float = 0.0) -> None:
        self.reset(angle)

    def reset(self, angle: float) -> None:
        self._last = float(angle)
        self._now = self.low = self.high = 0.0

    @property
    def range(self) -> float:
        return self.high - self.low

    def add(self, angle: float) -> float:
        """Take the next angle; return how much the range grew."""
        self._now += float(wrap_angle(float(angle) - self._last))
        self._last = float(angle)
        before = self.range
        self.low, self.high = min(self.low, self._now), max(self.high, self._now)
        return self.range - before


def relative_angle(robot: DualArmRobot, obs: Observation) -> float:
    """The relative angle phi of the grasps (rad) from the observed joints and the public
    robot model."""
    return float(robot.relative_pose(np.asarray(obs["joint_pos"], dtype=float))[2])


class ExcursionTerm(RewardTerm):
    """``weight`` times the growth (rad) of the range the relative angle phi of the two grasps
    has covered since the reset (:class:`SweptAngle`).

    phi comes from the observed joints and the public robot model (the pose the agents' own
    estimator fits); no truth is read.  For a revolute object phi moves with its joints, so the
    term telescopes to ``weight`` times the angle swept between the two extremes of the
    episode.  A policy that swings the joint through a narrow arc leaves a revolute joint and
    a slide-plus-pivot (PR) nearly indistinguishable, and the agents' estimator, which selects
    the structure among every candidate, then picks the wrong one; the information reward,
    evaluated at one structure, does not see that.  The joint's limits end the growth, and
    pressing into them is what :class:`LoadTerm` taxes.
    """

    name = "excursion"

    def __init__(self, weight: float, robot: DualArmRobot) -> None:
        self.weight = float(weight)
        self._robot = robot
        self._swept = SweptAngle()

    def reset(self, obs: Observation) -> None:
        self._swept.reset(relative_angle(self._robot, obs))

    def __call__(self, obs: Observation, info: dict[str, Any]) -> float:
        return self.weight * self._swept.add(relative_angle(self._robot, obs))

    def excursion(self) -> float:
        """The range (rad) phi has covered since the reset."""
        return self._swept.range


class ExcursionReward(TermReward):
    """:class:`ExcursionTerm` on the wrapped env's reward, in
    ``info["reward_terms"]["excursion"]``; ``env.unwrapped.robot`` is the public model."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        base: Any = env.unwrapped  # a LinkageEnv, or a test's stand-in with a robot
        self.excursion_term = ExcursionTerm(weight, base.robot)
        super().__init__(env, self.excursion_term)

    def excursion(self) -> float:
        """The range (rad) phi has covered since the reset."""
        return self.excursion_term.excursion()


class LoadTerm(RewardTerm):
    """``-weight * ((load - start) / (1 - start))**2`` while the load (the environment's
    max(F / damage_force, T / damage_torque), from the step's info) is above ``start``.

    The environment's own force term is quadratic from zero, so making it strong enough to
    stop damage also taxes every ordinary move and teaches the policy to go limp; this term
    is silent below ``start`` and steep before the damage threshold (load 1), where pressing
    the object's joint into its unknown limit builds torque.
    """

    name = "load"

    def __init__(self, weight: float, start: float, limits: tuple[float, float]) -> None:
        if not 0.0 <= start < 1.0:
            raise ValueError(f"load_penalty_start must be in [0, 1), got {start}")
        self.weight, self.start = float(weight), float(start)
        self._limits = limits

    def __call__(self, obs: Observation, info: dict[str, Any]) -> float:
        load = max(info["interaction_force"] / self._limits[0],
                   info["interaction_torque"] / self._limits[1])
        excess = max(0.0, min(load, 2.0) - self.start) / (1.0 - self.start)
        return -self.weight * excess**2


class LoadPenalty(TermReward):
    """:class:`LoadTerm` on the wrapped env's reward, in ``info["reward_terms"]["load"]``; the
    thresholds are ``env.unwrapped``'s ``damage_force`` and ``damage_torque``."""

    def __init__(self, env: gym.Env, weight: float, start: float) -> None:
        base: Any = env.unwrapped  # a LinkageEnv, or a test's stand-in with the thresholds
        super().__init__(env, LoadTerm(weight, start, (base.damage_force, base.damage_torque)))


def reward_wrappers(shaping: RewardShaping) -> list[Callable[[gym.Env], TermReward]]:
    """The wrappers of ``shaping``'s training-only reward terms, in the order they add up."""
    out: list[Callable[[gym.Env], TermReward]] = []
    if shaping.information_weight:
        out.append(functools.partial(InformationReward, weight=shaping.information_weight))
    if shaping.load_penalty_weight:
        out.append(functools.partial(LoadPenalty, weight=shaping.load_penalty_weight,
                                     start=shaping.load_penalty_start))
    if shaping.excursion_weight:
        out.append(functools.partial(ExcursionReward, weight=shaping.excursion_weight))
    return out


def make_training_env(env_id: str, env_kwargs: dict | None = None, *,
                      shaping: RewardShaping | None = None) -> gym.Env:
    """The stable-baselines3 environment a policy trains and is scored on (the package's one
    SB3 builder): ``gym.make(env_id, **env_kwargs)`` in :func:`wrap_training_env`."""
    return wrap_training_env(gym.make(env_id, **(env_kwargs or {})), shaping)


def wrap_training_env(env: gym.Env, shaping: RewardShaping | None = None) -> gym.Env:
    """The package's SB3 wrappers around a made environment: Box(8) actions (through the
    safety :mod:`~kinexplore.agents.shield` if ``shaping.shield``), flat observations scaled to
    [-1, 1], and the optional training-only reward terms of ``shaping`` (the observation is the
    same whatever the reward).  ``env`` may be wrapped already (SB3's ``Monitor``, for one)."""
    shaping = shaping or RewardShaping()
    if shaping.shield:
        env = ShieldedActions(env)
    env = BoxActionWrapper(env)
    for wrap in reward_wrappers(shaping):
        env = wrap(env)
    return flat_observation(env)
