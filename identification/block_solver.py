"""Gauss-Newton and Levenberg-Marquardt for problems with one shared block and many small ones.

The unknowns are a vector ``x`` (k constants, shared by every sample) and one small vector
``q_i`` (p joint variables) per sample.  The Jacobian is block-sparse: a dense column block for
``x`` and a p-column block per sample, so the normal equations are solved by eliminating every
``q_i`` (the Schur complement, as in bundle adjustment).  One iteration costs O(l k^2 p) time and
O(l k p) memory; nothing of size l x l or (l p) x (l p) is ever formed.

Arrays are stored samples-last ("planes"): residuals (m, l), dr/dx (k, m, l), dr/dq (p, m, l),
joint variables (p, l), so that all per-sample arithmetic runs over contiguous rows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .se2 import FloatArray

# residual_fn(x, q_planes) -> (r (m, l), A (k, m, l), B (p, m, l)): r = measurement - model,
# already whitened, A and B the model's derivatives, so that a step solves (J^T J) d = J^T r.
ResidualFn = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray, FloatArray]]

_TINY = 1e-12  # relative ridge keeping per-sample blocks invertible (dimensionless)


@dataclass
class BlockSolution:
    x: FloatArray
    q: FloatArray  # (l, p)
    cost: float
    iterations: int
    converged: bool
    message: str
    history: list[dict] = field(default_factory=list)


def batched_inverse(v: FloatArray) -> FloatArray:
    """Inverse of small symmetric positive (semi)definite matrices stored (p, p, l)."""
    p = v.shape[0]
    if p == 0:
        return v.copy()
    ridge = _TINY * (np.einsum("iil->l", v) + _TINY)
    if p == 1:
        return 1.0 / (v + ridge)
    if p == 2:
        a = v[0, 0] + ridge
        d = v[1, 1] + ridge
        b, c = v[0, 1], v[1, 0]
        det = a * d - b * c
        return np.stack([np.stack([d, -b]), np.stack([-c, a])]) / det
    inv = np.linalg.inv(np.moveaxis(v, -1, 0) + ridge[:, None, None] * np.eye(p))
    return np.moveaxis(inv, 0, -1)


def normal_blocks(
    r: FloatArray, a: FloatArray, b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Blocks of J^T J and J^T r: U (k,k), W (k,p,l), V (p,p,l), ga (k,), gb (p,l)."""
    k, m, n = a.shape
    p = b.shape[0]
    flat_a = a.reshape(k, m * n)
    u = flat_a @ flat_a.T
    ga = np.einsum("kml,ml->k", a, r, optimize=False)  # BLAS gemv is slow at this shape
    w = np.einsum("kml,jml->kjl", a, b, optimize=False) if p else np.zeros((k, 0, n))
    v = np.einsum("iml,jml->ijl", b, b, optimize=False)
    gb = np.einsum("jml,ml->jl", b, r, optimize=False)
    return u, w, v, ga, gb


def _schur(w: FloatArray, v_inv: FloatArray) -> FloatArray:
    """W V^-1 for every sample, (k, p, l)."""
    return np.einsum("kil,ijl->kjl", w, v_inv, optimize=False)


def _contract(left: FloatArray, right: FloatArray) -> FloatArray:
    """sum over samples and joint axes of left (k, p, l) and right (k', p, l) or (p, l)."""
    k, p, n = left.shape
    flat = left.reshape(k, p * n)
    if right.ndim == 3:
        return flat @ right.reshape(right.shape[0], p * n).T
    return np.einsum("kjl,jl->k", left, right, optimize=False)


def reduced_information(a: FloatArray, b: FloatArray) -> FloatArray:
    """Schur complement U - sum_i W_i V_i^-1 W_i^T: the information about x alone.

    ``a`` is dz/dx (k, m, l) and ``b`` dz/dq (p, m, l), both whitened.
    """
    u, w, v, _, _ = normal_blocks(np.zeros(a.shape[1:]), a, b)
    if b.shape[0] == 0:
        return u
    return u - _contract(_schur(w, batched_inverse(v)), w)


def solve_block_least_squares(
    residual_fn: ResidualFn,
    x0: FloatArray,
    q0: FloatArray,
    *,
    damped: bool = True,
    max_iter: int = 100,
    xtol: float = 1e-10,
    ftol: float = 1e-8,  # relative cost decrease, scipy.optimize.least_squares' default
    initial_damping: float = 1e-3,
) -> BlockSolution:
    """Minimize 0.5 * sum |r(x, q)|^2 by Levenberg-Marquardt (``damped``) or plain Gauss-Newton.

    ``q0`` is (l, p).  Gauss-Newton takes every full step (the paper's iteration, eq. 10);
    Levenberg-Marquardt uses Marquardt's diagonal scaling with Nielsen's damping update and
    only accepts steps that lower the cost.
    """
    x = np.array(x0, dtype=float)
    q = np.ascontiguousarray(np.asarray(q0, dtype=float).T)  # (p, l)
    r, a, b = residual_fn(x, q)
    cost = 0.5 * float(np.sum(r * r))
    history = [{"iteration": 0, "cost": cost, "damping": 0.0, "step": 0.0, "x": x.tolist()}]
    lam = initial_damping if damped else 0.0
    nu = 2.0
    message = "iteration limit reached"
    converged = False
    p = q.shape[0]
    eye_p = np.eye(p)[:, :, None]
    for _ in range(max_iter):
        if not np.isfinite(cost):
            message = "cost became non-finite"
            break
        if cost <= 1e-30:
            converged, message = True, "exact fit"
            break
        u, w, v, ga, gb = normal_blocks(r, a, b)
        diag_u = np.diag(u).copy()
        diag_v = np.einsum("iil->il", v).copy()
        floor = _TINY * max(float(diag_u.max(initial=0.0)), float(diag_v.max(initial=0.0)), 1.0)
        while True:
            du = lam * np.maximum(diag_u, floor)
            dv = lam * np.maximum(diag_v, floor)
            v_inv = batched_inverse(v + eye_p * dv[None, :, :] if damped else v)
            w_vinv = _schur(w, v_inv)
            s = u + np.diag(du) - _contract(w_vinv, w)
            rhs = ga - _contract(w_vinv, gb)
            dx = np.linalg.lstsq(s, rhs, rcond=None)[0] if s.size else rhs
            resid_q = gb - np.einsum("k,kjl->jl", dx, w, optimize=False)
            dq = np.einsum("ijl,jl->il", v_inv, resid_q, optimize=False)
            x_new, q_new = x + dx, q + dq
            r_new, a_new, b_new = residual_fn(x_new, q_new)
            cost_new = 0.5 * float(np.sum(r_new * r_new))
            step = float(np.max(np.abs(dx), initial=0.0))
            if not damped:
                break
            predicted = 0.5 * (dx @ (du * dx + ga) + np.sum(dq * (dv * dq + gb)))
            rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
            if np.isfinite(cost_new) and cost_new < cost:
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                break
            lam *= nu
            nu *= 2.0
            if lam > 1e16:
                break
        if damped and not (np.isfinite(cost_new) and cost_new < cost):
            # No step lowers the cost: a (local) minimum to working precision.
            converged, message = True, "no further decrease possible"
            break
        x_scale = 1.0 + float(np.max(np.abs(x), initial=0.0))
        decrease = cost - cost_new
        x, q, r, a, b, cost = x_new, q_new, r_new, a_new, b_new, cost_new
        history.append({"iteration": len(history), "cost": cost, "damping": lam, "step": step,
                        "x": x.tolist()})
        if step <= xtol * x_scale and np.max(np.abs(dq), initial=0.0) <= xtol * (
            1.0 + float(np.max(np.abs(q), initial=0.0))
        ):
            converged, message = True, "step below tolerance"
            break
        if damped and 0 <= decrease <= ftol * cost:
            converged, message = True, "relative cost decrease below tolerance"
            break
    return BlockSolution(x, q.T.copy(), cost, len(history) - 1, converged, message, history)
