"""The paper's exploratory trajectories (section 4), generalized to any mobility m.

* Example 1 (circle): arm 1's end effector follows a circle while arm 2 complies (PAS = arm 1).
* Example 2 (line): arm 1's end effector runs back and forth on a straight line while arm 2's
  proximal joint is held (PAS = arm 1 + arm 2's shoulder).

The primary set is the one the mobility search validated.  When it holds both of arm 1's
joints the paths are traced in Cartesian space by arm 1 exactly as in the paper, any other
primary joints held still.  Otherwise (another set proved better conditioned) the same shapes
are traced in joint space: the circle by two primary joints in quadrature, the line by one
primary joint swinging, the rest held.

When a primary joint strains (an unknown joint limit of the object) the motion reverses and
the path is re-anchored where the hand is, so the tracker never keeps pushing into the limit.
"""

from __future__ import annotations

import numpy as np

from ..constants import N_JOINTS
from ..identification.kinematics import DualArmRobot
from .motion import Backoff, CartesianTracker, pas_mask

SWING = 0.6
"""Normalized speed of a joint-space swing (a fraction of the top joint speed)."""


class PaperTrajectory:
    """A sub-policy: ``act(obs)`` returns the next action of the chosen path."""

    def __init__(self, robot: DualArmRobot, mobility: int, joints: tuple[int, ...],
                 kind: str = "circle", radius: float = 0.12, period: float = 6.0) -> None:
        if kind not in ("circle", "line"):
            raise ValueError(f"kind must be 'circle' or 'line', got {kind!r}")
        if len(joints) != mobility:
            raise ValueError(f"a PAS of {mobility} joints is needed, got {joints}")
        self.kind = kind
        self.joints = tuple(joints)
        self.pas = pas_mask(self.joints)
        self.cartesian = {0, 1} <= set(self.joints)
        self.tracker = CartesianTracker(robot)
        self.radius = radius  # m: circle radius, or the line's half-length
        self.omega = 2 * np.pi / period  # rad/s
        self.backoff = Backoff(robot.actuation.strain_effort)
        self.control_period = robot.actuation.control_period  # s
        self.phase = 0.0
        self.centre: np.ndarray | None = None
        self.robot = robot

    def act(self, obs: dict) -> dict[str, np.ndarray]:
        q = np.asarray(obs["joint_pos"], dtype=float)
        sign_before = self.backoff.sign
        direction = self.backoff.update(obs, self.pas)
        self.phase += direction * self.omega * self.control_period
        move = np.zeros(N_JOINTS)
        if self.cartesian:
            tip = self.robot.arms[0].forward(q[:2])[:2]
            if self.centre is None or direction != sign_before:
                self.centre = tip - self._offset(self.phase)  # (re-)anchor where the hand is
            target, velocity = self._path()
            move[:2] = self.tracker.move(q[:2], target, direction * velocity)
        else:
            moving = [j for j in self.joints if j not in (2,)] or list(self.joints)
            if self.kind == "circle" and len(moving) >= 2:
                move[moving[0]] = SWING * np.cos(self.phase)
                move[moving[1]] = SWING * np.sin(self.phase)
            else:
                move[moving[0]] = SWING * np.cos(self.phase)
            move *= direction
        return {"pas": self.pas.copy(), "move": np.clip(move, -1, 1).astype(np.float32)}

    def _offset(self, t: float) -> np.ndarray:
        if self.kind == "circle":
            return self.radius * np.array([np.cos(t), np.sin(t)])
        return self.radius * np.sin(t) * np.array([0.0, 1.0])

    def _path(self) -> tuple[np.ndarray, np.ndarray]:
        r, w, t = self.radius, self.omega, self.phase
        target = self.centre + self._offset(t)
        if self.kind == "circle":
            velocity = r * w * np.array([-np.sin(t), np.cos(t)])
        else:  # arm 1's straight path, as in Example 2 (a vertical line, x held)
            velocity = r * w * np.cos(t) * np.array([0.0, 1.0])
        return target, velocity
