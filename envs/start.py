"""Start configurations: both arms holding the object, by inverse kinematics of the closed chain.

Each arm has 2 joints, so an arm alone cannot reach an arbitrary grasp pose (x, y, heading).  The
start configuration is found jointly: the object's joints at a value inside their limits, and the
four arm joints solving the closure T1^-1 T2 = T(x, q) (3 equations, 4 unknowns) by least squares
with a weak pull towards a comfortable posture.  A solution is kept only if it closes exactly and
both elbows stay away from the straight (singular) posture.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from ..constants import N_JOINTS
from ..identification.kinematics import DualArmRobot
from ..identification.se2 import FloatArray, wrap_angle
from .linkage import Linkage
from .robot import RelativePose

MIN_ELBOW_SINE = 0.5
"""|sin q2| of each elbow must exceed this (a straight or folded elbow is singular)."""

GOOD_ELBOW_SINE = 0.75
"""The search stops at the first configuration whose elbows are this far from singular."""

CLOSURE_TOLERANCE = 1e-9
"""Largest accepted closure residual (m, rad) of a start configuration."""

POSTURE_WEIGHT = 1e-3
"""Weight (m/rad) of the pull towards the preferred posture in the least-squares problem."""

START_JITTER = 0.15
"""Spread of the object's start joints about their nominal values, as a fraction of each
joint's travel between its stops (uniform over that fraction, centred): a start is at most
``START_JITTER`` of its half-travel off centre, so each stop is at least ``1 - START_JITTER``
of the half-travel away (what :meth:`~kinexplore.envs.prior.PublicPrior.stop_clearance`
publishes)."""


class StartConfigurationError(RuntimeError):
    """No configuration of the arms can hold this object."""


def _closure(pose: RelativePose, target: FloatArray,
             arm_q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The arms' relative pose minus the object's ``target`` pose (m, m, rad), and its
    Jacobian in the arm joints (3, 4)."""
    z, jac = pose.with_jacobian(arm_q)
    err = z - target
    err[2] = wrap_angle(err[2])
    return err, jac


def solve_start(
    robot: DualArmRobot,
    linkage: Linkage,
    rng: np.random.Generator,
    attempts: int = 40,
    jitter: float = START_JITTER,
) -> tuple[FloatArray, FloatArray]:
    """Arm joints (4,) and object joints (p,) of a start configuration of ``linkage``.

    The object's joints start within ``jitter`` (as a fraction of each joint's range) of the
    linkage's nominal values; the arms' elbows may bend either way.  Raises
    :class:`StartConfigurationError` after ``attempts`` failed tries.
    """
    lows = np.array([lo for lo, _ in linkage.joint_limits])
    highs = np.array([hi for _, hi in linkage.joint_limits])
    nominal = np.asarray(linkage.nominal, dtype=float)
    # A comfortable posture: shoulders upright, elbows bent inwards by 90 deg.
    preferred = np.array([0.1, -1.6, -0.1, 1.6])
    pose = RelativePose(robot)
    posture_jac = POSTURE_WEIGHT * np.eye(N_JOINTS)
    best, best_margin = None, -1.0
    for _ in range(attempts):
        obj_q = nominal + jitter * (highs - lows) * rng.uniform(-0.5, 0.5, size=linkage.p)
        start = preferred + rng.normal(0.0, 0.6, size=N_JOINTS)
        target = linkage.relative_pose(obj_q)

        last: dict[bytes, tuple[FloatArray, FloatArray]] = {}

        def closure(q: FloatArray, target: FloatArray = target,
                    last: dict[bytes, tuple[FloatArray, FloatArray]] = last
                    ) -> tuple[FloatArray, FloatArray]:
            # the solver asks for the Jacobian where it has just asked for the residual
            key = q.tobytes()
            if key not in last:
                last.clear()
                last[key] = _closure(pose, target, q)
            return last[key]

        def residual(q: FloatArray) -> FloatArray:
            return np.concatenate([closure(q)[0], POSTURE_WEIGHT * wrap_angle(q - preferred)])

        def jacobian(q: FloatArray) -> FloatArray:
            return np.vstack([closure(q)[1], posture_jac])

        sol = least_squares(residual, start, jac=jacobian, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                            max_nfev=60)
        arm_q = wrap_angle(sol.x)
        # Polish the closure exactly (the posture pull biases the least-squares minimum).
        for _ in range(20):
            err, jac = _closure(pose, target, arm_q)
            if np.max(np.abs(err)) < CLOSURE_TOLERANCE:
                break
            arm_q = arm_q - np.linalg.pinv(jac) @ err
        err = _closure(pose, target, arm_q)[0]
        if np.max(np.abs(err)) > CLOSURE_TOLERANCE:
            continue
        margin = float(np.min(np.abs(np.sin(arm_q[[1, 3]]))))
        if margin > best_margin:
            best, best_margin = (wrap_angle(arm_q), obj_q), margin
        if best_margin > GOOD_ELBOW_SINE:
            break
    if best is not None and best_margin >= MIN_ELBOW_SINE:
        return best
    raise StartConfigurationError(
        f"no start configuration found for {linkage.structure or 'rigid'} {linkage.params}"
    )
