"""How much the poses seen so far tell about a linkage's constants: the predicted worst standard
deviation of an estimate, from the reduced information matrix (the Cramer-Rao bound).

An estimate's error scales as noise / sqrt(information), so a training reward built on the
information of the poses an agent has produced is a dense, nearly noise-free signal for what
the final error measures -- unlike the error itself, which at the micrometre level is mostly the
noise of one particular fit.  Everything here is computed from relative poses (measured joints
and the public robot model) and a model point (structure and constants): no truth is needed.
"""

from __future__ import annotations

import numpy as np

from ..identification import chain_model
from ..identification.block_solver import reduced_information
from ..identification.method2 import fit_joints
from ..identification.se2 import FloatArray
from .harness import ANGLE_TOLERANCE, POSITION_TOLERANCE

ANGLE_SCALE = POSITION_TOLERANCE / ANGLE_TOLERANCE
"""Metres per radian at which an angle's std counts against a length's: the harness's own
``error_mm`` rule (0.5 deg as 1 mm), so the predicted worst std ranks explorations as the
final error does."""

PRIOR_STD = 0.1
"""Prior std (m, angles in m at ``ANGLE_SCALE``) that keeps the information invertible before
the poses excite every constant; the predicted std starts here and only falls."""


def pose_information(structure: str, x: FloatArray, z: FloatArray,
                     noise: tuple[float, float]) -> FloatArray:
    """Reduced information matrix (k, k) about constants x of poses z (l, 3), the joint
    variables eliminated; ``noise`` is the (position m, angle rad) std of one pose."""
    model = chain_model(structure)
    x = np.asarray(x, dtype=float)
    z = np.atleast_2d(np.asarray(z, dtype=float))
    q = fit_joints(structure, x, z)
    _, a, b = model.evaluate_planes(x, np.ascontiguousarray(q.T))
    whiten = 1.0 / np.array([noise[0], noise[0], noise[1]])
    return reduced_information(a * whiten[None, :, None], b * whiten[None, :, None])


def predicted_covariance(structure: str, information: FloatArray) -> FloatArray | None:
    """Predicted covariance (k, k) of the constants in m^2 (angles at ``ANGLE_SCALE``) given
    the information matrix and the ``PRIOR_STD`` prior; None if it cannot be inverted."""
    model = chain_model(structure)
    scale = np.where(model.angle_params, ANGLE_SCALE, 1.0)  # m per natural unit
    prior = np.diag((scale / PRIOR_STD) ** 2)
    try:
        cov = np.linalg.inv(information + prior)
    except np.linalg.LinAlgError:
        return None
    return cov * np.outer(scale, scale)


def worst_std(structure: str, information: FloatArray) -> float:
    """Largest predicted std (m, angles at ``ANGLE_SCALE``) of the constants given the
    information matrix and the ``PRIOR_STD`` prior."""
    if chain_model(structure).n_params == 0:
        return 0.0
    cov = predicted_covariance(structure, information)
    if cov is None:
        return PRIOR_STD
    return float(np.sqrt(np.clip(np.max(np.diag(cov)), 0.0, PRIOR_STD**2)))
