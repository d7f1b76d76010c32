"""What "identified" means, in one place: tolerances, the error of an estimate, the confidence
test, and the information helpers that predict how well poses determine a chain.

The environment's reward, its identification test, the evaluation harness, the scripted agents,
the training rewards and the shield all read these names; nothing else declares them.

An estimate's error is one number in metres: the largest error of its constants, each angle
counted through :data:`ANGLE_LEVER` -- the tolerance ratio, so that 0.5 deg weighs as 1 mm and
an error of 1 tolerance is :data:`POSITION_TOLERANCE` whatever the constant.  A wrong structure
(or no estimate) scores :data:`ERROR_CAP`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .block_solver import reduced_information
from .chain import ChainModel, chain_model
from .method2 import fit_joints
from .se2 import FloatArray, wrap_angle

POSITION_TOLERANCE = 1e-3
"""Tolerance (m) on every constant length of an identified chain."""

ANGLE_TOLERANCE = float(np.radians(0.5))
"""Tolerance (rad) on every constant angle of an identified chain."""

ANGLE_LEVER = POSITION_TOLERANCE / ANGLE_TOLERANCE
"""Metres per radian at which an angle error counts against a length error (0.1146 m/rad):
the tolerance ratio, so that the single-number error is in units of the tolerances."""

ERROR_CAP = 0.25
"""Error (m) of a wrong structure or of no estimate; constant errors saturate here (250
tolerances: a length as long as the scissors' blade)."""

IDENTIFIED_PROBABILITY = 0.99
"""Posterior probability the top structure needs for a confident identification."""

STD_FRACTION = 1.0 / 3.0
"""Largest std, as a fraction of its tolerance, every constant may have at a confident
identification: a calibrated estimate is then within tolerance at three standard deviations."""

PRIOR_STD = 0.1
"""Prior std (m; angles as m through :data:`ANGLE_LEVER`) that keeps the information invertible
before the poses excite every constant: a predicted std starts here and only falls."""


def tolerances(model: ChainModel) -> FloatArray:
    """Each constant's tolerance in :attr:`ChainModel.param_names` order (m or rad)."""
    return np.where(model.angle_params, ANGLE_TOLERANCE, POSITION_TOLERANCE)


def parameter_errors(structure: str, x: ArrayLike, truth: ArrayLike) -> FloatArray:
    """Absolute error of each constant (m or rad; angles modulo 2 pi) between the canonical
    forms of x and the truth (every sign-flip variant of a chain has the same canonical form,
    so this is the symmetry-aware error)."""
    model = chain_model(structure)
    est = model.canonical(np.asarray(x, dtype=float))[0]
    ref = model.canonical(np.asarray(truth, dtype=float))[0]
    err = np.abs(est - ref)
    angles = model.angle_params
    err[angles] = np.abs(wrap_angle(est[angles] - ref[angles]))
    return err


def estimate_error(true_structure: str, truth: ArrayLike, structure: str | None,
                   x: ArrayLike | None) -> float:
    """Error (m) of an estimate: its largest constant error, angles through ``ANGLE_LEVER``;
    ``ERROR_CAP`` if the structure is not the true one or there is no estimate."""
    if x is None or structure is None or structure != true_structure:
        return ERROR_CAP
    model = chain_model(structure)
    if model.n_params == 0:
        return 0.0
    err = parameter_errors(structure, x, truth)
    scaled = np.where(model.angle_params, err * ANGLE_LEVER, err)
    return float(min(ERROR_CAP, np.max(scaled)))


def within_tolerance(true_structure: str, truth: ArrayLike, structure: str | None,
                     x: ArrayLike | None) -> bool:
    """Right structure and every constant within its tolerance."""
    if x is None or structure is None or structure != true_structure:
        return False
    model = chain_model(structure)
    return bool(np.all(parameter_errors(structure, x, truth) <= tolerances(model)))


def is_confident(probability: float, structure: str | None, std: ArrayLike | None) -> bool:
    """The confident-identification test: top structure at least ``IDENTIFIED_PROBABILITY``
    and every constant's std at most ``STD_FRACTION`` of its tolerance."""
    if structure is None or std is None or probability < IDENTIFIED_PROBABILITY:
        return False
    std = np.asarray(std, dtype=float)
    limit = STD_FRACTION * tolerances(chain_model(structure))
    return bool(np.all(np.isfinite(std)) and np.all(std <= limit))


def worst_std_ratio(structure: str, std: ArrayLike) -> float:
    """Largest std in units of its tolerance (a rigid object, with nothing to know, gives 0)."""
    model = chain_model(structure)
    if model.n_params == 0:
        return 0.0
    return float(np.max(np.asarray(std, dtype=float) / tolerances(model)))


def pose_information(structure: str, x: ArrayLike, z: ArrayLike,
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
    """Predicted covariance (k, k) of the constants in m^2 (angles through ``ANGLE_LEVER``)
    given the information matrix and the ``PRIOR_STD`` prior; None if it cannot be inverted."""
    model = chain_model(structure)
    scale = np.where(model.angle_params, ANGLE_LEVER, 1.0)  # m per natural unit
    prior = np.diag((scale / PRIOR_STD) ** 2)
    try:
        cov = np.linalg.inv(information + prior)
    except np.linalg.LinAlgError:
        return None
    return cov * np.outer(scale, scale)


def worst_std(structure: str, information: FloatArray) -> float:
    """Largest predicted std (m, angles through ``ANGLE_LEVER``) of the constants given the
    information matrix and the ``PRIOR_STD`` prior."""
    if chain_model(structure).n_params == 0:
        return 0.0
    cov = predicted_covariance(structure, information)
    if cov is None:
        return PRIOR_STD
    return float(np.sqrt(np.clip(np.max(np.diag(cov)), 0.0, PRIOR_STD**2)))
