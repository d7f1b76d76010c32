"""The info-gain explorer itself: probe, plan by expected information gain per step, act
under the risk bound, re-plan (see :mod:`kinexplore.baselines.info_gain`)."""

from __future__ import annotations

import itertools
import math

import numpy as np

from ...constants import N_JOINTS
from ...envs.prior import PublicPrior
from ...identification.block_solver import reduced_information
from ...identification.chain import DEFAULT_CANDIDATES, chain_model
from ...identification.initial import initial_joints
from ...identification.kinematics import DualArmRobot
from ...identification.online import moved
from ...identification.scoring import IDENTIFIED_PROBABILITY
from ...identification.se2 import FloatArray
from ..base import ObservedBelief, ScriptedAgent, make_action
from ..contract import Action, Observation
from ..motion import govern, pas_mask
from .prediction import (
    ClosurePredictor,
    _partitions,
    _wrap_joints,
    whitened_blocks,
    worst_ratio_and_logdet,
)
from .risk import RiskGovernor

HORIZON = 6
"""Steps an action is predicted over and held for before the next plan."""

D_WEIGHT = 0.1
"""Weight of the D-optimal gain (log det per constant) beside the worst-std gain."""

STRUCTURE_WEIGHT = 1.0
"""Weight of the structure term (per radian of predicted object-joint travel per step)."""

BAR_STEPS = 30
"""Steps a (partition, direction) that strained is barred from being chosen."""

TRANSIENT_STEPS = 3
"""Steps after a change of partition during which a strain may be the hand-over transient
(the new primary joints taking up the chain's motion); later it is always a stall."""

RAMP = 0.25
"""Largest change of a joint's normalized move per step: a reversal at full speed then takes
8 steps, which keeps the servos' acceleration torques well under the strain effort."""

STOP_MOTION = 2e-3
"""An object joint that moved more than this (rad or m) over the last ``STOP_WINDOW`` steps
before a strain is taken to have met a stop in that direction."""

STOP_WINDOW = 3
"""Steps over which an object joint's motion into a strain is measured."""

STOP_MEMORY = 100
"""Steps a learned stop is remembered (it was learned under an estimate that moves on)."""

RELAX_STEPS = 3
"""Steps of the relaxing move after a strain, before the next plan."""

RELAX_SPEED = 0.3
"""Normalized speed of the relaxing move."""

PROBE_PAS = (1,)
"""The one primary joint (arm 1's elbow) that probes the object at the first steps: a rigid
object moves with it as a whole (its relative pose stays), an object with joints gives."""

JOINTED_MOTION = 2e-3
"""m (angles through the angle lever): relative-pose motion that shows the object has joints,
some twenty times the pose noise of the default encoders."""

EARLY_PAS = (1, 3)
"""The primary joints before the identifier's first fit: both elbows.  Two primary joints
constrain a one-joint chain exactly (its first fit then sees motion the closure determines);
a rigid object strains at once and the agent backs off to one joint; a two-joint chain is
loose by one and swings.  Chosen on development seeds 5000-5029 among (0,), (0, 2), (0, 1)
and (1, 3) with both sign patterns (median steps: 13 here, 14 for (0, 1) turning together,
20.5-22 for the rest)."""

EARLY_SPEED = 0.6
"""Speed scale of ``EARLY_PAS`` before a belief: with no range seen yet, a one-joint chain
driven at the top speed meets its unknown stop with the servos' torque saturated within a
step (Linkage-v0 seed 5048 broke so at step 6); at 0.6 the torque builds over steps, which
the risk governor sees."""

EARLY_MOVE = (1.0, -1.0)
"""Directions of ``EARLY_PAS`` (the elbows turn opposite ways, so the hands move apart and
together without turning the object as a whole)."""


class InfoGainAgent(ScriptedAgent):
    """Model-predictive exploration by expected information gain per step under a learned
    effort margin (see :mod:`kinexplore.baselines.info_gain`)."""

    name = "info-gain"

    def __init__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = DEFAULT_CANDIDATES,
                 prior: PublicPrior | None = None) -> None:
        super().__init__(robot, seed=seed, candidates=candidates, prior=prior)
        self.predictor = ClosurePredictor(robot)

    def reset(self) -> None:
        super().reset()
        self.risk = RiskGovernor(self.robot.actuation.strain_effort,
                                 self.robot.actuation.max_speed)
        self.poses: list[FloatArray] = []  # the relative poses kept
        self.whiten: list[FloatArray] = []  # the inverse Cholesky factor of each one's noise
        self.last_joints: FloatArray | None = None
        self.plan: tuple[tuple[int, ...], FloatArray] | None = None  # partition, moves
        self.left = 0
        self.barred: dict[tuple[tuple[int, ...], tuple[float, ...]], int] = {}
        self.single = 0  # the joint driven before the first belief
        self.fallback = False
        self.age = 0  # steps since the partition last changed
        self.expected = (math.inf, math.inf)  # worst std/tolerance before and after the plan
        self.move = np.zeros(N_JOINTS)  # the last normalized move commanded
        self.trace: list[dict[str, float | str]] = []
        # learned stops by structure: (joint, value, direction +1 or -1, step it expires)
        self.stops: dict[str, list[tuple[int, float, float, int]]] = {}
        self.history: list[tuple[str, FloatArray]] = []  # (structure, object joints) per step
        # by structure: the least and greatest value each object joint has been seen at
        self.visited: dict[str, tuple[FloatArray, FloatArray]] = {}

    def observe(self, obs: Observation) -> None:
        q = np.asarray(obs["joint_pos"], dtype=float)
        if self.last_joints is None or float(np.max(np.abs(q - self.last_joints))) > 1e-3:
            self.poses.append(self.predictor.pose(q))
            self.whiten.append(self.predictor.whitening(q[None])[0])
            self.last_joints = q

    def act(self, obs: Observation) -> Action:
        belief = self.belief(obs)
        pas_now = np.asarray(obs["pas"], dtype=np.int8)
        self._track(obs, belief)
        response = self.risk.update(obs, pas_now, self.move * pas_now) if self.steps else ""
        if response == "fast" and self.age > TRANSIENT_STEPS:
            response = "stall"  # past the hand-over transient, a strain is the object's doing
        self.age += 1
        if response == "stall" and self.plan is not None:
            pas, signs = self.plan
            if not self._learn_stop():
                self.barred[(pas, tuple(float(v) for v in np.sign(signs)))] = \
                    self.steps + BAR_STEPS
            self.plan = self._relax(obs, pas_now)
            self.move = np.zeros(N_JOINTS)
            self.left = RELAX_STEPS
        if belief is not None:
            self.mobility = len(belief.structure) + 1
        if self.left <= 0 or self.plan is None:
            before = self.plan
            self.plan = self.choose(obs, belief)
            self.left = HORIZON if belief is not None else 1  # probing: decide every step
            if before is None or before[0] != self.plan[0]:  # hand over at the current rates
                self.age = 0
                vel = np.asarray(obs["joint_vel"], dtype=float) / self.robot.actuation.max_speed
                self.move = np.clip(vel, -1.0, 1.0)
        self.left -= 1
        pas, signs = self.plan
        target = np.zeros(N_JOINTS)
        target[list(pas)] = signs * self.risk.speed
        self.move = self.move + np.clip(target - self.move, -RAMP, RAMP)
        move = self.move * pas_mask(pas)
        self.trace.append({"step": float(self.steps), "margin": self.risk.margin,
                           "effort": self.risk.last, "pas": "".join(map(str, pas))})
        return govern(make_action(pas_mask(pas), move), obs)

    # -- planning -----------------------------------------------------------------------------

    def choose(self, obs: Observation,
               belief: ObservedBelief | None) -> tuple[tuple[int, ...], FloatArray]:
        """The action with the best predicted information gain per step."""
        if belief is None or not belief.structure and len(self.poses) < 3:
            return self._single(obs)
        structure, x = belief.structure, belief.x()
        q_arm = np.asarray(obs["joint_pos"], dtype=float)
        z = self.predictor.pose(q_arm)
        q_obj = self.predictor.object_joints(structure, x, z, None)
        past = self._past_information(structure, x)
        worst0, logdet0 = worst_ratio_and_logdet(structure, past)
        k = max(1, chain_model(structure).n_params)
        uncertain = 1.0 - belief.probability if belief.probability < IDENTIFIED_PROBABILITY \
            else 0.0
        best, best_score = None, -math.inf
        m = len(structure) + 1
        stops = [s[:3] for s in self.stops.get(structure, []) if s[3] > self.steps]
        for pas in _partitions(m):
            for signs in itertools.product((-1.0, 1.0), repeat=m):
                if self.barred.get((pas, signs), -1) > self.steps:
                    continue
                rates = np.array(signs) * self.risk.speed
                out = self.predictor.rollout(structure, x, q_arm, q_obj, pas, rates, HORIZON,
                                             stops, self.visited.get(structure))
                if out is None:
                    continue
                arms, objs, factor = out
                score = 0.0
                if k and chain_model(structure).n_params:
                    a, b = whitened_blocks(structure, x, objs, self.predictor.whitening(arms))
                    info = past + reduced_information(a, b)
                    worst, logdet = worst_ratio_and_logdet(structure, info)
                    score = self._gain(worst0, logdet0, worst, logdet, k)
                if objs.shape[1]:
                    travel = float(np.max(np.abs(objs[-1] - q_obj)))
                    score += STRUCTURE_WEIGHT * uncertain * travel
                score /= HORIZON
                if score > best_score:
                    best, best_score = (pas, np.array(signs) * factor), score
                    self.expected = (worst0, worst if k else 0.0)
        if best is None:
            return self._single(obs)
        return best

    def _relax(self, obs: Observation,
               pas: np.ndarray) -> tuple[tuple[int, ...], FloatArray]:
        """After a strain: only the most strained primary joint stays primary (one primary joint
        is never over-constrained) and moves away from its effort, the others comply."""
        effort = np.asarray(obs["joint_effort"], dtype=float) * pas.astype(bool)
        joint = int(np.argmax(np.abs(effort)))
        return (joint,), np.array([-RELAX_SPEED * float(np.sign(effort[joint]) or 1.0)])

    def _track(self, obs: Observation, belief: ObservedBelief | None) -> None:
        """Keep the object's joint variables under the top structure, step by step."""
        if belief is None or not belief.structure:
            self.history.clear()
            return
        if self.history and self.history[-1][0] != belief.structure:
            self.history.clear()
        z = self.predictor.pose(np.asarray(obs["joint_pos"], dtype=float))
        guess = self.history[-1][1] if self.history else None
        q = self.predictor.object_joints(belief.structure, belief.x(), z, guess)
        self.history.append((belief.structure, q))
        low, high = self.visited.get(belief.structure, (q, q))
        self.visited[belief.structure] = (np.minimum(low, q), np.maximum(high, q))
        del self.history[:-STOP_WINDOW - 1]

    def _learn_stop(self) -> bool:
        """After a strain: record a stop for every object joint that was moving into it
        (True if there was one)."""
        if len(self.history) <= STOP_WINDOW:
            return False
        structure, now = self.history[-1]
        moved = _wrap_joints(structure, now - self.history[0][1])
        found = False
        stops = [s for s in self.stops.get(structure, []) if s[3] > self.steps]
        for j in np.flatnonzero(np.abs(moved) > STOP_MOTION):
            stops.append((int(j), float(now[j]), float(np.sign(moved[j])),
                          self.steps + STOP_MEMORY))
            found = True
        self.stops[structure] = stops
        return found

    @staticmethod
    def _gain(worst0: float, logdet0: float, worst: float, logdet: float, k: int) -> float:
        """Drop of log(worst std / tolerance) plus the weighted D-optimal gain per constant."""
        d_gain = D_WEIGHT * (logdet - logdet0 if math.isfinite(logdet0) else logdet) / k
        if not (math.isfinite(worst0) and math.isfinite(worst) and worst > 0):
            return d_gain
        return math.log(worst0 / worst) + d_gain

    def _single(self, obs: Observation) -> tuple[tuple[int, ...], FloatArray]:
        """Before a belief: ``PROBE_PAS`` alone until the relative pose moves (a rigid object
        never makes it move, and one primary joint holds it exactly), then ``EARLY_PAS``
        driven by ``EARLY_MOVE``; once that strains, one joint at a time (never
        over-constrained), the next one after each strain."""
        if not self.fallback and not self._jointed():
            return PROBE_PAS, np.array([1.0])
        early = (EARLY_PAS, EARLY_MOVE)
        if not self.fallback and self.barred.get(early, -1) <= self.steps:
            return EARLY_PAS, EARLY_SPEED * np.array(EARLY_MOVE)
        self.fallback = True
        key = ((self.single,), (1.0,))
        if self.barred.get(key, -1) > self.steps:
            self.single = (self.single + 1) % N_JOINTS
        return (self.single,), np.array([1.0])

    def _jointed(self) -> bool:
        """Whether the relative pose has moved since the episode began (the object has
        joints): by more than ``JOINTED_MOTION`` (m; angles through the angle lever)."""
        return bool(self.poses) and moved(self.poses[-1], self.poses[0], JOINTED_MOTION)

    def _past_information(self, structure: str, x: FloatArray) -> FloatArray:
        model = chain_model(structure)
        k = model.n_params
        if not self.poses or k == 0:
            return np.zeros((k, k))
        z = np.array(self.poses)
        q = np.nan_to_num(initial_joints(model, x, z)) if model.p else np.zeros((len(z), 0))
        a, b = whitened_blocks(structure, x, q, np.array(self.whiten))
        return reduced_information(a, b)
