"""Every candidate structure in one padded form.

The padded chain has the seven symbols theta0, a0, theta1, a1, theta2, a2, theta3 (DESIGN, "The
math"); a structure with fewer joints fixes its trailing symbols to zero, and each of its joint
variables sits in one of the symbol slots.  Chains of different structures, and different
starting points of one structure, are then evaluated in the same vectorized pass.

The online identifier's restarts fit many such chains at once
(:func:`~kinexplore.identification.online.kernels.fit_chains`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .se2 import FloatArray

SYMBOLS: tuple[str, ...] = ("theta0", "a0", "theta1", "a1", "theta2", "a2", "theta3")
"""The padded chain's symbols, in chain order."""

PAD = len(SYMBOLS)
"""Symbols of the padded chain."""

def padded_evaluate(values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """z (n, 3) and dz/d(symbol) (n, 3, 7) of padded chains with symbol values (n, 7)."""
    theta = np.cumsum(values[:, 0::2], axis=1)  # (n, 4): orientation after each angle
    a = values[:, 1::2]  # (n, 3)
    cos, sin = np.cos(theta[:, :3]), np.sin(theta[:, :3])
    along_x, along_y = a * cos, a * sin
    # position change from the origin of link i to the end: sum over links >= i
    tail_x = np.cumsum(along_x[:, ::-1], axis=1)[:, ::-1]
    tail_y = np.cumsum(along_y[:, ::-1], axis=1)[:, ::-1]
    n = values.shape[0]
    z = np.empty((n, 3))
    z[:, 0] = tail_x[:, 0]
    z[:, 1] = tail_y[:, 0]
    z[:, 2] = theta[:, 3]
    d = np.zeros((n, 3, PAD))
    d[:, 0, 0:6:2] = -tail_y
    d[:, 1, 0:6:2] = tail_x
    d[:, 2, 0::2] = 1.0
    d[:, 0, 1::2] = cos
    d[:, 1, 1::2] = sin
    return z, d


@dataclass(frozen=True)
class PaddedChains:
    """Which padded slots are constants and which hold joint variables, per chain (b chains).

    ``const`` (b, 7) marks the constants; ``var_slot`` (b, 2) is the slot of each joint
    variable and ``has_var`` (b, 2) whether the chain has it.
    """

    const: np.ndarray
    var_slot: np.ndarray
    has_var: np.ndarray

    @cached_property
    def revolute(self) -> np.ndarray:
        """(b, 2): joint variables that are angles (the even slots)."""
        return self.has_var & (self.var_slot % 2 == 0)

    def take(self, rows: np.ndarray) -> PaddedChains:
        """The chains at ``rows`` (an index array; repeats allowed)."""
        return PaddedChains(self.const[rows], self.var_slot[rows], self.has_var[rows])
