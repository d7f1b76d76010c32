"""How the info-gain explorer predicts a candidate action: the closed chain's motion under a
hypothesized structure (Newton's method on the closure), and the information of the poses it
would give (see :mod:`kinexplore.baselines.info_gain`)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from ...constants import N_JOINTS
from ...envs.robot import RelativePose
from ...identification.chain import CONST, chain_model
from ...identification.initial import initial_joints
from ...identification.kinematics import DualArmRobot
from ...identification.scoring import tolerances
from ...identification.se2 import FloatArray
from ..motion import MAX_SECONDARY_RATE
from .risk import MIN_SPEED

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

SLOWING_ROUNDS = 3
"""Rollouts at most to settle a speed factor: the closure's gain varies along the path, so a
motion slowed by the factor of the full-speed one can still be a few per cent too fast at its
fastest step; each round slows it by what is left."""

SLOWING_TOLERANCE = 1e-3
"""Relative excess over the limits that ends the slowing rounds."""

MIN_CREEP = 0.05
"""Least speed factor of an action slowed by the creep beyond the stop-free range alone (a
slower creep brings too little to be worth a plan)."""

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

STOP_CLEARANCE = 0.01
"""Predicted motion must stay this far (rad or m) short of a learned stop."""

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
                visited: tuple[FloatArray, FloatArray] | None = None,
                known: tuple[FloatArray, FloatArray] | None = None, creep: float = 0.0
                ) -> tuple[FloatArray, FloatArray, float] | None:
        """Arm joints (steps, 4), object joints (steps, p) and the speed factor (<= 1) as the
        primary joints move by ``rates`` (normalized) times that factor, which keeps, at every
        step, each secondary joint's predicted rate under the brake's, each object joint beyond
        the ``visited`` range (low, high) under ``OBJECT_RATE`` and each one beyond the
        ``known`` stop-free range under ``creep`` (rad/s; m/s over ``SLIDE_LEVER``); None
        where the closure cannot be solved, an arm nears its singular posture, an object joint
        a learned stop, or the factor falls under ``MIN_SPEED`` (``MIN_CREEP`` where only the
        creep slows it)."""
        out = self._roll(structure, x, q_arm, q_obj, pas, rates, steps, stops)
        if out is None:
            return None
        factor, creeping = self._factor(structure, q_arm, q_obj, *out, pas, visited, known,
                                        creep)
        if factor < (MIN_CREEP if creeping else MIN_SPEED):
            self.why = "rate"
            return None
        scale = 1.0  # the factor the rollout `out` was made at
        for _ in range(SLOWING_ROUNDS):  # a slower motion meets the closure's gains elsewhere
            if factor >= scale * (1.0 - SLOWING_TOLERANCE):
                break
            scale = factor * (1.0 - SLOWING_TOLERANCE)  # aim just under, to settle in fewer rounds
            out = self._roll(structure, x, q_arm, q_obj, pas, rates * scale, steps, stops)
            if out is None:
                return None
            factor = scale * self._factor(structure, q_arm, q_obj, *out, pas, visited, known,
                                          creep)[0]
        return out[0], out[1], scale

    def _factor(self, structure: str, q_arm: FloatArray, q_obj: FloatArray, arms: FloatArray,
                objs: FloatArray, pas: tuple[int, ...],
                visited: tuple[FloatArray, FloatArray] | None,
                known: tuple[FloatArray, FloatArray] | None, creep: float) -> tuple[float, bool]:
        """The speed factor (<= 1) that keeps, over every step of a rollout at full rates, each
        secondary joint under the brake's rate and each object joint beyond the ``visited``
        range under ``OBJECT_RATE`` and beyond the ``known`` range under ``creep``, and whether
        the creep alone sets it.  The closure's speed-up grows along a path as the chain nears
        a singular pose; taken over the whole horizon, no step of the slowed motion outruns
        the limits (a slower motion covers less of the same path)."""
        sas = [j for j in range(N_JOINTS) if j not in pas]
        top_rate = SECONDARY_RATE_FRACTION * MAX_SECONDARY_RATE * self.period
        arm_steps = np.abs(np.diff(np.vstack([q_arm, arms]), axis=0))
        fastest = float(np.max(arm_steps[:, sas])) if sas else 0.0
        factor = 1.0 if fastest <= top_rate else top_rate / fastest
        model = chain_model(structure)
        if not model.p:
            return factor, False
        lever = np.where(model.angle_joints, 1.0, 1.0 / SLIDE_LEVER)
        rate = np.abs(_wrap_joints(structure, np.diff(np.vstack([q_obj, objs]), axis=0))) * lever
        for limits, top, creeping in ((visited, OBJECT_RATE, False), (known, creep, True)):
            if limits is None:
                continue
            # beyond these limits no object joint faster than top (rad/s; m/s over SLIDE_LEVER)
            moved = float(np.max(rate * ((objs < limits[0]) | (objs > limits[1]))))
            if moved > top * self.period:
                slowed = top * self.period / moved
                if slowed < factor:
                    if creeping and slowed < MIN_SPEED:
                        return slowed, True
                    factor = slowed
        return factor, False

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
