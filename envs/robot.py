"""The public robot: two planar 2-link arms, their kinematics and their physical properties.

The kinematic model (:class:`~kinexplore.identification.kinematics.DualArmRobot`) is public
information an agent may read (``env.unwrapped.robot``), with the arms'
:class:`~kinexplore.identification.kinematics.Actuation` (top speed, control period, torque
limit) that :func:`with_actuation` copies from the simulator's settings.  :class:`ArmPhysics`
adds what only the simulator needs: link masses, servo gains and lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

from ..identification.kinematics import Actuation, DualArmRobot, PlanarArm

_DEFAULT_ACTUATION = Actuation()

ARM_SPACING = 1.2
"""Distance (m) between the two arm bases, which both face +y."""


def default_robot() -> DualArmRobot:
    """Two arms with links of 0.45 m and 0.40 m, bases 1.2 m apart, both facing +y."""
    half = ARM_SPACING / 2
    return DualArmRobot(
        arms=(
            PlanarArm((-half, 0.0, np.pi / 2), (0.45, 0.40)),
            PlanarArm((half, 0.0, np.pi / 2), (0.45, 0.40)),
        )
    )


@dataclass(frozen=True)
class ArmPhysics:
    """Physical and servo properties shared by every arm joint.

    Attributes
    ----------
    link_mass : mass of each arm link (kg), a uniform rod.
    stiffness : PD position gain (N m / rad) of a primary (position-controlled) joint.
    damping : PD velocity gain (N m s / rad).
    torque_limit : actuator torque saturation (N m).
    max_speed : joint speed (rad/s) commanded by a move of +-1.
    max_lag : the position reference never leads the joint by more than this (rad); beyond it
        the servo pushes at a constant error instead of winding up.
    """

    link_mass: float = 1.0
    stiffness: float = 300.0
    damping: float = 10.0
    torque_limit: float = _DEFAULT_ACTUATION.torque_limit
    max_speed: float = _DEFAULT_ACTUATION.max_speed
    max_lag: float = 0.25


def robot_of(env: gym.Env) -> DualArmRobot:
    """The public robot model of a linkage environment, through any wrappers
    (``env.unwrapped.robot``); TypeError if ``env`` has none."""
    robot = getattr(env.unwrapped, "robot", None)
    if not isinstance(robot, DualArmRobot):
        raise TypeError(f"{env} has no public robot model (env.unwrapped.robot)")
    return robot


def with_actuation(robot: DualArmRobot, physics: ArmPhysics,
                   control_period: float) -> DualArmRobot:
    """``robot`` carrying the actuation of ``physics`` at ``control_period`` (s per step): the
    public model an environment hands to agents, so that they scale their commands to the
    arms actually simulated."""
    actuation = Actuation(max_speed=physics.max_speed, control_period=control_period,
                          torque_limit=physics.torque_limit)
    return replace(robot, actuation=actuation)


POSE_NOISE_FLOOR = 1e-7
"""Least std (m, rad) of a relative-pose sample: keeps the identifier's weights finite when the
sensors are set noise-free."""


class RelativePose:
    """z = T1^-1 T2 (eq. 5) for the two 2-link arms and its Jacobian in the joints, in plain
    floats (the numpy model costs about 0.1 ms a call)."""

    def __init__(self, robot: DualArmRobot) -> None:
        self.bases = [tuple(map(float, b)) for b in robot.bases]
        self.lengths = [tuple(map(float, ls)) for ls in robot.link_lengths]
        self.link_lengths = np.asarray(robot.link_lengths, dtype=float)

    def __call__(self, q: ArrayLike) -> np.ndarray:
        return self.with_jacobian(q)[0]

    def with_jacobian(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """z (3,) and dz/dq (3, 4) at joint positions q (4,)."""
        (x1, y1, h1), (x2, y2, h2) = self.bases
        (l11, l12), (l21, l22) = self.lengths
        cos, sin = math.cos, math.sin
        a1, b1, a2, b2 = (float(v) for v in np.asarray(q, dtype=float).reshape(4))
        t1, t2 = h1 + a1, h2 + a2
        phi1, phi2 = t1 + b1, t2 + b2
        c11, s11, c12, s12 = cos(t1), sin(t1), cos(phi1), sin(phi1)
        c21, s21, c22, s22 = cos(t2), sin(t2), cos(phi2), sin(phi2)
        dx = x2 + l21 * c21 + l22 * c22 - x1 - l11 * c11 - l12 * c12
        dy = y2 + l21 * s21 + l22 * s22 - y1 - l11 * s11 - l12 * s12
        ux, uy = c12 * dx + s12 * dy, -s12 * dx + c12 * dy
        dphi = (phi2 - phi1 + math.pi) % (2 * math.pi) - math.pi

        def rotated(vx: float, vy: float) -> tuple[float, float]:  # R(-phi1) v
            return c12 * vx + s12 * vy, -s12 * vx + c12 * vy

        # d(hand)/d(joint): the perpendicular of the lever from the joint to the hand
        j1 = rotated(l11 * s11 + l12 * s12, -l11 * c11 - l12 * c12)  # minus d p1 / d a1
        j2 = rotated(l12 * s12, -l12 * c12)  # minus d p1 / d b1
        j3 = rotated(-l21 * s21 - l22 * s22, l21 * c21 + l22 * c22)  # d p2 / d a2
        j4 = rotated(-l22 * s22, l22 * c22)  # d p2 / d b2
        jac = np.array([[j1[0] + uy, j2[0] + uy, j3[0], j4[0]],
                        [j1[1] - ux, j2[1] - ux, j3[1], j4[1]],
                        [-1.0, -1.0, 1.0, 1.0]])
        return np.array([ux, uy, dphi]), jac

    def covariance(self, q: ArrayLike, joint_std: float) -> np.ndarray:
        """Noise covariance (3, 3) of z from independent encoder noise of std ``joint_std``."""
        jac = self.with_jacobian(q)[1]
        return joint_std**2 * (jac @ jac.T) + POSE_NOISE_FLOOR**2 * np.eye(3)

    def noise_scale(self, joint_std: float) -> tuple[float, float]:
        """A typical std (m, rad) of z from independent joint-encoder noise (rad): each joint
        error moves the hand by at most its lever (the arm's reach for the shoulder, the last
        link for the elbow); the angle is a sum of the four joint angles."""
        lengths = self.link_lengths
        levers2 = float(np.sum(np.sum(lengths, axis=1) ** 2 + lengths[:, -1] ** 2))
        return (max(POSE_NOISE_FLOOR, joint_std * math.sqrt(levers2 / 2.0)),
                max(POSE_NOISE_FLOOR, joint_std * math.sqrt(float(lengths.size))))


STEADY_CHANGE = 0.02
"""Largest change (rad/s) of any arm joint's measured rate from one step to the next at which
the chain counts as moving steadily and its efforts as a load it holds (the identifier's
evidence against joints that did not give): 5 std of that change under the hard tier's rate
noise (3e-3 rad/s per reading), where the arms' inertia adds little to the efforts
(``STATIC_LOAD_ERROR`` of :mod:`kinexplore.identification.online.evidence`)."""


class SteadyLoad:
    """Reads the load the chain holds from the measured efforts, at the steps it moves
    steadily (every joint rate within :data:`STEADY_CHANGE` of the last step's)."""

    def __init__(self, effort_std: float) -> None:
        self.effort_std = float(effort_std)
        self.reset()

    def reset(self) -> None:
        self._last: np.ndarray | None = None

    def read(self, rates: np.ndarray, efforts: np.ndarray,
             jac: np.ndarray) -> tuple[np.ndarray, float] | None:
        """:func:`held_force` of this step's ``efforts`` (N m) through dz/dq ``jac`` (3, 4) if
        the measured ``rates`` (rad/s) changed steadily since the last reading, else None."""
        last, self._last = self._last, rates
        if last is None or float(np.max(np.abs(rates - last))) > STEADY_CHANGE:
            return None
        return held_force(jac, efforts, self.effort_std)


def held_force(jac: np.ndarray, effort: np.ndarray, effort_std: float) -> tuple[np.ndarray, float]:
    """The generalized force Q (3,) dual to the relative pose z that joint efforts (4,) (N m)
    hold, by virtual work (efforts = J^T Q with J = dz/dq (3, 4), least squares): the force
    (N) on arm 2's end effector in arm 1's axes and the moment (N m) about it.  With it the
    std (N, N m) that bounds its noise in any unit direction, from independent effort noise
    of std ``effort_std`` (N m)."""
    gram_inv = np.linalg.inv(jac @ jac.T)
    force = gram_inv @ (jac @ effort)
    return force, effort_std * math.sqrt(float(np.linalg.eigvalsh(gram_inv)[-1]))
