"""Method I (the paper's eqs. 6-10): eliminate the joint variables, then Gauss-Newton on y = y(x).

Elimination is possible for one-joint and rigid planar chains:

* rigid: nothing to eliminate, y = z (three equations per sample);
* R (the paper's Example 1): theta1 = z3 - theta0 - theta2, leaving the two position equations
  y = (a0 cos theta0 + a1 cos(z3 - theta2), a0 sin theta0 + a1 sin(z3 - theta2));
* P: the slide drops out of the position's component along the slide normal, leaving
  a0 = (z1, z2) . (cos theta0, sin theta0) and z3 = theta0 + 90 deg + theta2.

The paper's *online* variant refines the estimate with one Newton step per new sample on the
last samples only (two for R: a 4 x 4 system, inverted exactly), as in its Table I.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .block_solver import BlockSolution, solve_block_least_squares
from .chain import ChainModel, chain_model, display_name
from .initial import blind_guess
from .method2 import DEFAULT_ANGLE_SCALE, finish_result, fit_joints, residual_weights
from .noise import NoiseModel
from .result import IdentificationResult
from .se2 import FloatArray, wrap_angle
from .validation import IdentificationError, check_enough, check_initial, check_samples

ELIMINABLE = ("", "R", "P")


def eliminated_residuals(
    model: ChainModel, x: FloatArray, z: FloatArray, angle_scale: float
) -> tuple[FloatArray, FloatArray]:
    """Residuals y - y(x) (l, m) and their model Jacobian dy/dx (l, m, k) after elimination."""
    s = model.structure
    zx, zy, zphi = z[:, 0], z[:, 1], z[:, 2]
    l = z.shape[0]
    if s == "":
        a0, t0, t1 = x
        c, sn = np.cos(t0), np.sin(t0)
        r = np.stack([zx - a0 * c, zy - a0 * sn, angle_scale * wrap_angle(zphi - t0 - t1)], 1)
        jac = np.zeros((l, 3, 3))
        jac[:, 0, :2] = [c, -a0 * sn]
        jac[:, 1, :2] = [sn, a0 * c]
        jac[:, 2, 1:] = angle_scale
        return r, jac
    if s == "R":
        a0, a1, t0, t2 = x
        link = zphi - t2
        c0, s0, c1, s1 = np.cos(t0), np.sin(t0), np.cos(link), np.sin(link)
        r = np.stack([zx - a0 * c0 - a1 * c1, zy - a0 * s0 - a1 * s1], axis=1)
        jac = np.empty((l, 2, 4))
        jac[:, 0] = np.stack([np.full(l, c0), c1, np.full(l, -a0 * s0), a1 * s1], axis=1)
        jac[:, 1] = np.stack([np.full(l, s0), s1, np.full(l, a0 * c0), -a1 * c1], axis=1)
        return r, jac
    if s == "P":
        a0, t0, t2 = x
        c0, s0 = np.cos(t0), np.sin(t0)
        normal_offset = zx * c0 + zy * s0
        r = np.stack([normal_offset - a0,
                      angle_scale * wrap_angle(zphi - t0 - np.pi / 2 - t2)], axis=1)
        jac = np.zeros((l, 2, 3))
        jac[:, 0, 0] = 1.0
        jac[:, 0, 1] = -(-zx * s0 + zy * c0)
        jac[:, 1, 1:] = angle_scale
        return r, jac
    raise IdentificationError(
        f"Method I needs the joint variables eliminated, which is done for "
        f"{', '.join(display_name(e) for e in ELIMINABLE)}; use Method II for "
        f"{display_name(s)}"
    )


def _equations_per_sample(model: ChainModel) -> int:
    return 3 - model.p


def fit_method1(
    z: ArrayLike,
    structure: str,
    *,
    x0: ArrayLike | dict | None = None,
    angle_scale: float = DEFAULT_ANGLE_SCALE,
    noise: NoiseModel | tuple[float, float] | float | None = None,
    max_iter: int = 200,
    warn: bool = True,
) -> IdentificationResult:
    """Batch Method I: Levenberg-Marquardt on the eliminated equations of all samples.

    The reported covariance is Method II's at the Method I estimate (the eliminated equations
    mix the orientation noise into the position residuals, so their own covariance is not the
    maximum-likelihood one).
    """
    model = chain_model(structure)
    z = check_samples(z)
    if model.structure not in ELIMINABLE:
        eliminated_residuals(model, np.zeros(model.n_params), z[:1], angle_scale)
    check_enough(model, z.shape[0], _equations_per_sample(model), 0)
    dof = check_enough(model, z.shape[0], 3, model.p)
    x_start = check_initial(model, x0)
    if x_start is None:
        x_start = blind_guess(model, z)

    def residual_fn(x: FloatArray, _: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        r, jac = eliminated_residuals(model, x, z, angle_scale)
        planes = np.ascontiguousarray(jac.transpose(2, 1, 0))
        return np.ascontiguousarray(r.T), planes, np.zeros((0,) + planes.shape[1:])

    sol = solve_block_least_squares(residual_fn, x_start, np.zeros((z.shape[0], 0)),
                                    max_iter=max_iter)
    # Best joint values per sample, so that residuals and costs compare across methods.
    q = fit_joints(structure, sol.x, z, weights=residual_weights(NoiseModel.parse(noise),
                                                                 angle_scale))
    full = BlockSolution(sol.x, q, sol.cost, sol.iterations, sol.converged, sol.message,
                         sol.history)
    return finish_result(model, z, full, NoiseModel.parse(noise), angle_scale, dof, "I-batch",
                         warn)


def method1_online(
    z: ArrayLike,
    structure: str = "R",
    *,
    x0: ArrayLike | dict,
    window: int | None = None,
    angle_scale: float = DEFAULT_ANGLE_SCALE,
) -> FloatArray:
    """The paper's online Method I: one Newton step per new sample on the last ``window`` ones.

    Returns the estimate after each sample n = 1 .. l-1, shape (l-1, k), *not* wrapped or
    canonicalized (the raw iterates, as the paper prints them).  The default window is the
    fewest samples whose equations determine x (two for R, giving the paper's 4 x 4 inverse).
    """
    model = chain_model(structure)
    z = check_samples(z)
    x = check_initial(model, x0)
    if x is None:
        raise IdentificationError("the online Method I needs an initial guess")
    m = _equations_per_sample(model)
    if window is None:
        window = -(-model.n_params // m)
    if window < 1 or z.shape[0] < 2:
        raise IdentificationError("the online Method I needs at least two samples")
    estimates = []
    for n in range(1, z.shape[0]):
        rows = z[max(0, n - window + 1) : n + 1]
        r, jac = eliminated_residuals(model, x, rows, angle_scale)
        gamma = jac.reshape(-1, model.n_params)
        y = r.reshape(-1)
        if gamma.shape[0] == gamma.shape[1]:
            step = np.linalg.solve(gamma, y)
        else:
            step = np.linalg.lstsq(gamma, y, rcond=None)[0]
        x = x + step
        estimates.append(x.copy())
    return np.array(estimates)
