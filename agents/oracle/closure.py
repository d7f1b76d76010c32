"""The true closed chain's kinematics, and the object's true limits: what the oracle reads.

Privileged: :func:`object_limits` and :class:`Closure` read the hidden linkage of the
environment they are given (see :mod:`kinexplore.agents.oracle`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ...constants import N_JOINTS
from ...envs.linkage_env import LinkageEnv
from ...envs.robot import RelativePose
from ...identification.chain import chain_model
from ...identification.se2 import FloatArray

__all__ = ["Closure", "ObjectLimits", "object_limits"]

MAX_CONDITION = 40.0
"""Largest Frobenius condition number of the closure's 3 x 3 solve for the joints a partition
leaves free: beyond it the chain is near a singular pose, where small servo errors make the
free joints whip (at 90, a chain's revolute joint was swung at 4.7 rad/s into its stop)."""

SECONDARY_SPEED = 2.0
"""Largest rate of any arm joint on a planned path, in units of the top commanded speed: the
free joints' rates are the closure's, not the servos'."""

REVOLUTE_RATE = 1.5
"""Fastest a hidden revolute joint is driven (rad/s), three times the arms' top speed: near a
singular pose the closure amplifies the arms' rates, and a joint swung at 5 rad/s (seen at 0.2
rad per step) cannot be stopped short of its stop."""

SLIDE_RATE = 0.3
"""Fastest a hidden sliding joint is driven (m/s): 1.2 cm per step, one tenth of the widest
travel (at 0.6 m/s a slide reached its stop inside the margin and loaded it to 126 N)."""


@dataclass(frozen=True)
class ObjectLimits:
    """What the oracle must not cross: the object's damage thresholds (N, N m) and its hidden
    joints' travel stops ((low, high) per joint, rad or m)."""

    damage_force: float
    damage_torque: float
    stops: tuple[tuple[float, float], ...]


def object_limits(env: LinkageEnv) -> ObjectLimits:
    """The hidden object's true limits (privileged: the oracle's one reader of them).

    Per-object dynamics, where the environment draws them (``env.dynamics`` with damage
    thresholds and travel stops), take the place of the environment-wide thresholds and the
    linkage's nominal joint limits.
    """
    linkage = env._truth()
    force, torque = float(env.damage_force), float(env.damage_torque)
    stops = tuple(tuple(map(float, s)) for s in linkage.joint_limits)
    dynamics = getattr(env, "dynamics", None)
    if dynamics is not None:
        force = float(getattr(dynamics, "damage_force", force))
        torque = float(getattr(dynamics, "damage_torque", torque))
        stops = tuple(tuple(map(float, s)) for s in getattr(dynamics, "stops", stops))
    return ObjectLimits(force, torque, stops)  # type: ignore[arg-type]


class Closure:
    """The true closed chain's first-order kinematics: the arms' relative pose z(qa) (public
    kinematics) equals the object's z(qo) (hidden), so that J_a dqa = B dqo (3 equations)."""

    def __init__(self, env: LinkageEnv) -> None:
        linkage = env._truth()
        self.model = chain_model(linkage.structure)
        self.x = linkage.x
        self.p = linkage.p
        self.kin = RelativePose(env.robot)
        revolute = self.model.angle_joints
        top = env.robot.actuation.max_speed
        self.rate_limit = np.where(revolute, REVOLUTE_RATE, SLIDE_RATE) / top
        self.subsets = list(itertools.combinations(range(N_JOINTS), self.p + 1))

    def jacobians(self, qa: FloatArray, qo: FloatArray) -> tuple[FloatArray, FloatArray]:
        """dz/dqa (3, 4) of the arms and dz/dqo (3, p) of the object."""
        jac_arm = self.kin.with_jacobian(qa)[1]
        if not self.p:
            return jac_arm, np.zeros((3, 0))
        _, _, b = self.model.evaluate_planes(self.x, np.ascontiguousarray(qo[:, None]))
        return jac_arm, b[:, :, 0].T

    @staticmethod
    def _per_rate(jac_arm: FloatArray, jac_obj: FloatArray,
                  subset: tuple[int, ...]) -> FloatArray | None:
        """The free arm joints' and the object joints' rates (3, m) per unit rate of each
        primary joint of ``subset``; None near a singular pose (``MAX_CONDITION``)."""
        free = [k for k in range(N_JOINTS) if k not in subset]
        lhs = np.concatenate([jac_arm[:, free], -jac_obj], axis=1)
        try:
            inv = np.linalg.inv(lhs)
        except np.linalg.LinAlgError:
            return None
        if not np.linalg.norm(lhs) * np.linalg.norm(inv) < MAX_CONDITION:
            return None
        return np.asarray(-inv @ jac_arm[:, list(subset)])

    def follow(self, qa: FloatArray, qo: FloatArray, subset: tuple[int, ...],
               primary: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        """Every arm joint's and the object joints' rates when the primary joints ``subset``
        move at ``primary`` (any unit); None near a singular pose."""
        sol = self._per_rate(*self.jacobians(qa, qo), subset)
        if sol is None:
            return None
        free = [k for k in range(N_JOINTS) if k not in subset]
        arm = np.zeros(N_JOINTS)
        arm[list(subset)] = primary
        arm[free] = sol[: len(free)] @ primary
        return arm, sol[len(free):] @ primary

    def drive(self, qa: FloatArray, qo: FloatArray, direction: FloatArray, sign: float,
              subsets: list[tuple[int, ...]] | None = None
              ) -> tuple[tuple[int, ...], FloatArray, FloatArray, FloatArray] | None:
        """The partition of ``p + 1`` primary joints (the true mobility) and their normalized
        rates u (|u| <= 1) that move the object's joints fastest along ``direction`` (p,), the
        chain's one remaining free motion chosen to keep u smallest; for a rigid object, the
        chain moved along ``sign`` of that motion.  Returns (partition, u, every arm joint's
        rate, the object joints' rates), rates per unit of top speed, or None if every
        partition (of ``subsets``, default all) is near a singular pose."""
        jac_arm, jac_obj = self.jacobians(qa, qo)
        best = None
        for subset in subsets or self.subsets:
            primary = list(subset)
            free = [k for k in range(N_JOINTS) if k not in subset]
            sol = self._per_rate(jac_arm, jac_obj, subset)
            if sol is None:
                continue
            g_mat = sol[len(free):]  # the object's rates per u, (p, m)
            if self.p:
                null = (np.cross(g_mat[0], g_mat[1]) if self.p == 2
                        else np.array([-g_mat[0, 1], g_mat[0, 0]]))
                g = g_mat.T @ np.linalg.solve(g_mat @ g_mat.T, direction)
                u = _fastest(g, null / max(float(np.linalg.norm(null)), 1e-12))
            else:
                u = np.array([sign])
            arm = np.zeros(N_JOINTS)
            arm[primary] = u
            arm[free] = sol[: len(free)] @ u
            if np.max(np.abs(arm)) > SECONDARY_SPEED:
                continue
            obj = g_mat @ u
            if self.p:  # no faster than the object's joints may whip
                slow = float(np.max(np.abs(obj) / self.rate_limit))
                if slow > 1.0:
                    u, arm, obj = u / slow, arm / slow, obj / slow
            speed = float(np.linalg.norm(obj / self.rate_limit)) if self.p else 1.0
            if best is None or speed > best[0] * (1 + 1e-9):
                best = (speed, subset, u, arm, obj)
        if best is None:
            return None
        return best[1], best[2], best[3], best[4]


def _fastest(g: FloatArray, null: FloatArray) -> FloatArray:
    """u = s (g + beta null) with the largest s such that |u| <= 1: beta minimizes the convex,
    piecewise-linear max |g + beta null|, whose minimum lies where two of its pieces cross or
    one is zero."""
    betas = [0.0]
    m = len(g)
    for i in range(m):
        if abs(null[i]) > 1e-12:
            betas.append(-g[i] / null[i])
        for j in range(i + 1, m):
            for sgn in (1.0, -1.0):
                den = null[i] - sgn * null[j]
                if abs(den) > 1e-12:
                    betas.append((sgn * g[j] - g[i]) / den)
    values = [float(np.max(np.abs(g + beta * null))) for beta in betas]
    k = int(np.argmin(values))
    v = g + betas[k] * null
    return v / values[k] if values[k] > 0 else v
