"""How the oracle acts on a plan without harming the object: each step driven from the true
state, slowed before a stop's margin, braked when a joint whips, tried in a copy of the true
world before it is sent, and (near the end) tried in a copy of the whole environment against a
false identification."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from ...baselines.contract import Action
from ...constants import N_JOINTS
from ...envs.linkage_env import LinkageEnv
from ...identification.scoring import worst_std_ratio
from ...identification.se2 import FloatArray
from .closure import Closure, ObjectLimits

__all__ = ["Plan", "SafeDrive"]

LOOKAHEAD = 2.0
"""Steps of motion ahead of the state at which a step's motion toward a stop is judged: the
step itself and as much again for the servos' lag and the joint's momentum."""

MIN_SPEED = 0.1
"""Least speed fraction a step is driven at; a drive slowed below it by a stop's margin is
re-planned instead."""

WHIP = 1.5
"""A hidden joint that moved more than this many times its rate limit in the last step is
whipping (the servos' transients, amplified by the closure near a singular pose, drove a
revolute joint at 4.7 rad/s into its stop): the chain brakes before anything else."""

BRAKE = 0.5
"""A brake commands this fraction of the joints' present rates: the chain stops within a few
steps instead of at once."""

FILTER_STEPS = 4
"""Steps of each action's trial in a copy of the true world before it is sent: the action and
one brake after it (a slam shows in the step itself, a whip in the next)."""

BRAKE_FACTORS = (0.75, 0.25, 0.0)
"""Other brakes (fractions of the present rates) a step whose trial overloads is replaced by,
the least loading one chosen."""

GUARD_RATIO = 0.5
"""Once the identifier's worst std is within this many tolerances of its constants, each action
is first tried in a copy of the whole environment, and one that would end the episode in a
false identification is replaced by the next-best safe plan that would not."""

Plan = tuple[FloatArray, float, float]
"""(direction in the object's joint space, sign of the free motion, speed fraction)."""


class SafeDrive:
    """The acting layer of :class:`~kinexplore.agents.oracle.planner.Oracle` (see its
    **Safety** paragraph): the state it reads is set up by the planner's ``_begin``."""

    env: LinkageEnv
    closure: Closure
    limits: ObjectLimits
    p: int
    replan: int
    load_margin: float
    rollout_steps: int
    filtered: int
    guard_checks: int
    _left: int
    _width: FloatArray
    _lo: FloatArray
    _hi: FloatArray
    _step_limit: FloatArray
    _moving: FloatArray
    _last_qo: FloatArray
    _rng: np.random.Generator

    def _act(self, plan: Plan | None, world: Any = None,
             moving: FloatArray | None = None) -> Action | None:
        """The action that drives along the plan from the (true) state of ``world`` (default
        the environment's), whose object joints moved by ``moving`` (p,) in the last step; a
        brake if no partition can; None if the step would carry a joint into a stop's margin,
        or if a joint is already moving faster than ``WHIP`` times its rate limit or would
        coast into a stop's margin."""
        if plan is None:
            return None
        d, sign, speed = plan
        world = world or self.env._sim()
        qa, qo = world.joint_positions(), world.object_joints()
        drive = (None if speed == 0.0
                 else self.closure.drive(qa, qo, d * self._width, sign))
        if drive is None:
            return self._brake(world)
        subset, u, _, obj = drive
        if moving is not None and np.any(self._runaway(qo, moving) & (obj * moving > 0.0)):
            return None  # it would keep driving a whipping or coasting joint on
        speed = self._stop_speed(qo, obj, speed)
        if speed < MIN_SPEED:
            return None
        pas = np.zeros(N_JOINTS, dtype=np.int8)
        move = np.zeros(N_JOINTS, dtype=np.float32)
        pas[list(subset)] = 1
        move[list(subset)] = np.clip(u * speed, -1.0, 1.0)
        return {"pas": pas, "move": move}

    def _stop_speed(self, qo: FloatArray, rate: FloatArray, speed: float) -> float:
        """The largest speed fraction, up to ``speed``, at which a step's motion (at
        ``rate`` per unit of top speed, with ``LOOKAHEAD`` for the servos' lag) keeps every
        joint moving toward a stop out of that stop's margin."""
        if not self.p:
            return speed
        reach = rate * self.env.robot.actuation.max_speed * self.env.robot.actuation.control_period
        reach = LOOKAHEAD * reach
        room = np.where(reach > 0.0, self._hi - qo, qo - self._lo)
        need = np.abs(reach)
        limits = np.where(need > 0.0, np.maximum(room, 0.0) / np.maximum(need, 1e-12), np.inf)
        return float(min(speed, np.min(limits)))

    def _runaway(self, qo: FloatArray, moving: FloatArray) -> np.ndarray:
        """Per hidden joint: whether it is whipping (moved more than ``WHIP`` times its rate
        limit in the last step) or coasting into a stop's margin (``LOOKAHEAD`` steps of its
        last step's motion)."""
        if not self.p:
            return np.zeros(0, dtype=bool)
        ahead = qo + LOOKAHEAD * moving
        coasting = ((ahead < self._lo) & (moving < 0.0)) | ((ahead > self._hi) & (moving > 0.0))
        return (np.abs(moving) > WHIP * self._step_limit) | coasting

    def _brake(self, world: Any = None, factor: float = BRAKE,
               partition: np.ndarray | None = None) -> Action:
        """Slow ``partition`` (default the one in force; every joint if none is) to ``factor``
        of its joints' present rates: a stop from full speed within one step loads the object
        most (:meth:`_filtered` picks the factor when a step's trial overloads)."""
        world = world or self.env._sim()
        partition = self.env.partition if partition is None else partition
        pas = (partition if partition.any() else np.ones(N_JOINTS, dtype=bool)).astype(np.int8)
        rates = world.joint_velocities() / self.env.robot.actuation.max_speed
        move = np.where(pas.astype(bool), np.clip(factor * rates, -1.0, 1.0), 0.0)
        return {"pas": pas, "move": move.astype(np.float32)}

    def _trial(self, action: Action, world: Any) -> float:
        """The peak load (over the object's true thresholds) of ``action`` and a brake after
        it, ``FILTER_STEPS`` steps in all, in a copy of ``world``."""
        trial = copy.deepcopy(world)
        limits = (self.limits.damage_force, self.limits.damage_torque)
        top = self.env.robot.actuation.max_speed
        load = 0.0
        for i in range(FILTER_STEPS):
            step = action if i == 0 else self._brake(trial, partition=action["pas"])
            trial.step(step["pas"].astype(bool), step["move"].astype(float) * top, limits)
            self.rollout_steps += 1
            force, torque = trial.peak
            load = max(load, force / limits[0], torque / limits[1])
        return load

    def _filtered(self, action: Action, world: Any) -> Action:
        """``action`` if its trial (:meth:`_trial`) keeps the load under ``load_margin``;
        else whichever of it and the brakes at ``BRAKE_FACTORS`` of the present rates loads
        the object least in its trial."""
        load = self._trial(action, world)
        if load <= self.load_margin:
            return action
        self.filtered += 1
        best = (load, action)
        for factor in BRAKE_FACTORS:
            brake = self._brake(world, factor=factor)
            trial = self._trial(brake, world)
            if trial < best[0]:
                best = (trial, brake)
        self._left = 0  # plan again from wherever the brake leaves the chain
        return best[1]

    def _safe(self, plan: Plan) -> bool:
        """Whether the plan's closed-loop drive keeps the peak load under ``load_margin`` of
        the object's true thresholds for ``replan + 1`` steps in a copy of the true world."""
        world = copy.deepcopy(self.env._sim())
        limits = (self.limits.damage_force, self.limits.damage_torque)
        top = self.env.robot.actuation.max_speed
        moving = self._moving
        for _ in range(self.replan + 1):
            before = world.object_joints()
            action = self._act(plan, world, moving) or self._brake(world)
            world.step(action["pas"].astype(bool), action["move"].astype(float) * top, limits)
            moving = world.object_joints() - before
            self.rollout_steps += 1
            force, torque = world.peak
            if max(force / limits[0], torque / limits[1]) > self.load_margin:
                return False
        return True

    def _near_claim(self) -> bool:
        posterior = self.env.identifier.posterior
        std = posterior.std_array()
        if posterior.structure is None or std is None:
            return False
        return worst_std_ratio(posterior.structure, std) <= GUARD_RATIO

    def _claims_falsely(self, action: Action) -> bool:
        """Whether ``action`` would end the episode in a false identification, tried in a copy
        of the whole environment (identifier included) whose sensors draw fresh noise."""
        env = copy.deepcopy(self.env)
        env.np_random = np.random.default_rng(self._rng.integers(2**63))
        env.step(action)
        self.rollout_steps += 1
        self.guard_checks += 1
        return bool(env._identified and not env.identification_right())
