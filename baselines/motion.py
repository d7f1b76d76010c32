"""Motion primitives for scripted agents: PAS masks, Cartesian tracking, force back-off.

Agents command normalized joint velocities (a move of 1 is the arm's top joint speed).  The
arms' top speed, control period and strain level are properties of the public robot
(``robot.actuation``); the Cartesian paths of the paper's examples are tracked in closed loop
with the public forward kinematics.
"""

from __future__ import annotations

import numpy as np

from ..constants import N_JOINTS
from ..identification.kinematics import DualArmRobot
from ..identification.se2 import FloatArray

PRESS_PATTERNS: tuple[tuple[float, ...], ...] = (
    (1, 1, 1, 1), (1, -1, -1, 1), (1, 1, -1, -1), (1, -1, 1, -1),
    (-1, -1, -1, -1), (-1, 1, 1, -1), (-1, -1, 1, 1), (-1, 1, -1, 1))
"""Signs of the four joints' moves in the presses, one after another: every joint primary, so
that the chain cannot move and the servos load it -- each pattern in another direction of the
internal wrench."""

PRESS_STEPS = 5
"""Steps of one press pattern: at ``PRESS_SPEED`` the servos' position error reaches the strain
effort (6 N m at 300 N m/rad) in about four steps."""

PRESS_SPEED = 0.3
"""Normalized speed of a press (a fraction of the top joint speed)."""

MAX_SECONDARY_RATE = 0.8
"""rad/s: a compliant (secondary) arm joint swinging faster than this means the chain is near
a singular pose, where the free arm's momentum whips the object's joints into their limits."""


def govern(action: dict[str, np.ndarray], obs: dict) -> dict[str, np.ndarray]:
    """Brake while a secondary joint swings faster than :data:`MAX_SECONDARY_RATE`: hold every
    joint where it is for one step (observed joint rates only).  All four servos then soak up
    the swing; holding still over-constrains the chain, but without motion that costs nothing.
    """
    secondary = ~np.asarray(action["pas"], dtype=bool)
    rates = np.abs(np.asarray(obs["joint_vel"], dtype=float))[secondary]
    if float(rates.max(initial=0.0)) <= MAX_SECONDARY_RATE:
        return action
    return {"pas": np.ones_like(action["pas"]), "move": np.zeros_like(action["move"])}


def pas_mask(joints: tuple[int, ...]) -> np.ndarray:
    mask = np.zeros(N_JOINTS, dtype=np.int8)
    mask[list(joints)] = 1
    return mask


class CartesianTracker:
    """Drives arm 1's end effector along a planar path with arm 1's two joints (closed loop)."""

    def __init__(self, robot: DualArmRobot, gain: float = 4.0) -> None:
        self.arm = robot.arms[0]
        self.max_speed = robot.actuation.max_speed  # rad/s of a move of 1
        self.gain = gain  # 1/s: position error corrected per second

    def move(self, q_arm1: FloatArray, target_xy: FloatArray,
             velocity_xy: FloatArray) -> np.ndarray:
        """Normalized joint moves (2,) for arm 1 to follow target with feed-forward velocity."""
        tip = self.arm.forward(q_arm1)[:2]
        jac = self.arm.jacobian(q_arm1)[:2, :]
        want = np.asarray(velocity_xy) + self.gain * (np.asarray(target_xy) - tip)
        qdot = np.linalg.lstsq(jac, want, rcond=1e-3)[0]
        return qdot / self.max_speed


class Backoff:
    """Reverses a scripted motion when a primary joint strains against the chain: its
    |effort| exceeds ``threshold`` (N m; the robot's ``actuation.strain_effort``)."""

    def __init__(self, threshold: float, cooldown: int = 15) -> None:
        self.threshold = threshold
        self.cooldown = cooldown
        self.sign = 1.0
        self._wait = 0

    def update(self, obs: dict, pas: np.ndarray) -> float:
        """+1 or -1: the direction to run the motion in."""
        if self._wait > 0:
            self._wait -= 1
        elif np.any(np.abs(np.asarray(obs["joint_effort"]))[pas.astype(bool)] > self.threshold):
            self.sign = -self.sign
            self._wait = self.cooldown
        return self.sign


class Presses:
    """Presses of the locked chain: every joint primary, the servos pushing in each of
    ``PRESS_PATTERNS`` in turn for ``PRESS_STEPS`` steps, turning back when strained
    (``backoff``, which the caller's own motion may share).  A joint with stiction that no
    motion loads looks absent; presses load every joint of the chain in eight directions of the
    internal wrench, so that the identifier's judge sees loads that would have broken it loose
    (:mod:`kinexplore.identification.online.evidence`)."""

    def __init__(self, backoff: Backoff) -> None:
        self.backoff = backoff
        self.left = 0  # press steps left
        self.patterns = 0  # press patterns run

    @property
    def active(self) -> bool:
        return self.left > 0

    def start(self) -> None:
        """Run every pattern once from the next step."""
        self.left = PRESS_STEPS * len(PRESS_PATTERNS)

    def act(self, obs: dict) -> dict[str, np.ndarray]:
        """One step of the presses."""
        pas = np.ones(N_JOINTS, dtype=np.int8)
        self.left -= 1
        pattern = PRESS_PATTERNS[self.patterns % len(PRESS_PATTERNS)]
        if self.left % PRESS_STEPS == 0:
            self.patterns += 1
        sign = self.backoff.update(obs, pas)
        move = PRESS_SPEED * sign * np.asarray(pattern, dtype=float)
        return {"pas": pas, "move": move.astype(np.float32)}
