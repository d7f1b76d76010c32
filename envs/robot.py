"""The public robot: two planar 2-link arms, their kinematics and their physical properties.

The kinematic model (:class:`~kinexplore.identification.kinematics.DualArmRobot`) is public
information an agent may read (``env.unwrapped.robot``), with the arms'
:class:`~kinexplore.identification.kinematics.Actuation` (top speed, control period, torque
limit) that :func:`with_actuation` copies from the simulator's settings.  :class:`ArmPhysics`
adds what only the simulator needs: link masses, servo gains and lag.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import gymnasium as gym
import numpy as np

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
