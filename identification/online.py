"""Identification on a growing stream of poses: a sample buffer and warm-started selection.

Both the environments' back end and the scripted agents collect one relative pose per step and
refit now and then; this module is what they share.  A still chain adds no information, only
cost, so a pose is kept only when it moved; a refit sees an evenly thinned subset; each
candidate structure starts from its previous estimate.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from .se2 import FloatArray
from .selection import SelectionResult, select_structure
from .validation import IdentificationError


class PoseSamples:
    """Relative poses kept when they moved by ``min_motion`` (m, or rad times ``angle_lever``
    metres per radian) since the last kept one."""

    def __init__(self, min_motion: float, angle_lever: float = 1.0) -> None:
        self.min_motion = float(min_motion)
        self.angle_lever = float(angle_lever)
        self.samples: list[FloatArray] = []

    def __len__(self) -> int:
        return len(self.samples)

    def add(self, z: FloatArray) -> bool:
        """Keep ``z`` if it moved; True if kept."""
        z = np.asarray(z, dtype=float)
        if self.samples:
            last = self.samples[-1]
            d = np.hypot(z[0] - last[0], z[1] - last[1])
            dphi = abs((z[2] - last[2] + np.pi) % (2 * np.pi) - np.pi)
            if max(d, self.angle_lever * dphi) <= self.min_motion:
                return False
        self.samples.append(z.copy())
        return True

    def data(self, max_samples: int) -> FloatArray:
        """The samples, evenly thinned to at most ``max_samples`` rows, shape (l, 3)."""
        z = np.array(self.samples)
        if len(z) > max_samples:
            z = z[np.linspace(0, len(z) - 1, max_samples).round().astype(int)]
        return z


def warm_selection(
    z: FloatArray,
    candidates: tuple[str, ...],
    fit: Callable,
    warm: dict[str, FloatArray],
    **options,
) -> SelectionResult | None:
    """Structure selection with ``fit`` per candidate, quietly; None if nothing could be fitted.

    Over-complex candidates are routinely ill-conditioned on a stream, so their warnings are
    silenced; every finite estimate is stored in ``warm`` for the next refit.
    """
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            sel = select_structure(z, candidates, fit=fit, **options)
    except (IdentificationError, np.linalg.LinAlgError, ValueError):
        return None
    for s, result in sel.results.items():
        if np.all(np.isfinite(result.x)):
            warm[s] = np.asarray(result.x, dtype=float)
    return sel
