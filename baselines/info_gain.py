"""The model-predictive information-gain explorer (``info-gain``).

At each decision the agent predicts, for every candidate action, the relative poses the action
would produce and scores it by the information those poses would bring about the constants
still least known; it runs the best action for ``HORIZON`` steps while watching the efforts,
and plans again as the belief changes.  It reads the observation and the public robot model
only (``env.unwrapped.robot``: kinematics, actuation, timing), never the hidden linkage.

**Candidate actions.**  An action is a partition (the primary joints, PAS) and a move pattern
(a sign per primary joint, at the top speed times the risk governor's speed scale).  For a
structure with p joints the closed chain has mobility m = p + 1 (eq. 3); with exactly m primary
joints it is neither loose nor over-constrained (section 3.2), so its motion follows from the
kinematics alone: step the primary joints by their commanded rates and solve the closure
z_arms(q_arms) = z_chain(x, q_object) for the secondary arm joints and the object's joint
variables (three equations, three unknowns, Newton's method; :class:`ClosurePredictor`).  The
candidates are every m-joint partition with every sign pattern: 8, 24 or 32 actions.  An action
is ruled out where the closure cannot be solved, an arm comes near its stretched (singular)
elbow, or it would carry an object joint further towards a stop learned earlier; its speed is
scaled down where a secondary joint would swing faster than the brake allows
(:func:`~kinexplore.baselines.motion.govern`), and where an object joint would leave the range
it has been seen to travel faster than ``OBJECT_RATE`` (unknown stops lie beyond that range).

**Prediction under the belief.**  The prediction runs under the belief's leading structure with
the estimate the observation publishes; the observation's probabilities weight the two parts of
the score.  Before the identifier's first fit (no belief yet) the agent probes: one primary
joint (never over-constrained) until the relative pose moves -- a rigid object never makes it
move -- then both elbows (``EARLY_PAS``), which constrain a one-joint chain exactly.

**Score: expected information gain per step.**  J, the reduced Fisher information of the
agent's own pose samples about the leading structure's constants (the joint variables
eliminated as in Method II, each pose whitened by its encoder noise carried through the arms'
kinematics), plus J', that of the predicted poses, gives a predicted covariance (J + J')^-1.
The score is the drop it predicts in log(worst std / tolerance) -- the quantity the confident
identification waits for, a minimum-eigenvalue criterion in tolerance units -- plus
``D_WEIGHT`` times the D-optimal gain (log det per constant), per step.  While the leading
structure is below the identification probability, a structure term adds the predicted travel
of its joints weighted by 1 - P(top): motion is what separates a structure from its rivals
(a rival with fewer joints cannot follow it; one with more joints drifts or strains).

**Risk bound.**  The risk governor (:class:`RiskGovernor`) predicts the primary joints' effort
one step ahead from its level and smoothed trend and compares it with a margin learned online
from the object's response: the running effort of free motion plus a headroom that starts at
the robot's strain effort (a property of the actuators, not of the object) and shrinks at each
stall.  When the prediction crosses the margin while the primary joints still follow their
commands, the cause is the chain's own inertia at a hand-over and the agent only slows down;
when they fall behind (a stop, stiction, a closure the belief got wrong) it is a stall: the
agent learns a stop for each object joint that was moving into it (or bars that partition and
direction), relaxes the strain with the most strained joint alone moving away from its effort,
and plans again.  The speed scale and the headroom recover while motion stays free.  The
damage threshold is never used.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from ..constants import N_JOINTS
from ..envs.robot import RelativePose
from ..identification.block_solver import reduced_information
from ..identification.chain import CONST, DEFAULT_CANDIDATES, chain_model
from ..identification.initial import initial_joints
from ..identification.kinematics import DualArmRobot
from ..identification.online import moved
from ..identification.scoring import IDENTIFIED_PROBABILITY, tolerances
from ..identification.se2 import FloatArray
from .base import ObservedBelief, ScriptedAgent, make_action
from .contract import Action, Observation
from .motion import MAX_SECONDARY_RATE, govern, pas_mask

HORIZON = 6
"""Steps an action is predicted over and held for before the next plan."""

D_WEIGHT = 0.1
"""Weight of the D-optimal gain (log det per constant) beside the worst-std gain."""

STRUCTURE_WEIGHT = 1.0
"""Weight of the structure term (per radian of predicted object-joint travel per step)."""

SECONDARY_RATE_FRACTION = 0.7
"""A predicted secondary joint rate above this fraction of the brake's ``MAX_SECONDARY_RATE``
rules the action out: the brake would stop it, over-constrained, on the way."""

OBJECT_RATE = 1.0
"""rad/s: the fastest an action may predict an object joint to turn beyond the range it has
been seen to travel (a slide: m/s over ``SLIDE_LEVER``).  Under exact constraint a joint
meeting an unknown stop is stopped by the primary servos' full torque within a step, before
its effort shows; the cap bounds that impact (through the closure's lever the object's joints
may otherwise turn several times faster than the arms' own top speed, 0.5 rad/s).  Measured
during development on Glasses-v0 seeds 5000-5019: uncapped, 2 of 20 episodes damaged; at 1.0,
none (median 89 steps); at 0.5, none (median 125.5 steps)."""

SLIDE_LEVER = 0.2
"""m/rad: the lever that converts a slide's travel to an equivalent turn for ``OBJECT_RATE``."""

MIN_ELBOW_SIN = 0.2
"""|sin| of an arm's elbow angle below which a predicted pose is too near the stretched
(singular) posture, where the closure's rates blow up."""

NEWTON_ITERATIONS = 3
"""Newton steps of the closure per predicted step (it starts from the previous step's
solution, a few hundredths of a radian away)."""

CLOSURE_TOLERANCE = 1e-3
"""A predicted closure whose residual (m, rad) is still above this after the Newton steps is
unsolvable (near a singular posture of the closure)."""

BAR_STEPS = 30
"""Steps a (partition, direction) that strained is barred from being chosen."""

EFFORT_SMOOTHING = 0.5
"""Weight of the newest effort rise in the smoothed trend."""

HEADROOM = 1.0
"""Initial headroom of the effort margin above free motion's effort level, as a fraction of
the strain effort (so that the first margin is the strain effort itself)."""

HEADROOM_SHRINK = 0.8
"""Factor on the headroom after each stall (the object pushed back)."""

HEADROOM_RECOVERY = 1.02
"""Factor per free step by which the headroom recovers towards its initial value."""

TRANSIENT_STEPS = 3
"""Steps after a change of partition during which a strain may be the hand-over transient
(the new primary joints taking up the chain's motion); later it is always a stall."""

STALL_FRACTION = 0.5
"""A strain is a stall (the object resists) when the pushing primary joints move at less
than this fraction of their commanded speed."""

MIN_HEADROOM = 0.5
"""Least headroom (fraction of the strain effort): below it, effort noise alone would trip."""

SPEED_DROP = 0.6
"""Factor on the speed scale after a back-off."""

SPEED_RECOVERY = 1.05
"""Factor per free step by which the speed scale recovers towards 1."""

MIN_SPEED = 0.3
"""Least speed scale after back-offs."""

RAMP = 0.25
"""Largest change of a joint's normalized move per step: a reversal at full speed then takes
8 steps, which keeps the servos' acceleration torques well under the strain effort."""

TREND_STEPS = 2.0
"""Steps ahead the effort is extrapolated along its trend."""

STOP_MOTION = 2e-3
"""An object joint that moved more than this (rad or m) over the last ``STOP_WINDOW`` steps
before a strain is taken to have met a stop in that direction."""

STOP_WINDOW = 3
"""Steps over which an object joint's motion into a strain is measured."""

STOP_MEMORY = 100
"""Steps a learned stop is remembered (it was learned under an estimate that moves on)."""

STOP_CLEARANCE = 0.01
"""Predicted motion must stay this far (rad or m) short of a learned stop."""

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

JOINT_STD = 1e-4
"""rad: nominal encoder noise the information is whitened with (the ranking of actions does
not depend on its scale)."""


def _partitions(m: int) -> list[tuple[int, ...]]:
    return list(itertools.combinations(range(N_JOINTS), m))


class ClosurePredictor:
    """Predicts the joint motion of the closed chain under a hypothesized structure when
    exactly m = p + 1 joints are position controlled (see the module docstring)."""

    def __init__(self, robot: DualArmRobot) -> None:
        self.pose = RelativePose(robot)
        self.why = ""  # why the last rollout was ruled out (closure, singular, stop, rate)
        self.period = robot.actuation.control_period
        self.step_rad = robot.actuation.max_speed * self.period

    def whitening(self, q_arm: FloatArray) -> FloatArray:
        """The inverse Cholesky factor (l, 3, 3) of the relative pose's covariance at each
        arm configuration (l, 4), from independent encoder noise of std ``JOINT_STD``."""
        cov = np.array([self.pose.covariance(q, JOINT_STD) for q in q_arm])
        return np.linalg.inv(np.linalg.cholesky(cov))

    def object_joints(self, structure: str, x: FloatArray, z: FloatArray,
                      guess: FloatArray | None) -> FloatArray:
        """The object's joint variables (p,) that best close the chain at pose z."""
        model = chain_model(structure)
        if model.p == 0:
            return np.zeros(0)
        q = initial_joints(model, x, z[None])[0] if guess is None else guess.copy()
        q = np.nan_to_num(q)
        for _ in range(NEWTON_ITERATIONS):
            zc, _, b = model.evaluate(x, q[None])
            r = z - zc[0]
            r[2] = (r[2] + math.pi) % (2 * math.pi) - math.pi
            q = q + np.linalg.lstsq(b[0], r, rcond=None)[0]
        return _wrap_joints(structure, q)

    def rollout(self, structure: str, x: FloatArray, q_arm: FloatArray, q_obj: FloatArray,
                pas: tuple[int, ...], rates: FloatArray, steps: int,
                stops: Sequence[tuple[int, float, float]] = (),
                visited: tuple[FloatArray, FloatArray] | None = None
                ) -> tuple[FloatArray, FloatArray, float] | None:
        """Arm joints (steps, 4), object joints (steps, p) and the speed factor (<= 1) as the
        primary joints move by ``rates`` (normalized) times that factor, which keeps every
        secondary joint's predicted rate under the brake's and, beyond the ``visited`` range
        (low, high) of the object's joints, every object joint under ``OBJECT_RATE``; None
        where the closure cannot be solved, an arm nears its singular posture or an object
        joint a learned stop."""
        first = self._roll(structure, x, q_arm, q_obj, pas, rates, 1, stops)
        if first is None:
            return None
        sas = [j for j in range(N_JOINTS) if j not in pas]
        top_rate = SECONDARY_RATE_FRACTION * MAX_SECONDARY_RATE * self.period
        fastest = float(np.max(np.abs(first[0][0, sas] - q_arm[sas]))) if sas else 0.0
        factor = 1.0 if fastest <= top_rate else top_rate / fastest
        model = chain_model(structure)
        if model.p and visited is not None:
            # beyond the range the object's joints have been seen to travel (where their unknown
            # stops lie) no object joint faster than OBJECT_RATE (rad/s; m/s over SLIDE_LEVER)
            lever = np.where(model.angle_joints, 1.0, 1.0 / SLIDE_LEVER)
            rate = np.abs(_wrap_joints(structure, first[1][0] - q_obj)) * lever
            reach = q_obj + (first[1][0] - q_obj) * steps * factor
            leaving = (reach < visited[0]) | (reach > visited[1])
            moved = float(np.max(rate * leaving))
            if moved > OBJECT_RATE * self.period:
                factor = min(factor, OBJECT_RATE * self.period / moved)
        if factor < MIN_SPEED:
            self.why = "rate"
            return None
        out = self._roll(structure, x, q_arm, q_obj, pas, rates * factor, steps, stops)
        return None if out is None else (out[0], out[1], factor)

    def _roll(self, structure: str, x: FloatArray, q_arm: FloatArray, q_obj: FloatArray,
              pas: tuple[int, ...], rates: FloatArray, steps: int,
              stops: Sequence[tuple[int, float, float]]) -> tuple[FloatArray, FloatArray] | None:
        model = chain_model(structure)
        chain = PlanarChain(structure, x)
        sas = [j for j in range(N_JOINTS) if j not in pas]
        q = [float(v) for v in q_arm]
        qo = [float(v) for v in q_obj]
        stop_at = np.zeros((len(stops), model.p))  # learned stops: (joint, value, +1 or -1)
        stop_dir = np.zeros((len(stops), model.p))
        for k, (j, bound, direction) in enumerate(stops):
            stop_at[k, j], stop_dir[k, j] = bound, direction
        arms, objs = np.empty((steps, N_JOINTS)), np.empty((steps, model.p))
        step = [float(v) * self.step_rad for v in rates]
        for t in range(steps):
            previous = np.array(qo)
            for j, dq in zip(pas, step, strict=True):
                q[j] += dq
            for _ in range(NEWTON_ITERATIONS):
                za, ja = self.pose.with_jacobian(q)
                zc, jc = chain.pose_jacobian(qo)
                r = [float(za[0]) - zc[0], float(za[1]) - zc[1],
                     (float(za[2]) - zc[2] + math.pi) % (2 * math.pi) - math.pi]
                columns = [[float(ja[0, j]), float(ja[1, j]), float(ja[2, j])] for j in sas]
                columns += [[-c[0], -c[1], -c[2]] for c in jc]
                du = _solve3(columns, [-r[0], -r[1], -r[2]])
                if du is None:
                    self.why = "closure"
                    return None
                for k, j in enumerate(sas):
                    q[j] += du[k]
                for k in range(model.p):
                    qo[k] += du[len(sas) + k]
            if max(abs(v) for v in r) > CLOSURE_TOLERANCE or not all(map(math.isfinite, q)):
                self.why = "closure"
                return None
            if min(abs(math.sin(q[1])), abs(math.sin(q[3]))) < MIN_ELBOW_SIN:
                self.why = "singular"
                return None
            arms[t], objs[t] = q, qo
            if stops:  # no step may carry a joint further towards a learned stop it is near
                gap = _wrap_joints(structure, objs[t] - stop_at) * stop_dir
                towards = _wrap_joints(structure, objs[t] - previous) * stop_dir > 0.0
                if bool(np.any((gap > -STOP_CLEARANCE) & towards)):
                    self.why = "stop"
                    return None
        return arms, objs


class PlanarChain:
    """z(q) of one structure with fixed constants and its Jacobian in the joint variables, in
    plain floats (the vectorized :class:`~kinexplore.identification.chain.ChainModel` costs
    tens of microseconds a call, which a rollout makes hundreds of)."""

    def __init__(self, structure: str, x: FloatArray) -> None:
        model = chain_model(structure)
        self.values: list[float] = []
        self.var_at: list[int] = []  # position in the chain of each joint variable
        for symbol in model.symbols:
            if symbol.role == CONST:
                self.values.append(float(x[model.param_names.index(symbol.name)]))
            else:
                self.values.append(float(symbol.fixed_value))
        for name in model.joint_names:
            self.var_at.append([s.name for s in model.symbols].index(name))

    def pose_jacobian(self, q: Sequence[float]) -> tuple[list[float], list[list[float]]]:
        """z (x m, y m, phi rad) and one column dz/dq_j per joint variable."""
        v = list(self.values)
        for k, at in enumerate(self.var_at):
            v[at] = q[k]
        angle, x, y = 0.0, 0.0, 0.0
        heads, lengths = [], []  # each link's direction and length (chain order)
        for k in range(0, len(v) - 1, 2):
            angle += v[k]
            heads.append(angle)
            lengths.append(v[k + 1])
            x += v[k + 1] * math.cos(angle)
            y += v[k + 1] * math.sin(angle)
        phi = angle + v[-1]
        columns = []
        for at in self.var_at:
            link = at // 2
            if at % 2 == 0:  # a turn: every link from this one on swings about the joint
                swung = list(zip(lengths[link:], heads[link:], strict=True))
                dx = -sum(a * math.sin(h) for a, h in swung)
                dy = sum(a * math.cos(h) for a, h in swung)
                columns.append([dx, dy, 1.0])
            else:  # a slide along its link
                columns.append([math.cos(heads[link]), math.sin(heads[link]), 0.0])
        return [x, y, phi], columns


def _solve3(columns: list[list[float]], rhs: list[float]) -> list[float] | None:
    """The solution of the 3x3 system with these columns (Cramer's rule), None if singular."""
    if len(columns) != 3:
        return None
    (a, d, g), (b, e, h), (c, f, i) = columns

    def det(m1: list[float], m2: list[float], m3: list[float]) -> float:
        return (m1[0] * (m2[1] * m3[2] - m3[1] * m2[2]) - m2[0] * (m1[1] * m3[2] - m3[1] * m1[2])
                + m3[0] * (m1[1] * m2[2] - m2[1] * m1[2]))

    full = det(columns[0], columns[1], columns[2])
    scale = max(abs(a), abs(b), abs(c), abs(d), abs(e), abs(f), abs(g), abs(h), abs(i), 1e-300)
    if abs(full) < 1e-9 * scale**3:
        return None
    return [det(rhs, columns[1], columns[2]) / full, det(columns[0], rhs, columns[2]) / full,
            det(columns[0], columns[1], rhs) / full]


def _wrap_joints(structure: str, q: FloatArray) -> FloatArray:
    """Revolute joint variables (last axis) wrapped to (-pi, pi]."""
    mask = chain_model(structure).angle_joints
    return np.where(mask, (q + math.pi) % (2 * math.pi) - math.pi, q)


def whitened_blocks(structure: str, x: FloatArray, q_obj: FloatArray,
                    whiten: FloatArray) -> tuple[FloatArray, FloatArray]:
    """dz/dx (k, 3, l) and dz/dq (p, 3, l), each sample whitened by its pose noise
    (``whiten``: (l, 3, 3), the inverse Cholesky factor of each pose's covariance)."""
    model = chain_model(structure)
    _, a, b = model.evaluate_planes(x, np.ascontiguousarray(np.atleast_2d(q_obj).T))
    return (np.einsum("lmn,knl->kml", whiten, a), np.einsum("lmn,knl->kml", whiten, b))


def worst_ratio_and_logdet(structure: str, info: FloatArray) -> tuple[float, float]:
    """Worst predicted std / tolerance and log det of the information in tolerance units."""
    tol = tolerances(chain_model(structure))
    scaled = info * np.outer(tol, tol)  # information about x / tol
    scaled = scaled + 1e-9 * np.eye(len(tol)) * max(1.0, float(np.trace(scaled)))
    try:
        cov = np.linalg.inv(scaled)
    except np.linalg.LinAlgError:
        return math.inf, -math.inf
    sign, logdet = np.linalg.slogdet(scaled)
    worst = float(np.sqrt(max(float(np.max(np.diag(cov))), 0.0)))
    return worst, float(logdet) if sign > 0 else -math.inf


class RiskGovernor:
    """Predicts the primary joints' effort one step ahead from its level and trend and backs
    off when it would cross a margin learned from the object's response (module docstring)."""

    def __init__(self, strain_effort: float, max_speed: float) -> None:
        self.strain = strain_effort
        self.max_speed = max_speed
        self.headroom = HEADROOM * strain_effort
        self.free_level = 0.0
        self.last = 0.0
        self.trend = 0.0
        self.speed = 1.0
        self.events = 0

    @property
    def margin(self) -> float:
        return min(self.strain, self.free_level + self.headroom)

    def update(self, obs: Observation, pas: np.ndarray, move: np.ndarray) -> str:
        """Take this step's efforts under the primary flags ``pas`` and the normalized
        ``move`` that was commanded: ``""`` while the motion is free, ``"fast"`` when the
        predicted effort crosses the margin while the joints still follow their commands
        (the chain's own inertia: slow down), ``"stall"`` when it does so while they fall
        behind (the object resists: back off).  A primary joint already moving against its
        effort is backing off and does not count."""
        effort = np.asarray(obs["joint_effort"], dtype=float)
        pushing = pas.astype(bool) & (move * effort >= 0.0)
        level = float(np.abs(effort)[pushing].max(initial=0.0))
        rise = level - self.last
        self.trend = EFFORT_SMOOTHING * rise + (1 - EFFORT_SMOOTHING) * self.trend
        self.last = level
        predicted = level + TREND_STEPS * max(self.trend, 0.0)
        if predicted <= self.margin:
            self.free_level = 0.9 * self.free_level + 0.1 * level
            self.speed = min(1.0, self.speed * SPEED_RECOVERY)
            self.headroom = min(HEADROOM * self.strain, self.headroom * HEADROOM_RECOVERY)
            return ""
        self.events += 1
        self.speed = max(MIN_SPEED, self.speed * SPEED_DROP)
        self.trend = 0.0
        commanded = np.abs(move[pushing]) * self.max_speed
        actual = np.abs(np.asarray(obs["joint_vel"], dtype=float))[pushing]
        if commanded.size and float(np.sum(actual)) < STALL_FRACTION * float(np.sum(commanded)):
            self.headroom = max(MIN_HEADROOM * self.strain, self.headroom * HEADROOM_SHRINK)
            return "stall"
        return "fast"


class InfoGainAgent(ScriptedAgent):
    """Model-predictive exploration by expected information gain per step under a learned
    effort margin (see :mod:`kinexplore.baselines.info_gain`)."""

    name = "info-gain"

    def __init__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = DEFAULT_CANDIDATES) -> None:
        super().__init__(robot, seed=seed, candidates=candidates)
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
