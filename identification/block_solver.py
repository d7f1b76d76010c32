"""Gauss-Newton and Levenberg-Marquardt for problems with one shared block and many small ones.

The unknowns are a vector ``x`` (k constants, shared by every sample) and one small vector
``q_i`` (p joint variables) per sample.  The Jacobian is block-sparse: a dense column block for
``x`` and a p-column block per sample, so the normal equations are solved by eliminating every
``q_i`` (the Schur complement, as in bundle adjustment).  One iteration costs O(l k^2 p) time and
O(l k p) memory; nothing of size l x l or (l p) x (l p) is ever formed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .se2 import FloatArray

# residual_fn(x, q) -> (r (l, m), A = dr_model/dx (l, m, k), B = dr_model/dq (l, m, p)), where
# r = measurement - model, already whitened, so that a step solves (J^T J) d = J^T r.
ResidualFn = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray, FloatArray]]

_TINY = 1e-12  # relative ridge keeping per-sample blocks invertible (dimensionless)


@dataclass
class BlockSolution:
    x: FloatArray
    q: FloatArray
    cost: float
    iterations: int
    converged: bool
    message: str
    history: list[dict] = field(default_factory=list)


def batched_inverse(v: FloatArray) -> FloatArray:
    """Inverse of a stack of small symmetric positive (semi)definite matrices, shape (l, p, p)."""
    p = v.shape[-1]
    if p == 0:
        return v.copy()
    ridge = _TINY * (np.trace(v, axis1=1, axis2=2) + _TINY)
    if p == 1:
        return 1.0 / (v + ridge[:, None, None])
    if p == 2:
        a = v[:, 0, 0] + ridge
        d = v[:, 1, 1] + ridge
        b = v[:, 0, 1]
        c = v[:, 1, 0]
        det = a * d - b * c
        inv = np.empty_like(v)
        inv[:, 0, 0] = d / det
        inv[:, 1, 1] = a / det
        inv[:, 0, 1] = -b / det
        inv[:, 1, 0] = -c / det
        return inv
    return np.linalg.inv(v + ridge[:, None, None] * np.eye(p))


def normal_blocks(r: FloatArray, a: FloatArray, b: FloatArray):
    """The blocks of J^T J and J^T r: U (k,k), W (l,k,p), V (l,p,p), ga (k,), gb (l,p)."""
    k = a.shape[-1]
    flat_a = a.reshape(a.shape[0] * a.shape[1], k)
    u = flat_a.T @ flat_a
    # Sums over the m (<= 3) equations of a sample, broadcast over samples: much faster than
    # einsum or batched matmul for blocks this small.
    w = sum(a[:, m, :, None] * b[:, m, None, :] for m in range(a.shape[1]))
    v = sum(b[:, m, :, None] * b[:, m, None, :] for m in range(b.shape[1]))
    ga = flat_a.T @ r.reshape(-1)
    gb = sum(b[:, m, :] * r[:, m, None] for m in range(b.shape[1]))
    return u, w, v, ga, gb


def reduced_information(a: FloatArray, b: FloatArray) -> FloatArray:
    """Schur complement U - sum_i W_i V_i^-1 W_i^T: the information about x alone."""
    zeros = np.zeros(a.shape[:2])
    u, w, v, _, _ = normal_blocks(zeros, a, b)
    if b.shape[-1] == 0:
        return u
    w_vinv = _small_matmul(w, batched_inverse(v))
    return u - np.tensordot(w_vinv, w, axes=([0, 2], [0, 2]))


def _small_matmul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Batched (l, n, p) @ (l, p, r) for tiny p, by broadcasting."""
    return sum(a[:, :, j, None] * b[:, None, j, :] for j in range(a.shape[2])) if a.shape[2] \
        else np.zeros(a.shape[:2] + b.shape[2:])


def _small_matvec(a: FloatArray, v: FloatArray) -> FloatArray:
    """Batched (l, p, p) @ (l, p) for tiny p."""
    return sum(a[:, :, j] * v[:, j, None] for j in range(a.shape[2])) if a.shape[2] \
        else np.zeros(v.shape)


def _damping_diag(diag: FloatArray, floor: float) -> FloatArray:
    return np.maximum(diag, floor)


def solve_block_least_squares(
    residual_fn: ResidualFn,
    x0: FloatArray,
    q0: FloatArray,
    *,
    damped: bool = True,
    max_iter: int = 100,
    xtol: float = 1e-10,
    ftol: float = 1e-10,
    initial_damping: float = 1e-3,
) -> BlockSolution:
    """Minimize 0.5 * sum |r(x, q)|^2 by Levenberg-Marquardt (``damped``) or plain Gauss-Newton.

    Gauss-Newton takes every full step (the paper's iteration, eq. 10); Levenberg-Marquardt uses
    Marquardt's diagonal scaling with Nielsen's damping update and only accepts steps that lower
    the cost.
    """
    x = np.array(x0, dtype=float)
    q = np.array(q0, dtype=float)
    r, a, b = residual_fn(x, q)
    cost = 0.5 * float(np.sum(r * r))
    history = [{"iteration": 0, "cost": cost, "damping": 0.0, "step": 0.0, "x": x.tolist()}]
    lam = 0.0
    nu = 2.0
    message = "iteration limit reached"
    converged = False
    iterations = 0
    p = q.shape[1]
    for iteration in range(1, max_iter + 1):
        iterations = iteration
        if not np.isfinite(cost):
            message = "cost became non-finite"
            break
        if cost <= 1e-30:
            converged, message = True, "exact fit"
            break
        u, w, v, ga, gb = normal_blocks(r, a, b)
        diag_u = np.diag(u).copy()
        diag_v = np.diagonal(v, axis1=1, axis2=2).copy()
        floor = _TINY * max(float(diag_u.max(initial=0.0)), float(diag_v.max(initial=0.0)), 1.0)
        if damped and iteration == 1:
            lam = initial_damping
        while True:
            du = lam * _damping_diag(diag_u, floor) if damped else np.zeros_like(diag_u)
            dv = lam * _damping_diag(diag_v, floor) if damped else np.zeros_like(diag_v)
            u_d = u + np.diag(du)
            v_d = v + dv[:, :, None] * np.eye(p) if p else v
            v_inv = batched_inverse(v_d)
            w_vinv = _small_matmul(w, v_inv)
            s = u_d - np.tensordot(w_vinv, w, axes=([0, 2], [0, 2]))
            rhs = ga - np.tensordot(w_vinv, gb, axes=([0, 2], [0, 1]))
            dx = np.linalg.lstsq(s, rhs, rcond=None)[0] if s.size else rhs
            dq = _small_matvec(v_inv, gb - np.einsum("lkp,k->lp", w, dx))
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
        history.append({"iteration": iteration, "cost": cost, "damping": lam, "step": step,
                        "x": x.tolist()})
        if step <= xtol * x_scale and np.max(np.abs(dq), initial=0.0) <= xtol * (
            1.0 + float(np.max(np.abs(q), initial=0.0))
        ):
            converged, message = True, "step below tolerance"
            break
        if damped and 0 <= decrease <= ftol * cost:
            converged, message = True, "relative cost decrease below tolerance"
            break
    iterations = len(history) - 1  # accepted steps
    return BlockSolution(x, q, cost, iterations, converged, message, history)
