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
from ...identification.online.samples import MIN_SAMPLES
from ...identification.scoring import IDENTIFIED_PROBABILITY
from ...identification.se2 import FloatArray, wrap_angle
from ..base import ObservedBelief, ScriptedAgent, make_action
from ..contract import Action, Observation
from ..motion import govern, pas_mask
from .hidden import CREEP_RATE, HiddenModel
from .prediction import (
    ClosurePredictor,
    _partitions,
    _wrap_joints,
    whitened_blocks,
    worst_ratio_and_logdet,
)
from .risk import MIN_SPEED, SPEED_DROP, RiskGovernor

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

EARLY_LEASH = 0.5
"""Fraction of the prior's stop clearance (:class:`~.hidden.HiddenModel`) the relative pose may
move from its start before the first belief: past it ``EARLY_PAS`` turns back.  A slide moves
the pose by its own travel and a lone revolute joint turns it by its own angle, so the leash
keeps such a chain clear of its stops before any joint can be tracked; half the clearance
leaves room for the ramped reversal's overshoot."""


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
        self.hidden = HiddenModel(self.prior, self.robot.actuation.strain_effort)
        self.presses = self.hidden.presses()
        self.pressed = False  # the last action was a press
        self.settling = False  # the chain is being brought to rest for the presses
        self.relaxing = False  # the plan is a relaxing move after a strain
        self.strayed = False  # an object joint ran past its known range faster than a creep
        self.early_sign = 1.0  # direction of EARLY_MOVE, turned back at the leash
        self.early_reach = 0.0  # the relative pose's last distance from its start, in leashes
        # the belief's structure and the object joints' range known to be free of stops, and
        # its zone about the start (low, high), as of the last plan
        self.known: tuple[str, tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]] | \
            None = None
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
        still = self.steps >= MIN_SAMPLES and not self._jointed()
        if (not self.presses.active and not self.settling
                and self.hidden.press_due(belief, self._in_zone(), still)):
            self.settling = True
        if self.settling and self.plan is not None and np.any(self.move):
            # come to rest before pressing: stiff servos that lock a moving chain at once load
            # it with its momentum, more than a press does
            pas = self.plan[0]
            self.move = self.move + np.clip(-self.move, -RAMP, RAMP)
            return make_action(pas_mask(pas), self.move * pas_mask(pas))
        if self.settling:
            self.settling = False
            self.presses.start()
        if self.presses.active and self.strayed:
            self.presses.left = 0  # the presses move the chain: none may run it past its range
        if self.presses.active:  # the presses back off on their own; plan afresh after them
            self.plan, self.move, self.pressed = None, np.zeros(N_JOINTS), True
            return self.presses.act(obs)
        pressed, self.pressed = self.pressed, False
        response = (self.risk.update(obs, pas_now, self.move * pas_now)
                    if self.steps and not pressed else "")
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
            self.relaxing = True
        if belief is not None:
            self.mobility = len(belief.structure) + 1
        if self.strayed and not self.relaxing:
            self.left = 0  # the chain ran past its known range faster than a creep: plan again
            self.risk.speed = max(MIN_SPEED, self.risk.speed * SPEED_DROP)
        if self.left <= 0 or self.plan is None:
            self.relaxing = False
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
        seen = self._seen(structure, x)
        past = self._past_information(structure, x, seen)
        worst0, logdet0 = worst_ratio_and_logdet(structure, past)
        k = max(1, chain_model(structure).n_params)
        uncertain = 1.0 - belief.probability if belief.probability < IDENTIFIED_PROBABILITY \
            else 0.0
        best, best_score = None, -math.inf
        m = len(structure) + 1
        stops = [s[:3] for s in self.stops.get(structure, []) if s[3] > self.steps]
        visited = (seen.min(axis=0), seen.max(axis=0)) if len(seen) else None
        known = self.hidden.known(structure, seen[0], visited)
        self.known = (structure, known, self.hidden.known(structure, seen[0], None))
        for pas in _partitions(m):
            for signs in itertools.product((-1.0, 1.0), repeat=m):
                if self.barred.get((pas, signs), -1) > self.steps:
                    continue
                rates = np.array(signs) * self.risk.speed
                out = self.predictor.rollout(structure, x, q_arm, q_obj, pas, rates, HORIZON,
                                             stops, visited, known, CREEP_RATE)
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
        if best is None:  # nothing planned keeps clear: a loose move, slowly
            pas, moves = self._single(obs)
            return pas, RELAX_SPEED * moves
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
        self.strayed = False
        if belief is None or not belief.structure:
            self.history.clear()
            return
        if self.history and self.history[-1][0] != belief.structure:
            self.history.clear()
        z = self.predictor.pose(np.asarray(obs["joint_pos"], dtype=float))
        guess = self.history[-1][1] if self.history else None
        q = self.predictor.object_joints(belief.structure, belief.x(), z, guess)
        if guess is not None and self.known is not None and self.known[0] == belief.structure:
            low, high = self.known[1]
            beyond = (q < low) | (q > high)
            self.strayed = self.hidden.outran(belief.structure, q - guess, beyond,
                                              self.predictor.period)
        self.history.append((belief.structure, q))
        del self.history[:-STOP_WINDOW - 1]

    def _learn_stop(self) -> bool:
        """After a strain: record a stop for every object joint that was moving into it
        (True if there was one).  A joint's two stops are at least twice the prior's
        clearance apart, so a stop learned the other way within that of the new one was
        wrong (a strain read as a stop) and is forgotten: no joint is boxed in."""
        if len(self.history) <= STOP_WINDOW:
            return False
        structure, now = self.history[-1]
        moved = _wrap_joints(structure, now - self.history[0][1])
        found = False
        stops = [s for s in self.stops.get(structure, []) if s[3] > self.steps]
        angle = chain_model(structure).angle_joints
        for j in np.flatnonzero(np.abs(moved) > STOP_MOTION):
            direction = float(np.sign(moved[j]))
            travel = 2.0 * self.hidden.clearance[0 if angle[j] else 1]
            stops = [s for s in stops if s[0] != j or s[2] == direction
                     or abs(s[1] - float(now[j])) >= travel]
            stops.append((int(j), float(now[j]), direction, self.steps + STOP_MEMORY))
            found = True
        self.stops[structure] = stops
        return found

    def _in_zone(self) -> bool:
        """Whether the tracked object joints lie in the zone about the start (as of the last
        plan), where no press can carry them into a stop."""
        if self.known is None or not self.known[0]:  # nothing planned yet, or no joints
            return True
        if not self.history or self.history[-1][0] != self.known[0]:
            return False
        low, high = self.known[2]
        joints = self.history[-1][1]
        return bool(np.all((joints >= low) & (joints <= high)))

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
        early = [(EARLY_PAS, tuple(sign * v for v in EARLY_MOVE)) for sign in (1.0, -1.0)]
        if not self.fallback and all(self.barred.get(e, -1) <= self.steps for e in early):
            reach = self._reach()
            if reach > 1.0 and reach > self.early_reach:
                self.early_sign = -self.early_sign
            self.early_reach = reach
            return EARLY_PAS, EARLY_SPEED * self.early_sign * np.array(EARLY_MOVE)
        self.fallback = True
        key = ((self.single,), (1.0,))
        if self.barred.get(key, -1) > self.steps:
            self.single = (self.single + 1) % N_JOINTS
        return (self.single,), np.array([1.0])

    def _jointed(self) -> bool:
        """Whether the relative pose has moved since the episode began (the object has
        joints): by more than ``JOINTED_MOTION`` (m; angles through the angle lever)."""
        return bool(self.poses) and moved(self.poses[-1], self.poses[0], JOINTED_MOTION)

    def _reach(self) -> float:
        """How far the relative pose is from its start, in units of ``EARLY_LEASH`` of the stop
        clearance (translation against a slide's, rotation against a revolute joint's)."""
        if not self.poses:
            return 0.0
        d = self.poses[-1] - self.poses[0]
        turn = abs(float(wrap_angle(d[2])))
        revolute, slide = self.hidden.clearance
        return max(float(np.hypot(d[0], d[1])) / slide, turn / revolute) / EARLY_LEASH

    def _seen(self, structure: str, x: FloatArray) -> FloatArray:
        """The object's joint variables (l, p) at every relative pose kept, under the belief
        (the first is the start)."""
        model = chain_model(structure)
        if not model.p:
            return np.zeros((len(self.poses), 0))
        return np.nan_to_num(initial_joints(model, x, np.array(self.poses)))

    def _past_information(self, structure: str, x: FloatArray,
                          seen: FloatArray) -> FloatArray:
        """The reduced information of the poses kept about the belief's constants, at the joint
        variables ``seen`` there."""
        k = chain_model(structure).n_params
        if not self.poses or k == 0:
            return np.zeros((k, k))
        a, b = whitened_blocks(structure, x, seen, np.array(self.whiten))
        return reduced_information(a, b)
