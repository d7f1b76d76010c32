"""An information-seeking explorer: each move maximizes the information gained about the
current estimate (the paper's open problem, sections 3.3.1 and 5).

With the mobility m known, the PAS holds m joints, so the chain is exactly determined by them.
To first order a PAS move dq_pas moves the secondary arm joints dq_sas and the object's joints
dq_obj so that the closure z(arm) = z(x, q_obj) keeps holding:

    [dz/dq_sas   -dz/dq_obj] [dq_sas; dq_obj] = -dz/dq_pas dq_pas      (3 equations, 3 unknowns)

which predicts where a candidate move takes the object's joints under the current estimate x.
Among candidate moves the agent picks the one whose next sample most lowers the worst
constant's predicted standard deviation in units of its tolerance (1 mm, 0.5 deg) -- the
quantity the success test is about -- computed from the reduced information matrix; skipping
moves that approach an arm singularity, and it reverses when a primary joint strains (an
unknown joint limit).  (Maximizing log det of the information instead -- D-optimal design,
the paper's suggestion -- spends moves on constants already within tolerance: it reached
tolerance later than the paper's own path in ``benchmarks/bench_pipeline.py``.)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..constants import N_JOINTS
from ..identification import chain_model
from ..identification.block_solver import reduced_information
from ..identification.kinematics import DualArmRobot
from ..identification.method2 import fit_joints
from ..identification.online import PoseSamples
from ..identification.scoring import pose_information, tolerances, worst_std_ratio
from .base import ObservedBelief
from .motion import Backoff, pas_mask
from .trajectories import PaperTrajectory

HORIZON = 10
"""Steps a chosen move is kept before the next choice."""

N_CANDIDATES = 16
"""Candidate move directions evaluated per choice."""

MIN_MANIPULABILITY = 0.05
"""Smallest |det| (m^2) of an arm's position Jacobian a move may lead to (singularity guard)."""

MAX_OBJECT_STEP = 0.12
"""Largest predicted change of an object joint over one horizon (rad, or m for a slide): the
object's limits are unknown, and meeting one slowly keeps the impact gentle."""

MAX_MOVE = 0.6
"""Largest normalized joint speed of a chosen move."""

RAMP = 0.35
"""Fraction of the way from the current to the chosen move covered each step."""


TRUST = 2.0
"""Designing moves for the current estimate pays once each constant's std is within this many
tolerances (1 mm, 0.5 deg); before that the paper's model-free path is followed.  (With 10, the
design started from estimates still several mm off and chased their errors.)"""


def _closure_jacobian(robot: DualArmRobot, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """dz/dq_arm (3, N_JOINTS) of the relative pose, by central differences on the public model."""
    jac = np.empty((3, N_JOINTS))
    for k in range(N_JOINTS):
        dq = np.zeros(N_JOINTS)
        dq[k] = eps
        d = robot.relative_pose(q + dq) - robot.relative_pose(q - dq)
        d[2] = (d[2] + np.pi) % (2 * np.pi) - np.pi
        jac[:, k] = d / (2 * eps)
    return jac


def _criterion(info: np.ndarray, tolerance: np.ndarray) -> float:
    """log of the worst constant's std in units of its tolerance (to be made small)."""
    try:
        cov = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        return np.inf
    return 0.5 * float(np.log(np.max(np.abs(np.diag(cov)) / tolerance**2)))


class InformationSeeker:
    """A sub-policy for a known mobility: greedy moves that shrink the worst constant's
    predicted std (relative to its tolerance) under the current estimate."""

    def __init__(self, robot: DualArmRobot, mobility: int, joints: tuple[int, ...],
                 samples: PoseSamples, belief: Callable[[dict], ObservedBelief | None],
                 rng: np.random.Generator) -> None:
        self.robot = robot
        self.mobility = mobility
        self.samples = samples
        self.belief = belief
        self.rng = rng
        self.joints = tuple(joints)
        self.pas = pas_mask(self.joints)
        # The paper pipeline's own path for this mobility (line for two joints, else circle).
        self.warmup = PaperTrajectory(robot, mobility, self.joints,
                                      kind="line" if mobility >= 3 else "circle")
        self.backoff = Backoff(robot.actuation.strain_effort)
        self.move = np.zeros(N_JOINTS)
        self.left = 0
        self.follow_paper = False
        self.paper_scale = 1.0
        self.command = np.zeros(N_JOINTS)
        # (object joints where a move strained, direction of that move in object joints)
        self.blocked: list[tuple[np.ndarray, np.ndarray]] = []
        self._last_prediction: tuple[np.ndarray, np.ndarray] | None = None

    def act(self, obs: dict) -> dict[str, np.ndarray]:
        est = self.belief(obs)
        if est is None or not self._trusted(est):
            # No model worth designing for yet: the paper's model-free path excites first.
            action = self.warmup.act(obs)
            self.command = action["move"].astype(float)
            return action
        sign = self.backoff.update(obs, self.pas)
        if sign < 0:  # strained: remember the limit met, run back, then choose anew
            if self._last_prediction is not None:
                self.blocked.append(self._last_prediction)
            self.move, self.left = -self.move, HORIZON
            self.backoff.sign = 1.0
            self._last_prediction = None
        if self.left <= 0:
            paper = self.warmup.act(obs)["move"].astype(float)
            self.move = self._choose(np.asarray(obs["joint_pos"], dtype=float), est, paper)
            self.follow_paper = self.move is paper
            self.left = HORIZON
        self.left -= 1
        if self.follow_paper:  # the paper's own path was the most informative option
            target = self.warmup.act(obs)["move"] * self.paper_scale
        else:
            target = self.move
        # Ramp towards the chosen move: a sudden change of commanded speed is felt as a
        # damping torque spike (10 N m s/rad times the jump) that the back-off reads as strain.
        self.command = self.command + RAMP * (np.asarray(target, dtype=float) - self.command)
        return {"pas": self.pas.copy(), "move": self.command.astype(np.float32)}

    def _trusted(self, est: ObservedBelief) -> bool:
        """Is the estimate good enough to design moves for: a structure with the joints the
        mobility search found, every std within TRUST tolerances?"""
        if len(est.structure) + 1 != self.mobility:
            return False
        std = np.array([est.std[n] for n in chain_model(est.structure).param_names])
        return (bool(std.size) and bool(np.all(np.isfinite(std)))
                and worst_std_ratio(est.structure, std) < TRUST)

    def _candidates(self) -> np.ndarray:
        k = len(self.joints)
        dirs = self.rng.normal(size=(N_CANDIDATES, k))
        dirs *= MAX_MOVE / np.max(np.abs(dirs), axis=1, keepdims=True)
        moves = np.zeros((N_CANDIDATES, N_JOINTS))
        moves[:, list(self.joints)] = dirs
        return moves

    def _choose(self, q: np.ndarray, est, paper: np.ndarray) -> np.ndarray:
        """The candidate move with the largest predicted information gain; ``paper`` (the
        next move of the paper's trajectory) is one of the candidates, returned as is if it
        wins."""
        structure = est.structure
        model = chain_model(structure)
        x = est.x()
        z_now = self.robot.relative_pose(q)[None]
        q_obj = fit_joints(structure, x, z_now)[0]
        if len(self.samples) < 2:
            return self._candidates()[0]
        info = pose_information(structure, x, np.array(self.samples.samples), (1.0, 1.0))
        ridge = 1e-9 * np.trace(info) * np.eye(len(x))
        tol = tolerances(model)
        base = _criterion(info + ridge, tol)
        jz = _closure_jacobian(self.robot, q)
        _, _, b = model.evaluate(x, q_obj[None])
        b = b[0]  # (3, p)
        primary = self.pas.astype(bool)
        lhs = np.hstack([jz[:, ~primary], -b])
        actuation = self.robot.actuation
        span = HORIZON * actuation.control_period * actuation.max_speed  # rad at full speed
        best, best_gain = None, -np.inf
        for move in [paper, *self._candidates()]:
            dq_pas = move[primary] * span
            try:
                sol = np.linalg.solve(lhs, -jz[:, primary] @ dq_pas)
            except np.linalg.LinAlgError:
                continue
            q_next = q.copy()
            q_next[primary] += dq_pas
            q_next[~primary] += sol[: np.count_nonzero(~primary)]
            if min(abs(np.linalg.det(arm.jacobian(qa)[:2, :]))
                   for arm, qa in zip(self.robot.arms, (q_next[:2], q_next[2:]),
                                      strict=True)) < MIN_MANIPULABILITY:
                continue
            d_obj = sol[np.count_nonzero(~primary):]
            biggest = float(np.max(np.abs(d_obj), initial=0.0))
            scale = min(1.0, MAX_OBJECT_STEP / max(biggest, 1e-9))
            d_obj = d_obj * scale
            if self._runs_into_limit(q_obj, d_obj):
                continue
            obj_next = q_obj + d_obj
            _, a_new, b_new = model.evaluate_planes(x, obj_next[:, None])
            gain = base - _criterion(info + ridge + reduced_information(a_new, b_new), tol)
            if gain > best_gain:
                best, best_gain = (move if move is paper else move * scale), gain
                self.paper_scale = scale
                self._last_prediction = (obj_next, d_obj)
        if best is None:  # every informative move is blocked or unsafe: retreat
            self._last_prediction = None
            return -self.move
        return best

    def _runs_into_limit(self, q_obj: np.ndarray, d_obj: np.ndarray) -> bool:
        """Would this move push past a place where an earlier move, going the same way,
        strained the chain?"""
        for where, direction in self.blocked[-1:]:  # the limit met most recently
            for j in range(len(d_obj)):
                same_way = np.sign(direction[j]) == np.sign(d_obj[j]) != 0
                if same_way and np.sign(d_obj[j]) * (q_obj[j] + d_obj[j] - where[j]) > -0.05:
                    return True
        return False
