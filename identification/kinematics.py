"""Forward kinematics of planar serial arms with revolute joints: the public robot model.

The end-effector frame sits at the tip of the last link with its x-axis along that link.  Joint
angles are relative (each measured from the previous link), as the arms' encoders report them.
The model also carries the arms' :class:`Actuation` (top joint speed, control period, torque
limit): what an agent needs to scale its commands, read from the same public model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike

from .se2 import FloatArray, compose, relative


@dataclass(frozen=True)
class PlanarArm:
    """A planar r-link arm: base pose (x m, y m, heading rad) and link lengths (m)."""

    base: tuple[float, float, float]
    link_lengths: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.base) != 3 or not np.all(np.isfinite(self.base)):
            raise ValueError(f"base must be three finite numbers (x, y, heading), got {self.base}")
        lengths = np.asarray(self.link_lengths, dtype=float)
        if lengths.ndim != 1 or lengths.size == 0 or np.any(lengths <= 0):
            raise ValueError(f"link_lengths must be positive, got {self.link_lengths}")

    @property
    def dof(self) -> int:
        return len(self.link_lengths)

    @property
    def reach(self) -> float:
        return float(np.sum(self.link_lengths))

    def link_poses(self, joint_pos: ArrayLike) -> FloatArray:
        """Pose of the far end of every link, shape ``(..., r, 3)``."""
        q = np.asarray(joint_pos, dtype=float)
        if q.shape[-1] != self.dof:
            raise ValueError(f"expected {self.dof} joint positions, got shape {q.shape}")
        heading = self.base[2] + np.cumsum(q, axis=-1)
        lengths = np.asarray(self.link_lengths)
        x = self.base[0] + np.cumsum(lengths * np.cos(heading), axis=-1)
        y = self.base[1] + np.cumsum(lengths * np.sin(heading), axis=-1)
        return np.stack([x, y, heading], axis=-1)

    def forward(self, joint_pos: ArrayLike) -> FloatArray:
        """End-effector pose in the world, shape ``(..., 3)``."""
        return self.link_poses(joint_pos)[..., -1, :]

    def jacobian(self, joint_pos: ArrayLike) -> FloatArray:
        """Geometric Jacobian d(x, y, phi)/dq of the end effector, shape ``(..., 3, r)``."""
        poses = self.link_poses(joint_pos)
        tip = poses[..., -1, :]
        joint_xy = np.concatenate(
            [np.broadcast_to(np.asarray(self.base[:2]), poses[..., :1, :2].shape),
             poses[..., :-1, :2]],
            axis=-2,
        )
        dx = tip[..., None, 0] - joint_xy[..., 0]
        dy = tip[..., None, 1] - joint_xy[..., 1]
        return np.stack([-dy, dx, np.ones_like(dx)], axis=-2)

    def inverse(self, pose_xy: ArrayLike, elbow: int = 1) -> FloatArray:
        """Joint angles placing a 2-link arm's tip at ``pose_xy`` (elbow sign +1 or -1).

        Raises ValueError when the point is out of reach.
        """
        if self.dof != 2:
            raise NotImplementedError("closed-form inverse kinematics exists for 2-link arms only")
        l1, l2 = self.link_lengths
        p = np.asarray(pose_xy, dtype=float)
        c, s = np.cos(self.base[2]), np.sin(self.base[2])
        dx, dy = p[..., 0] - self.base[0], p[..., 1] - self.base[1]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        cos_q2 = (lx**2 + ly**2 - l1**2 - l2**2) / (2 * l1 * l2)
        if np.any(np.abs(cos_q2) > 1.0):
            raise ValueError(f"point {p} is out of reach of the arm based at {self.base}")
        q2 = elbow * np.arccos(np.clip(cos_q2, -1.0, 1.0))
        q1 = np.arctan2(ly, lx) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        return np.stack([q1, q2], axis=-1)


STRAIN_FRACTION = 0.6
"""Fraction of the torque limit above which a primary joint is taken to strain against the
chain (a joint limit of the object, or an over-constrained closure): well below saturation, so
a strained joint is noticed before two servos at their limit can break the object."""


@dataclass(frozen=True)
class Actuation:
    """The arms' drives and control loop as an agent may know them (the same for every joint).

    The environment fills this from its own physics and time step when it builds its public
    robot (``env.unwrapped.robot.actuation``); the defaults are the default environments'.

    Attributes
    ----------
    max_speed : joint speed (rad/s) commanded by a normalized move of +-1.
    control_period : seconds per environment step.
    torque_limit : actuator torque saturation (N m).
    """

    max_speed: float = 0.5
    control_period: float = 0.04
    torque_limit: float = 10.0

    def __post_init__(self) -> None:
        for name in ("max_speed", "control_period", "torque_limit"):
            value = getattr(self, name)
            if not (isinstance(value, Real) and np.isfinite(float(value)) and float(value) > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")

    @property
    def strain_effort(self) -> float:
        """|effort| (N m) of a primary joint above which it strains: ``STRAIN_FRACTION`` of
        the torque limit."""
        return STRAIN_FRACTION * self.torque_limit


@dataclass(frozen=True)
class DualArmRobot:
    """The public robot model: two planar arms (arm 1's end effector is the reference frame)
    and their actuation."""

    arms: tuple[PlanarArm, PlanarArm] = field(
        default_factory=lambda: (
            PlanarArm((0.0, 0.0, 0.0), (1.0, 1.0)),
            PlanarArm((2.0, 0.0, 0.0), (1.0, 1.0)),
        )
    )
    actuation: Actuation = field(default_factory=Actuation)

    @property
    def bases(self) -> FloatArray:
        """Base poses, shape (2, 3): x (m), y (m), heading (rad)."""
        return np.array([a.base for a in self.arms], dtype=float)

    @property
    def link_lengths(self) -> FloatArray:
        """Link lengths, shape (2, r) in metres."""
        return np.array([a.link_lengths for a in self.arms], dtype=float)

    @property
    def dof(self) -> int:
        return sum(a.dof for a in self.arms)

    def split(self, joint_pos: ArrayLike) -> tuple[FloatArray, FloatArray]:
        q = np.asarray(joint_pos, dtype=float)
        r1 = self.arms[0].dof
        return q[..., :r1], q[..., r1:]

    def end_effectors(self, joint_pos: ArrayLike) -> tuple[FloatArray, FloatArray]:
        q1, q2 = self.split(joint_pos)
        return self.arms[0].forward(q1), self.arms[1].forward(q2)

    def relative_pose(self, joint_pos: ArrayLike) -> FloatArray:
        """z = T1^-1 T2 (eq. 5): arm 2's end effector in arm 1's, shape ``(..., 3)``."""
        t1, t2 = self.end_effectors(joint_pos)
        return relative(t1, t2)


def relative_pose(arm1: PlanarArm, q1: ArrayLike, arm2: PlanarArm, q2: ArrayLike) -> FloatArray:
    """z = T1^-1 T2 for two arms at joint positions q1 and q2 (eq. 5)."""
    return relative(arm1.forward(q1), arm2.forward(q2))


__all__ = ["Actuation", "PlanarArm", "DualArmRobot", "relative_pose", "compose"]
