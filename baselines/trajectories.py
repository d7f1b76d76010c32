"""The paper's exploratory trajectories (section 4), generalized to any mobility m.

* Example 1 (circle): arm 1's end effector follows a circle while arm 2 complies.  With m = 2
  the PAS is arm 1's two joints; with m = 3 arm 2's proximal joint is added and held; with
  m = 1 only arm 1's shoulder is driven (sinusoidally: one joint cannot trace a circle).
* Example 2 (line): arm 1's end effector runs back and forth on a straight line with arm 2's
  proximal joint held (PAS = arm 1 + arm 2 q1 for m = 3), the same reductions otherwise.

Both reverse when a primary joint strains (a joint limit of the unknown object), so that the
exploration never forces the chain.
"""

from __future__ import annotations

import numpy as np

from ..identification.kinematics import DualArmRobot
from .motion import CONTROL_PERIOD, MAX_SPEED, PAS_CHOICES, Backoff, CartesianTracker, pas_mask


class PaperTrajectory:
    """A sub-policy: ``act(obs)`` returns the next action of the chosen path."""

    def __init__(self, robot: DualArmRobot, mobility: int, kind: str = "circle",
                 radius: float = 0.12, period: float = 6.0) -> None:
        if kind not in ("circle", "line"):
            raise ValueError(f"kind must be 'circle' or 'line', got {kind!r}")
        self.kind = kind
        self.mobility = mobility
        self.pas = pas_mask(PAS_CHOICES[mobility][0])
        self.tracker = CartesianTracker(robot)
        self.radius = radius  # m: circle radius, or the line's half-length
        self.omega = 2 * np.pi / period  # rad/s
        self.backoff = Backoff()
        self.phase = 0.0
        self.centre: np.ndarray | None = None
        self.robot = robot

    def act(self, obs: dict) -> dict[str, np.ndarray]:
        q = np.asarray(obs["joint_pos"], dtype=float)
        move = np.zeros(4)
        direction = self.backoff.update(obs, self.pas)
        self.phase += direction * self.omega * CONTROL_PERIOD
        if self.mobility == 1:
            move[0] = np.cos(self.phase)  # the shoulder swings
        else:
            tip = self.robot.arms[0].forward(q[:2])[:2]
            if self.centre is None:  # the path starts where the hand is
                self.centre = tip - (np.array([self.radius, 0.0]) if self.kind == "circle"
                                     else np.zeros(2))
            target, velocity = self._path()
            move[:2] = self.tracker.move(q[:2], target, direction * velocity)
        return {"pas": self.pas.copy(), "move": np.clip(move, -1, 1).astype(np.float32)}

    def _path(self):
        r, w, t = self.radius, self.omega, self.phase
        if self.kind == "circle":
            target = self.centre + r * np.array([np.cos(t), np.sin(t)])
            velocity = r * w * np.array([-np.sin(t), np.cos(t)])
        else:  # a diagonal line through the start, as arm 1's straight path in Example 2
            axis = np.array([0.0, 1.0])
            target = self.centre + r * np.sin(t) * axis
            velocity = r * w * np.cos(t) * axis
        return target, velocity


__all__ = ["PaperTrajectory", "MAX_SPEED"]
