"""The oracle's planner: information per step at the truth, re-planned as it goes."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from ...baselines.contract import Action, Observation
from ...baselines.motion import Backoff, Presses
from ...constants import N_JOINTS
from ...envs.linkage_env import LinkageEnv
from ...envs.robot import POSE_NOISE_FLOOR
from ...identification.scoring import (
    ANGLE_LEVER,
    IDENTIFIED_PROBABILITY,
    POSITION_TOLERANCE,
    PRIOR_STD,
    STD_FRACTION,
)
from ...identification.se2 import FloatArray
from ..evaluation.privileged import ORACLE_NAME, PrivilegedAgentError
from .closure import Closure, object_limits
from .safety import Plan, SafeDrive

__all__ = ["ORACLE", "Oracle", "OracleFactory"]

GOAL_FRACTION = 0.9
"""The planner aims at worst std ratios of this fraction of the identification test's
``STD_FRACTION``, so that the identifier's own std (which is computed at its estimate, not at
the truth) is under the test's when the prediction says it is."""

COVERAGE = 0.6
"""Fraction of each hidden joint's travel the planner seeks to have covered while the structure
is undecided: a rival structure is told apart by how far each joint moves (a slide moved 2 cm
passes for a revolute joint of long radius; on 24 two-joint seeds, without this term the true
structure's probability stalled at 0.95-0.98 for 20 steps after the constants were known)."""

COVERAGE_WEIGHT = 1.0
"""Weight of the coverage shortfall (a sum of log ratios) against the std cost (log ratios)."""

COMMIT = 0.05
"""Cost bonus (log std ratio) of the direction being driven at a re-plan: a sweep goes on to
the stop's margin unless another direction is clearly better (without it, a 6 cm slide with
stiction was dithered over its middle 1.7 cm and not identified in 500 steps, seed 30023 of
the hard tier)."""


PRESS_INTERVAL = 20
"""Steps the oracle drives between two rounds of presses (:class:`~...baselines.motion.
Presses`): on an object whose joints may stick, once its constants are known it presses the
locked chain until the identifier's judge has seen loads that rule out a stuck joint."""


class Oracle(SafeDrive):
    """The privileged model-predictive explorer: the measured limit of the benchmark.

    It reads the hidden linkage (structure, constants, joint stops) and the object's damage
    thresholds, and plans in three layers:

    **Drive (the true mobility, closed loop).**  Knowing the structure, it commands exactly
    m = p + 1 primary joints, so the chain is neither loose nor fighting itself.  For a wanted
    direction d of the object's joint rates, the closure J_a dqa = B dqo fixes every other
    joint's rate given the primary ones; of the partitions of size m that are not near a
    singular pose, it takes the one and the rates (|move| <= 1, the chain's remaining free
    motion chosen by a small linear program) that move the object's joints fastest along d.
    This is re-solved at every step from the true state, so the object follows d.

    **Plan (information per step, re-planned every ``replan`` steps).**  Candidates are
    ``directions`` directions on the circle of the object's joint space (in units of each
    joint's travel; +-1 for one joint; the free motion's two senses for a rigid object).  Each
    is rolled out kinematically for ``horizon`` steps until it would enter a stop's margin
    (``stop_margin`` of the travel) or a singular pose.  Its cost is what the rolled-out poses
    add to the Fisher information at the truth (every kept sample so far included, each pose
    whitened by its encoder noise through the arms' kinematics, the joint variables eliminated
    as the identifier does, the identifier's prior added): the step at which the worst
    constant's predicted std reaches ``GOAL_FRACTION`` of the test's third of a tolerance, or
    if none does, the log of the worst ratio (plus a fifth of the others' logs) at the end.
    While the identifier has not settled on the true structure, a shortfall of each joint's
    covered travel (``COVERAGE``) is added: the structure entropy falls with how far each joint
    has moved.  The cheapest candidate that passes the safety check is executed.

    **Safety (in a copy of the true simulation).**  Before a plan is taken, its closed-loop
    drive is run for ``replan + 1`` steps in a deep copy of the pymunk world (a copy, not a
    pickle restore, follows the original's substeps); the plan is taken only if the peak load
    stays under ``load_margin`` of the object's true thresholds, else at half speed, else the
    next plan.  While executing, a step that would carry a joint into a stop's margin, or keep
    driving a joint that whips (``WHIP``) or coasts into a margin, re-plans; and every action
    is tried for ``FILTER_STEPS`` steps (itself, then brakes) in a copy of the world before it
    is sent, an overloading one replaced by the least loading brake of ``BRAKE_FACTORS``.
    Where the tier's joints may stick (its public prior has friction), a joint that never
    broke loose looks absent, and the identifier does not claim it absent until the chain has
    held loads that would have broken it loose; so once the constants are known to the goal and
    the identifier does not claim, the oracle presses the locked chain as ``info-seeking`` does
    (:class:`~...baselines.motion.Presses`, every action still tried in a copy of the world),
    every ``PRESS_INTERVAL`` steps until it does.
    Near the end (the identifier's worst std within ``GUARD_RATIO`` tolerances), each action
    is first tried in a copy of the whole environment with fresh sensor noise, and one that
    would end in a false identification is replaced.  The oracle reads the hidden dynamics but
    never the future noise: copies draw their own.

    **Cost.**  Per step about 8 candidates x ``horizon`` kinematic steps / ``replan``, one world
    copy and ``replan + 1`` physics steps per plan, one copy and ``FILTER_STEPS`` physics steps
    per action, and near the end one environment copy and step per guarded action
    (benchmarks/bench_oracle.py measures the ratio to the environment's own steps).

    **What limits it.**  (1) The identifier: the first fit needs ``MIN_SAMPLES`` = 12 poses, so
    no agent identifies before step 11, where the oracle identifies every rigid, one-joint and
    most sliding objects; (2) the arms' top speed (0.5 rad/s) bounds how fast information
    arrives on two-joint chains; (3) the planner is greedy over a short horizon, a constant
    direction per candidate; (4) a confident identification is false whenever some constant's
    error exceeds three reported stds, which calibrated noise makes happen at a small rate for
    every agent; the guard only avoids the predictable ones; (5) the simulated joints give a
    little under load (about 0.1 mm at 25 N), which biases the estimate; (6) its rollouts are
    kinematic: a joint held by stiction, or a narrow stop's margin, cuts a sweep short of what
    was predicted; (7) under the hard tier's noisier encoders a two-joint chain's worst
    std falls as one over the root of the samples, too slowly for the 500-step budget on some
    objects (the docs' benchmarks page gives the measured rates).
    """

    name: ClassVar[str] = ORACLE_NAME
    privileged: ClassVar[bool] = True

    def __init__(self, env: LinkageEnv, *, seed: int | None = None, replan: int = 3,
                 horizon: int = 10, directions: int = 8, load_margin: float = 0.5,
                 stop_margin: float = 0.1, guard: bool = True) -> None:
        if not isinstance(env, LinkageEnv):
            raise PrivilegedAgentError(
                f"the oracle is privileged: it is built by the evaluation harness from the "
                f"unwrapped environment, not from {type(env).__name__} (ask for it by name: "
                f"--agent oracle)")
        if replan < 1 or horizon < replan or directions < 2:
            raise ValueError(f"need 1 <= replan <= horizon and directions >= 2, got "
                             f"replan={replan}, horizon={horizon}, directions={directions}")
        if not 0.0 < load_margin <= 1.0 or not 0.0 <= stop_margin < 0.5:
            raise ValueError(f"need 0 < load_margin <= 1 and 0 <= stop_margin < 0.5, got "
                             f"{load_margin}, {stop_margin}")
        self.env = env
        self.replan, self.horizon, self.n_directions = replan, horizon, directions
        self.load_margin, self.stop_margin, self.guard = load_margin, stop_margin, guard
        self._seed_sequence = np.random.SeedSequence(seed)
        self.reset()

    # -- the agent contract -------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the episode (the truth is read again at the next action)."""
        self._rng = np.random.default_rng(self._seed_sequence.spawn(1)[0])
        self._info: FloatArray | None = None
        self._samples = 0
        self._left = 0
        self._plan: Plan | None = None
        self._alternatives: list[Plan] = []
        self._presses = Presses(Backoff(self.env.robot.actuation.strain_effort))
        self._may_stick = self.env.prior.breakaway() is not None
        self._since_press = 0
        self.rollout_steps = 0  # physics steps run in copies
        self.filtered = 0  # actions replaced by a brake after their trial
        self.guard_checks = 0

    def found_mobility(self) -> int | None:
        """None: the oracle does not search for the mobility, it reads it."""
        return None

    def predict(self, observation: Observation, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Action, Any]:
        if self._info is None:
            self._begin()
        self._absorb()
        self._since_press += 1
        if self._press_due():
            self._presses.start()
            self._since_press = 0
        if self._presses.active:
            world = self.env._sim()
            self._plan = None  # a fresh plan from where the presses leave the chain
            self._last_qo = world.object_joints()
            return self._filtered(self._presses.act(observation), world), state
        if self._left <= 0 or self._plan is None:
            self._replan()
        self._left -= 1
        world = self.env._sim()
        qo = world.object_joints()
        self._moving = qo - self._last_qo
        self._last_qo = qo
        action = self._act(self._plan, world, self._moving)
        if action is None:  # heading into a stop's margin or whipping: plan again from here
            self._replan()
            action = (self._act(self._plan, world, self._moving)
                      or self._brake(world))
        action = self._filtered(action, world)
        if self.guard and self._near_claim() and self._claims_falsely(action):
            for plan in self._alternatives:
                other = self._act(plan, world, self._moving)
                if other is not None and self._safe(plan) and not self._claims_falsely(other):
                    self._plan = plan
                    return self._filtered(other, world), state
        return action, state

    def _press_due(self) -> bool:
        """Whether to press now: the tier's joints may stick (its public prior has friction:
        a joint the object does not have may then be one that stuck), the constants are known to
        the goal, the identifier does not claim, and ``PRESS_INTERVAL`` steps have passed since
        the last presses."""
        return (self._may_stick and not self._presses.active
                and self._since_press >= PRESS_INTERVAL
                and not self.env.identifier.posterior.confident
                and (self.model.n_params == 0 or self._info is not None
                     and float(np.max(self._ratios(self._info))) <= self._goal))

    # -- the truth and the information so far -------------------------------------------------

    def _begin(self) -> None:
        env = self.env
        self.closure = Closure(env)
        self.structure = env._truth().structure
        self.model = self.closure.model
        self.p = self.closure.p
        self.limits = object_limits(env)
        self._scale = np.where(self.model.angle_params, ANGLE_LEVER, 1.0)
        self._prior = np.diag((self._scale / PRIOR_STD) ** 2)
        k = self.model.n_params
        self._info = np.zeros((k, k))
        self._noise = env.noise.position
        self._goal = GOAL_FRACTION * STD_FRACTION
        stops = np.array(self.limits.stops, dtype=float).reshape(self.p, 2)
        self._width = stops[:, 1] - stops[:, 0]
        self._lo = stops[:, 0] + self.stop_margin * self._width
        self._hi = stops[:, 1] - self.stop_margin * self._width
        start = env._sim().object_joints()
        self._seen = (start.copy(), start.copy())
        self._last_qo, self._moving = start.copy(), np.zeros(self.p)
        actuation = env.robot.actuation
        self._step_limit = (self.closure.rate_limit * actuation.max_speed
                            * actuation.control_period)
        if self.p == 0:
            self._candidates = [(np.zeros(0), s) for s in (1.0, -1.0)]
        elif self.p == 1:
            self._candidates = [(np.array([s]), 1.0) for s in (1.0, -1.0)]
        else:
            angles = 2 * math.pi * np.arange(self.n_directions) / self.n_directions
            self._candidates = [(np.array([math.cos(a), math.sin(a)]), 1.0) for a in angles]

    def _absorb(self) -> None:
        """Add the information of the pose the identifier kept at the last step, if it kept
        one (at the true joints: the information is the truth's)."""
        n = self.env.identifier.n_samples
        if n > self._samples and self._info is not None:
            world = self.env._sim()
            qa, qo = world.joint_positions()[None, :], world.object_joints()[None, :]
            self._info = self._info + self._information(qa, qo).sum(axis=0)
            self._samples = n
            self._seen = (np.minimum(self._seen[0], qo[0]), np.maximum(self._seen[1], qo[0]))

    def _information(self, qa: FloatArray, qo: FloatArray) -> FloatArray:
        """Each pose's reduced information (l, k, k) about the constants, at the truth, for
        arm joints qa (l, 4) and object joints qo (l, p): whitened by the encoder noise carried
        through the arms' kinematics, the pose's joint variables eliminated."""
        k, p, n = self.model.n_params, self.p, len(qa)
        if k == 0 or n == 0:
            return np.zeros((n, k, k))
        _, a, b = self.model.evaluate_planes(self.closure.x, np.ascontiguousarray(qo.T))
        jac = np.array([self.closure.kin.with_jacobian(q)[1] for q in qa])  # (l, 3, 4)
        cov = (self._noise**2 * jac @ jac.transpose(0, 2, 1)
               + POSE_NOISE_FLOOR**2 * np.eye(3))
        w = np.linalg.inv(np.linalg.cholesky(cov))  # (l, 3, 3)
        aw = w @ a.transpose(2, 1, 0)  # (l, 3, k)
        if not p:
            return aw.transpose(0, 2, 1) @ aw
        bw = w @ b.transpose(2, 1, 0)  # (l, 3, p)
        btb = bw.transpose(0, 2, 1) @ bw + 1e-12 * np.eye(p)
        proj = np.eye(3) - bw @ np.linalg.solve(btb, bw.transpose(0, 2, 1))
        return aw.transpose(0, 2, 1) @ proj @ aw

    def _ratios(self, info: FloatArray) -> FloatArray:
        """Each constant's predicted std over its tolerance, given the information."""
        try:
            cov = np.linalg.inv(info + self._prior)
        except np.linalg.LinAlgError:
            return np.full(self.model.n_params, PRIOR_STD / POSITION_TOLERANCE)
        return np.sqrt(np.clip(np.diag(cov), 0.0, None)) * self._scale / POSITION_TOLERANCE

    # -- planning -----------------------------------------------------------------------------

    def _rollout(self, d: FloatArray, sign: float) -> tuple[FloatArray, FloatArray]:
        """The arm and object joints (l, 4), (l, p) predicted over the horizon for the
        closed-loop drive along ``d``, until a stop's margin or a singular pose."""
        world = self.env._sim()
        qa, qo = world.joint_positions(), world.object_joints()
        period = self.env.robot.actuation.control_period
        speed = self.env.robot.actuation.max_speed
        direction = d * self._width
        qas: list[FloatArray] = []
        qos: list[FloatArray] = []
        subsets = None
        for _ in range(self.horizon):
            drive = self.closure.drive(qa, qo, direction, sign, subsets)
            if drive is None and subsets is not None:  # the partition nears a singular pose
                drive = self.closure.drive(qa, qo, direction, sign)
            if drive is None:
                break
            subset, _, arm, obj = drive
            subsets = [subset]  # the partition is kept while it can drive
            qa = qa + arm * speed * period
            qo = qo + obj * speed * period
            if self._into_stop(qo, obj):
                break
            qas.append(qa)
            qos.append(qo)
        return (np.array(qas).reshape(len(qas), N_JOINTS),
                np.array(qos).reshape(len(qos), self.p))

    def _into_stop(self, qo: FloatArray, rate: FloatArray) -> bool:
        """Whether a joint is inside a stop's margin and moving further in."""
        return bool(self.p and (np.any((qo < self._lo) & (rate < 0.0))
                                or np.any((qo > self._hi) & (rate > 0.0))))

    def _cost(self, qa: FloatArray, qo: FloatArray) -> float:
        """A predicted path's cost (see the class docstring): below 0 if it reaches the goal
        (the earlier, the lower), else the log shortfall of its worst constant at the end."""
        if self.model.n_params == 0:
            return 0.0
        info = self._info.copy() if self._info is not None else None
        assert info is not None
        for i, extra in enumerate(self._information(qa, qo)):
            info += extra
            if np.max(self._ratios(info)) <= self._goal:
                return (i + 1) / self.horizon - 1.0
        r = np.log(self._ratios(info) / self._goal)
        return float(np.max(r) + 0.2 * np.sum(np.maximum(r, 0.0)))

    def _coverage_shortfall(self, qo: FloatArray) -> float:
        """How far each hidden joint's covered travel (kept samples and the predicted path)
        falls short of ``COVERAGE`` of its travel, as a sum of log ratios."""
        if not self.p or not len(qo):
            return 0.0
        lo = np.minimum(self._seen[0], qo.min(axis=0))
        hi = np.maximum(self._seen[1], qo.max(axis=0))
        covered = np.maximum(hi - lo, 1e-9) / self._width
        return float(np.sum(np.maximum(0.0, np.log(COVERAGE / covered))))

    def _replan(self) -> None:
        """Score every candidate, keep the safe best as the plan, the rest as alternatives."""
        posterior = self.env.identifier.posterior
        undecided = not (posterior.structure == self.structure
                         and posterior.probability >= IDENTIFIED_PROBABILITY)
        current = self._plan[0] if self._plan is not None and self._plan[2] > 0.0 else None
        scored = []
        for d, sign in self._candidates:
            qa, qo = self._rollout(d, sign)
            if not len(qa):
                continue
            cost = self._cost(qa, qo)
            if undecided:
                cost += COVERAGE_WEIGHT * self._coverage_shortfall(qo)
            if d is current:  # the sweep in progress goes on to the stop's margin
                cost -= COMMIT
            elif len(qa) < self.replan:  # a new path cut short ranks after every full one
                cost = math.inf
            scored.append((cost, -len(qa), d, sign))
        scored.sort(key=lambda s: (s[0], s[1]))
        plans = [(d, sign, 1.0) for _, _, d, sign in scored]
        self._plan, self._left = None, self.replan
        for plan in plans:
            for speed in (1.0, 0.5):
                trial = (plan[0], plan[1], speed)
                if self._safe(trial):
                    self._plan = trial
                    break
            if self._plan is not None:
                break
        self._alternatives = [p for p in plans if self._plan is None or p[0] is not self._plan[0]]
        if self._plan is None:
            self._plan = (np.zeros(self.p), 0.0, 0.0)  # nothing safe: hold still


class OracleFactory:
    """The oracle's factory, a
    :class:`~kinexplore.agents.evaluation.privileged.PrivilegedAgentFactory` (picklable, for
    parallel evaluation).  Called as an ordinary factory, with the public robot model, it
    raises."""

    privileged = True
    name = Oracle.name

    def __init__(self, **options: Any) -> None:
        self.options = options

    def __call__(self, env: LinkageEnv, *, seed: int | None = None, **public: Any) -> Oracle:
        if public or not isinstance(env, LinkageEnv):
            raise PrivilegedAgentError(
                "the oracle is privileged and cannot be built from the public robot model: "
                "only the evaluation harness builds it, from the unwrapped environment (ask "
                "for it by name: --agent oracle)")
        return Oracle(env, seed=seed, **self.options)


ORACLE = OracleFactory()
"""The oracle's factory with its default settings."""
