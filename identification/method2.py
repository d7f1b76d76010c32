"""Method II (the paper's eqs. 11-14): keep every sample's joint variables as unknowns.

The closure equations z_i = z(x, q_i) of all l samples are solved jointly for the constants x
and the joint variables q_1..q_l by Gauss-Newton (the paper's iteration) or Levenberg-Marquardt
(the paper's section 5 suggestion).  The block-sparse normal equations are reduced to x by
eliminating each sample's block, so an iteration costs O(l).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .block_solver import BlockSolution, reduced_information, solve_block_least_squares
from .chain import ChainModel, chain_model
from .initial import blind_guess, initial_joints
from .noise import NoiseModel
from .result import IdentificationResult
from .se2 import FloatArray, wrap_angle
from .uncertainty import covariance_from_information
from .validation import check_enough, check_initial, check_samples

DEFAULT_ANGLE_SCALE = 1.0
"""Metres per radian weighing angle residuals against position residuals without a noise model
(1 mm of position counts like 1 mrad of orientation)."""


def residual_weights(noise: NoiseModel | None, angle_scale: float) -> FloatArray:
    return noise.weights() if noise is not None else np.array([1.0, 1.0, angle_scale])


def pose_residuals(model: ChainModel, x: FloatArray, q: FloatArray, z: FloatArray) -> FloatArray:
    """z - z(x, q) with the angle difference wrapped, shape (l, 3)."""
    return _pose_difference(z, model.predict(x, q))


def _pose_difference(z: FloatArray, predicted: FloatArray) -> FloatArray:
    """z - predicted, both (l, 3), with the angle difference wrapped."""
    r = z - predicted
    r[:, 2] = wrap_angle(r[:, 2])
    return r


def _weighted(planes: FloatArray, w: FloatArray) -> FloatArray:
    """Residuals (3, l) or their derivatives (n, 3, l) with each of the 3 pose rows weighed by
    ``w`` (the array itself when every weight is 1)."""
    return planes if np.all(w == 1.0) else planes * w[:, None]


def fit_method2(
    z: ArrayLike,
    structure: str,
    *,
    x0: ArrayLike | dict | None = None,
    q0: ArrayLike | None = None,
    noise: NoiseModel | tuple[float, float] | float | None = None,
    angle_scale: float = DEFAULT_ANGLE_SCALE,
    algorithm: str = "lm",
    max_iter: int = 200,
    warn: bool = True,
) -> IdentificationResult:
    """Fit the constants of ``structure`` to relative poses ``z`` (l, 3) by Method II.

    ``algorithm`` is ``"lm"`` (Levenberg-Marquardt, default) or ``"gn"`` (plain Gauss-Newton, the
    paper's iteration).  Without ``x0`` the blind algebraic guess of :mod:`.initial` is used.
    Without ``noise`` its scale is estimated from the residuals.
    """
    model = chain_model(structure)
    z = check_samples(z)
    dof = check_enough(model, z.shape[0], 3, model.p)
    noise = NoiseModel.parse(noise)
    if algorithm not in ("lm", "gn"):
        raise ValueError(f"algorithm must be 'lm' or 'gn', got {algorithm!r}")
    x_start = check_initial(model, x0)
    if x_start is None:
        x_start = blind_guess(model, z)
    q_start = (initial_joints(model, x_start, z) if q0 is None
               else np.asarray(q0, dtype=float).reshape(z.shape[0], model.p))
    w = residual_weights(noise, angle_scale)

    z_planes = np.ascontiguousarray(z.T)

    def residual_fn(x: FloatArray,
                    q_planes: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        predicted, a, b = model.evaluate_planes(x, q_planes)
        r = z_planes - predicted
        r[2] = wrap_angle(r[2])
        return _weighted(r, w), _weighted(a, w), _weighted(b, w)

    sol = solve_block_least_squares(residual_fn, x_start, q_start, damped=algorithm == "lm",
                                    max_iter=max_iter)
    return finish_result(model, z, sol, noise, angle_scale, dof, f"II-{algorithm}", warn)


def fit_joints(
    structure: str, x: ArrayLike, z: ArrayLike, weights: ArrayLike = (1.0, 1.0, 1.0),
    max_iter: int = 50,
) -> FloatArray:
    """The joint values that fit each pose best for fixed constants x, shape (l, p).

    This is the model's prediction error on held-out data: the smallest pose error any joint
    values give, whatever the parametrization.
    """
    model = chain_model(structure)
    z = check_samples(z)
    x = np.asarray(x, dtype=float)
    w = np.asarray(weights, dtype=float)
    z_planes = np.ascontiguousarray(z.T)
    empty = np.zeros((0, 3, z.shape[0]))

    def residual_fn(_: FloatArray,
                    q_planes: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        predicted, _, b = model.evaluate_planes(x, q_planes)
        r = z_planes - predicted
        r[2] = wrap_angle(r[2])
        return r * w[:, None], empty, b * w[None, :, None]

    q0 = initial_joints(model, x, z)
    if model.p == 0:
        return q0
    return solve_block_least_squares(residual_fn, np.zeros(0), q0, max_iter=max_iter).q


def finish_result(model: ChainModel, z: FloatArray, sol: BlockSolution, noise: NoiseModel | None,
                  angle_scale: float, dof: int, method: str,
                  warn: bool) -> IdentificationResult:
    """Canonical estimate, residual statistics and covariance for a converged solve."""
    x, q = model.canonical(sol.x, sol.q)
    w = residual_weights(noise, angle_scale)
    predicted, a, b = model.evaluate_planes(x, np.ascontiguousarray(q.T))
    raw = _pose_difference(z, predicted.T)
    info = reduced_information(_weighted(a, w), _weighted(b, w))
    whitened = raw * w
    ssr = float(np.sum(whitened**2))
    sigma2 = 1.0 if noise is not None else ssr / dof
    unc = covariance_from_information(info, model.param_names, sigma2, warn=warn)
    scale_m = np.array([1.0, 1.0, angle_scale])
    return IdentificationResult(
        structure=model.structure,
        param_names=model.param_names,
        x=x,
        std=unc.std,
        covariance=unc.covariance,
        joints=q,
        iterations=sol.iterations,
        converged=sol.converged,
        cost=0.5 * ssr,  # of the pose residuals, whatever the method minimized
        residual_rms=float(np.sqrt(np.mean((raw * scale_m) ** 2))),
        residual_rms_position=float(np.sqrt(np.mean(raw[:, :2] ** 2))),
        residual_rms_angle=float(np.sqrt(np.mean(raw[:, 2] ** 2))),
        sigma=float(np.sqrt(sigma2)),
        dof=int(dof),
        n_samples=int(z.shape[0]),
        condition_number=unc.condition_number,
        unexcited=unc.unexcited,
        method=method,
        message=sol.message,
        history=sol.history,
    )
