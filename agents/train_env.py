"""The training environment: the package's SB3 wrappers, scaled observations and optional
reward terms (log error, information gain, high load, excursion) that exist only during
training."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from ..baselines.estimator import MIN_MOTION
from ..envs.belief import ERROR_CAP, Backend
from ..envs.linkage_env import pose_noise
from ..envs.wrappers import BoxActionWrapper
from ..identification import chain_model
from ..identification.online import PoseSamples
from ..identification.se2 import wrap_angle
from .information import PRIOR_STD, pose_information, worst_std
from .observation import ScaledObservation
from .shield import ShieldedActions

ERROR_FLOOR = 1e-6
"""Estimate errors (m) below this count as this in the log-error term."""

INFORMATION_REFIT_EVERY = 25
"""Steps between two refits of the estimate the information reward is evaluated at."""


def with_term(obs, reward, terminated, truncated, info, name: str, extra: float):
    """A step's result with ``extra`` added to the reward and recorded as
    ``info["reward_terms"][name]`` (the env's info dict itself is left untouched)."""
    info = dict(info)
    info["reward_terms"] = {**info.get("reward_terms", {}), name: extra}
    return obs, reward + extra, terminated, truncated, info


class LogErrorReward(gym.Wrapper):
    """Adds ``weight * (log e_before - log e_after)`` to the reward, e being the back end's
    estimate error (``info["estimate_error"]``, m, floored at ``ERROR_FLOOR``).

    The environment's own accuracy term is linear in the error, so once the structure is right
    it barely distinguishes 50 um from 5 um; this term telescopes to
    ``weight * log(ERROR_CAP / e_final)`` and rewards every halving of the error alike.  The
    term is in ``info["reward_terms"]["log_error"]``.
    """

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = float(weight)
        self._log_error = math.log(ERROR_CAP)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._log_error = math.log(max(ERROR_FLOOR, info.get("estimate_error", ERROR_CAP)))
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        now = math.log(max(ERROR_FLOOR, info.get("estimate_error", ERROR_CAP)))
        extra = self.weight * (self._log_error - now)
        self._log_error = now
        return with_term(obs, reward, terminated, truncated, info, "log_error", extra)


class InformationReward(gym.Wrapper):
    """Adds ``weight * (log s_before - log s_after)`` for each new pose sample, s being the
    predicted worst std of the constants (:func:`~kinexplore.agents.information.worst_std`)
    given every sample so far.

    The samples are what the learned agent's own estimator will fit: relative poses from the
    observed joints and the public robot model, kept when they moved ``MIN_MOTION``.  The
    information is evaluated at the estimate of a back end of the wrapper's own (the
    environment's kind, refitted every ``INFORMATION_REFIT_EVERY`` steps from the same poses):
    no truth is read, and the environment keeps the settings it is evaluated with, so the
    policy trains on exactly the observations it is scored on.  When a refit moves that point,
    the information is recomputed there without paying the change -- only what a new sample
    adds is rewarded, so the term is nearly free of the estimation noise that swamps an error
    difference at the micrometre level.  Until there is an estimate the term is zero.  It is in
    ``info["reward_terms"]["information"]``.
    """

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = float(weight)
        self._robot = env.unwrapped.robot  # the public model, as the agents' estimator uses
        self._noise = pose_noise(self._robot, env.unwrapped.noise.position)
        self._backend = Backend(env.unwrapped.candidates, every=INFORMATION_REFIT_EVERY,
                                noise=self._noise)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._samples = PoseSamples(MIN_MOTION)
        self._backend.reset()
        self._point = None  # (belief, structure, constants) the information is evaluated at
        self._information = None
        self._samples.add(self._pose(obs))
        return obs, info

    def _pose(self, obs: dict) -> np.ndarray:
        return self._robot.relative_pose(np.asarray(obs["joint_pos"], dtype=float))

    def _move_point(self) -> None:
        """Re-evaluate the information at the own back end's belief if a refit changed it."""
        belief = self._backend.belief
        if self._point is not None and self._point[0] is belief:
            return
        if belief.structure is None:
            return
        x = np.array([belief.estimate[n] for n in chain_model(belief.structure).param_names])
        self._point = (belief, belief.structure, x)
        z = np.array(self._samples.samples)
        self._information = pose_information(belief.structure, x, z, self._noise)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        extra = 0.0
        z = self._pose(obs)
        kept = self._samples.add(z)
        self._backend.add(z)
        if self._point is None or self._point[0] is not self._backend.belief:
            self._move_point()  # a refit: the new sample is counted at the new point, unpaid
        elif kept:
            _, structure, x = self._point
            before = worst_std(structure, self._information)
            self._information = self._information + pose_information(
                structure, x, self._samples.samples[-1], self._noise)
            after = worst_std(structure, self._information)
            extra = self.weight * math.log(max(before, 1e-12) / max(after, 1e-12))
        return with_term(obs, reward, terminated, truncated, info, "information", extra)

    def predicted_std(self) -> float:
        """The current predicted worst std (m); ``PRIOR_STD`` before the back end has a
        belief."""
        if self._point is None:
            return PRIOR_STD
        return worst_std(self._point[1], self._information)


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


def relative_angle(robot, obs: dict) -> float:
    """The relative angle phi of the grasps (rad) from the observed joints and the public
    robot model."""
    return float(robot.relative_pose(np.asarray(obs["joint_pos"], dtype=float))[2])


class ExcursionReward(gym.Wrapper):
    """Adds ``weight`` times the growth (rad) of the range the relative angle phi of the two
    grasps has covered since the reset (:class:`SweptAngle`).

    phi comes from the observed joints and the public robot model (the pose the agents' own
    estimator fits); no truth is read.  For a revolute object phi moves with its joints, so the
    term telescopes to ``weight`` times the angle swept between the two extremes of the
    episode.  A policy that swings the joint through a narrow arc leaves a revolute joint and
    a slide-plus-pivot (PR) nearly indistinguishable, and the agents' estimator, which selects
    the structure among every candidate, then picks the wrong one; the information reward,
    evaluated at one structure, does not see that.  The joint's limits end the growth, and
    pressing into them is what ``LoadPenalty`` taxes.  The term is in
    ``info["reward_terms"]["excursion"]``.
    """

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = float(weight)
        self._robot = env.unwrapped.robot
        self._swept = SweptAngle()

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._swept.reset(relative_angle(self._robot, obs))
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        extra = self.weight * self._swept.add(relative_angle(self._robot, obs))
        return with_term(obs, reward, terminated, truncated, info, "excursion", extra)

    def excursion(self) -> float:
        """The range (rad) phi has covered since the reset."""
        return self._swept.range


class LoadPenalty(gym.Wrapper):
    """Adds ``-weight * ((load - start) / (1 - start))**2`` while the load (the environment's
    max(F / damage_force, T / damage_torque)) is above ``start``.

    The environment's own force term is quadratic from zero, so making it strong enough to
    stop damage also taxes every ordinary move and teaches the policy to go limp; this term
    is silent below ``start`` and steep before the damage threshold (load 1), where pressing
    the object's joint into its unknown limit builds torque.  It is in
    ``info["reward_terms"]["load"]``.
    """

    def __init__(self, env: gym.Env, weight: float, start: float) -> None:
        super().__init__(env)
        if not 0.0 <= start < 1.0:
            raise ValueError(f"load_penalty_start must be in [0, 1), got {start}")
        self.weight, self.start = float(weight), float(start)
        base = env.unwrapped
        self._limits = (base.damage_force, base.damage_torque)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        load = max(info["interaction_force"] / self._limits[0],
                   info["interaction_torque"] / self._limits[1])
        excess = max(0.0, min(load, 2.0) - self.start) / (1.0 - self.start)
        extra = -self.weight * excess**2
        return with_term(obs, reward, terminated, truncated, info, "load", extra)


def make_training_env(env_id: str, env_kwargs: dict | None = None,
                      log_error_weight: float = 0.0,
                      information_weight: float = 0.0,
                      load_penalty_weight: float = 0.0,
                      load_penalty_start: float = 0.5,
                      excursion_weight: float = 0.0,
                      shield: bool = False) -> gym.Env:
    """The stable-baselines3 environment, for training and for evaluating a trained model.

    Box(8) actions (through the safety :mod:`~kinexplore.agents.shield` if ``shield``),
    flat observations scaled to [-1, 1], optional log-error, information-gain, high-load and
    excursion reward terms (the observation is the same whatever the reward)."""
    env = gym.make(env_id, **(env_kwargs or {}))
    if shield:
        env = ShieldedActions(env)
    env = BoxActionWrapper(env)
    if log_error_weight:
        env = LogErrorReward(env, log_error_weight)
    if information_weight:
        env = InformationReward(env, information_weight)
    if load_penalty_weight:
        env = LoadPenalty(env, load_penalty_weight, load_penalty_start)
    if excursion_weight:
        env = ExcursionReward(env, excursion_weight)
    return ScaledObservation(gym.wrappers.FlattenObservation(env))
