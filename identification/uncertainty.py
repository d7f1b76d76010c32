"""Covariance of the constants, the Cramer-Rao bound, and identifiability diagnostics."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .block_solver import reduced_information
from .chain import chain_model
from .noise import NoiseModel
from .se2 import FloatArray

RCOND = 1e-7
"""Eigenvalues of the scaled information matrix below RCOND * largest count as unexcited."""


class IdentifiabilityWarning(UserWarning):
    """The data do not determine some constants; their std is reported as inf."""


@dataclass
class Uncertainty:
    covariance: FloatArray
    std: FloatArray
    condition_number: float
    unexcited: tuple[str, ...]


def covariance_from_information(
    information: FloatArray, names: tuple[str, ...], sigma2: float = 1.0, warn: bool = True
) -> Uncertainty:
    """sigma^2 * information^-1 with a rank check on the column-scaled matrix.

    Directions the data do not excite get infinite variance instead of a confident number.
    """
    k = information.shape[0]
    if k == 0:
        return Uncertainty(np.zeros((0, 0)), np.zeros(0), 1.0, ())
    diag = np.diag(information).copy()
    scale = np.where(diag > 0, 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0)), 0.0)
    scaled = information * scale[:, None] * scale[None, :]
    eigval, eigvec = np.linalg.eigh(scaled)
    largest = float(eigval.max(initial=0.0))
    weak = eigval <= RCOND * max(largest, np.finfo(float).tiny)
    weak |= diag[np.argmax(np.abs(eigvec), axis=0)] <= 0
    condition = float(largest / eigval.min()) if eigval.min() > 0 else np.inf
    inv_eig = np.where(weak, 0.0, 1.0 / np.where(weak, 1.0, eigval))
    cov_scaled = (eigvec * inv_eig) @ eigvec.T
    cov = sigma2 * cov_scaled * scale[:, None] * scale[None, :]
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    unexcited_mask = np.zeros(k, dtype=bool)
    for j in np.flatnonzero(weak):
        unexcited_mask |= np.abs(eigvec[:, j]) > 0.1
    unexcited_mask |= diag <= 0
    std = np.where(unexcited_mask, np.inf, std)
    unexcited = tuple(n for n, m in zip(names, unexcited_mask, strict=True) if m)
    if unexcited and warn:
        warnings.warn(
            "the data do not determine " + ", ".join(unexcited)
            + f" (condition number {condition:.3g}); their std is reported as inf. "
            "Excite more motion or fix these constants.",
            IdentifiabilityWarning,
            stacklevel=3,
        )
    return Uncertainty(cov, std, condition, unexcited)


def cramer_rao_bound(
    structure: str,
    x_true: ArrayLike,
    q_true: ArrayLike,
    noise: NoiseModel | tuple[float, float] | float,
) -> Uncertainty:
    """The Cramer-Rao bound on the constants for a trajectory (true joint values) and noise.

    The per-sample joint variables are nuisance parameters: the bound is the inverse of the
    reduced (Schur-complement) information, the best any unbiased estimator can do.
    """
    model = chain_model(structure)
    parsed = NoiseModel.parse(noise)
    if parsed is None:
        raise ValueError("the Cramer-Rao bound needs a noise model")
    x, q = model._prepare(x_true, q_true)
    _, a, b = model.evaluate_planes(x, np.ascontiguousarray(q.T))
    w = parsed.weights()
    info = reduced_information(a * w[None, :, None], b * w[None, :, None])
    return covariance_from_information(info, model.param_names, 1.0)
