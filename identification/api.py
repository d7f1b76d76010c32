"""The library's front door: :func:`identify` picks the method and the starting points."""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike

from .chain import chain_model
from .method1 import ELIMINABLE, fit_method1
from .method2 import fit_method2
from .noise import NoiseModel
from .result import IdentificationResult
from .se2 import FloatArray
from .uncertainty import IdentifiabilityWarning
from .validation import check_initial, check_samples

METHODS = ("I", "II")


def random_start(structure: str, z: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random guess on the scale of the data: lengths up to the largest distance seen."""
    model = chain_model(structure)
    scale = float(np.max(np.hypot(z[:, 0], z[:, 1]))) + 1e-3
    x = np.where(model.angle_params, rng.uniform(-np.pi, np.pi, model.n_params),
                 rng.uniform(0.0, scale, model.n_params))
    return x


def identify(
    z: ArrayLike,
    structure: str,
    *,
    method: str = "II",
    x0: ArrayLike | dict | None = None,
    noise: NoiseModel | tuple[float, float] | float | None = None,
    n_starts: int = 4,
    seed: int | None = None,
    max_iter: int = 200,
    warn: bool = True,
) -> IdentificationResult:
    """Identify the constants of a chain of known ``structure`` from relative poses z (l, 3).

    Parameters
    ----------
    z : relative poses (x m, y m, phi rad) of arm 2's end effector in arm 1's, one per row.
    structure : ``"rigid"``/``""``, ``"R"``, ``"P"``, ``"RR"``, ``"RP"``, ``"PR"`` or ``"PP"``.
    method : ``"II"`` (default; Levenberg-Marquardt with per-sample elimination) or ``"I"``
        (joint variables eliminated; rigid, R and P only).
    x0 : initial constants (array in ``param_names`` order, or dict by name).  Without it the
        blind algebraic guess is used and, if that fit does not converge, ``n_starts`` random
        restarts drawn from ``seed``.
    noise : known noise std, one number (m and rad alike) or (position m, angle rad); estimated
        from the residuals when omitted.
    """
    z = check_samples(z)
    method = str(method).upper()
    if method not in METHODS:
        raise ValueError(f"method must be 'I' or 'II', got {method!r}")
    model = chain_model(structure)
    if method == "I" and model.structure not in ELIMINABLE:
        return fit_method1(z, structure)  # raises the explanatory IdentificationError

    def run(start: FloatArray | None) -> IdentificationResult:
        if method == "I":
            return fit_method1(z, structure, x0=start, noise=noise, max_iter=max_iter,
                               warn=False)
        return fit_method2(z, structure, x0=start, noise=noise, max_iter=max_iter, warn=False)

    start = check_initial(model, x0)
    best = run(start)
    if x0 is None and not best.converged:
        rng = np.random.default_rng(seed)
        for _ in range(n_starts):
            candidate = run(random_start(model.structure, z, rng))
            if candidate.converged and (not best.converged or candidate.cost < best.cost):
                best = candidate
    if warn and best.unexcited:
        warnings.warn(
            f"the data do not determine {', '.join(best.unexcited)} "
            f"(condition number {best.condition_number:.3g}); their std is reported as inf",
            IdentifiabilityWarning,
            stacklevel=2,
        )
    return best
