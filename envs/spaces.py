"""Action and observation spaces of the linkage environments, and their conversions."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from ..constants import N_JOINTS, PARAM_SLOTS

MAX_JOINT_SPEED = 10.0
"""Bound (rad/s) of the observed joint velocities (faster readings are clipped)."""

MAX_LENGTH = 2.0
"""Bound (m) of an estimated length in the observation."""

MAX_STD = 10.0
"""Bound of an observed standard deviation (m or rad); unidentifiable constants read as this."""

MAX_RESIDUAL = 1.0
"""Bound (m) of the observed fit residual."""

PI32 = np.float32(np.pi)


def action_space() -> spaces.Dict:
    return spaces.Dict({
        "pas": spaces.MultiBinary(N_JOINTS),
        "move": spaces.Box(-1.0, 1.0, (N_JOINTS,), np.float32),
    })


def observation_space(n_candidates: int, max_effort: float) -> spaces.Dict:
    lengths = [n.startswith("a") for n in PARAM_SLOTS]
    est_low = np.array([0.0 if is_len else -PI32 for is_len in lengths], np.float32)
    est_high = np.array([MAX_LENGTH if is_len else PI32 for is_len in lengths], np.float32)
    box = spaces.Box
    return spaces.Dict({
        "joint_pos": box(-PI32, PI32, (N_JOINTS,), np.float32),
        "joint_vel": box(-MAX_JOINT_SPEED, MAX_JOINT_SPEED, (N_JOINTS,), np.float32),
        "joint_effort": box(-max_effort, max_effort, (N_JOINTS,), np.float32),
        "pas": spaces.MultiBinary(N_JOINTS),
        "structure_probs": box(0.0, 1.0, (n_candidates,), np.float32),
        "estimate": box(est_low, est_high, (len(PARAM_SLOTS),), np.float32),
        "std": box(0.0, MAX_STD, (len(PARAM_SLOTS),), np.float32),
        "residual": box(0.0, MAX_RESIDUAL, (1,), np.float32),
    })


def parse_action(action: Any) -> tuple[np.ndarray, np.ndarray]:
    """PAS flags (bool, 4) and moves clipped to [-1, 1] (4); ValueError on NaN/inf or bad shape."""
    try:
        pas, move = action["pas"], action["move"]
    except (TypeError, KeyError, IndexError) as err:
        raise ValueError(f"action must be a dict with 'pas' and 'move', got {action!r}") from err
    pas = np.asarray(pas, dtype=float).reshape(-1)
    move = np.asarray(move, dtype=float).reshape(-1)
    if pas.size != N_JOINTS or move.size != N_JOINTS:
        raise ValueError(f"'pas' and 'move' need {N_JOINTS} values each")
    if not (np.isfinite(pas).all() and np.isfinite(move).all()):
        raise ValueError(f"action contains NaN or inf: {action!r}")
    return pas > 0.5, np.clip(move, -1.0, 1.0)


def dict_space(space: spaces.Space) -> spaces.Dict:
    """``space`` as the Dict it must be (an environment's observation space); TypeError if
    it is not one."""
    if not isinstance(space, spaces.Dict):
        raise TypeError(f"expected a Dict observation space, got {type(space).__name__}")
    return space


def dict_box(space: spaces.Dict, key: str) -> spaces.Box:
    """The Box ``space[key]``; TypeError if that entry is not a Box."""
    entry = space[key]
    if not isinstance(entry, spaces.Box):
        raise TypeError(f"observation entry {key!r} must be a Box, got {type(entry).__name__}")
    return entry


BOX_KEYS = ("joint_pos", "joint_vel", "joint_effort", "structure_probs", "estimate", "std",
            "residual")


class ObservationBuilder:
    """Assembles observations inside ``space`` with one clip over all boxes (fast, never NaN)."""

    def __init__(self, space: spaces.Dict) -> None:
        self.space = space
        boxes = [dict_box(space, k) for k in BOX_KEYS]
        self.low = np.concatenate([b.low for b in boxes]).astype(np.float32)
        self.high = np.concatenate([b.high for b in boxes]).astype(np.float32)
        ends = np.cumsum([b.shape[0] for b in boxes])
        where = dict(zip(BOX_KEYS, zip([0, *ends[:-1]], ends, strict=True), strict=True))
        # each entry's slice of the flat array, in the space's own key order
        self.slices = [(k, None if k == "pas" else slice(*map(int, where[k])))
                       for k in space.spaces]

    def __call__(self, joint_pos: np.ndarray, joint_vel: np.ndarray, joint_effort: np.ndarray,
                 pas: np.ndarray, belief: tuple[np.ndarray, np.ndarray, np.ndarray, float]
                 ) -> dict[str, np.ndarray]:
        """``belief`` is the identifier's (probabilities, estimate slots, std slots, residual)
        (:meth:`~kinexplore.identification.online.OnlineIdentifier.slot_values`)."""
        probs, est, std, residual = belief
        wrapped = (np.asarray(joint_pos) + np.pi) % (2 * np.pi) - np.pi
        std = np.where(np.isfinite(std), std, MAX_STD)
        flat = np.concatenate([wrapped, joint_vel, joint_effort, probs, est, std, [residual]])
        flat = flat.astype(np.float32)
        flat[np.isnan(flat)] = 0.0  # infinities are clipped to the bounds
        np.clip(flat, self.low, self.high, out=flat)
        pas = np.asarray(pas, dtype=np.int8)
        return {k: flat[part] if part is not None else pas for k, part in self.slices}
