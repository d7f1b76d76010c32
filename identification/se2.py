"""Planar rigid transforms (SE(2)) as (x, y, phi) arrays, vectorized over leading axes.

Poses are stored as ``(..., 3)`` arrays ``(x, y, phi)`` in metres and radians.  Angles are always
compared modulo 2*pi: use :func:`wrap_angle` on every angle difference.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
"""A mask: what indexes an array by where it is True (never a float array)."""


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap angles to the half-open interval (-pi, pi]."""
    a = np.asarray(angle, dtype=float)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    # np.mod maps +pi to -pi; the canonical interval keeps +pi.
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def compose(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Pose of frame b expressed in the parent of a: ``T_a @ T_b``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, a[..., 2] + b[..., 2]], axis=-1)


def inverse(a: ArrayLike) -> FloatArray:
    """Inverse transform ``T_a^-1``."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -(c * a[..., 0] + s * a[..., 1])
    y = -(-s * a[..., 0] + c * a[..., 1])
    return np.stack([x, y, -a[..., 2]], axis=-1)


def relative(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Pose of b in the frame of a, ``T_a^-1 T_b`` (the paper's eq. 5), angle wrapped."""
    rel = compose(inverse(a), b)
    rel[..., 2] = wrap_angle(rel[..., 2])
    return rel


def pose_error(a: ArrayLike, b: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Position distance (m) and absolute wrapped angle difference (rad) between poses."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    dist = np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1])
    return dist, np.abs(wrap_angle(a[..., 2] - b[..., 2]))
