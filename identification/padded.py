"""Every candidate structure in one padded form, and Levenberg-Marquardt on many at once.

The padded chain has the seven symbols theta0, a0, theta1, a1, theta2, a2, theta3 (DESIGN, "The
math"); a structure with fewer joints fixes its trailing symbols to zero, and each of its joint
variables sits in one of the symbol slots.  Chains of different structures, and different
starting points of one structure, are then evaluated in the same vectorized pass.

:func:`fit_padded` is Method II (every sample's joint variables eliminated, as in
:mod:`.block_solver`) for a batch of such chains at once, each with its own Levenberg-Marquardt
damping: the online identifier's restarts fit every suspect candidate from every start in one
solve, where one solve per start cost tens of milliseconds in Python overhead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .se2 import FloatArray

SYMBOLS: tuple[str, ...] = ("theta0", "a0", "theta1", "a1", "theta2", "a2", "theta3")
"""The padded chain's symbols, in chain order."""

PAD = len(SYMBOLS)
"""Symbols of the padded chain."""

INITIAL_DAMPING = 1e-3
"""Levenberg-Marquardt's first damping, relative to the normal matrix's diagonal (as in
:func:`~kinexplore.identification.block_solver.solve_block_least_squares`)."""

MAX_DAMPING = 1e16
"""Relative damping at which a chain's steps are too small to lower its cost: it has stopped."""

FTOL = 1e-8
"""A chain has converged once an accepted step lowers its cost by less than this fraction."""

_TINY = 1e-12  # relative ridge keeping the normal blocks regular (dimensionless)


def padded_evaluate(values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """z (n, 3) and dz/d(symbol) (n, 3, 7) of padded chains with symbol values (n, 7)."""
    theta = np.cumsum(values[:, 0::2], axis=1)  # (n, 4): orientation after each angle
    a = values[:, 1::2]  # (n, 3)
    cos, sin = np.cos(theta[:, :3]), np.sin(theta[:, :3])
    along_x, along_y = a * cos, a * sin
    # position change from the origin of link i to the end: sum over links >= i
    tail_x = np.cumsum(along_x[:, ::-1], axis=1)[:, ::-1]
    tail_y = np.cumsum(along_y[:, ::-1], axis=1)[:, ::-1]
    n = values.shape[0]
    z = np.empty((n, 3))
    z[:, 0] = tail_x[:, 0]
    z[:, 1] = tail_y[:, 0]
    z[:, 2] = theta[:, 3]
    d = np.zeros((n, 3, PAD))
    d[:, 0, 0:6:2] = -tail_y
    d[:, 1, 0:6:2] = tail_x
    d[:, 2, 0::2] = 1.0
    d[:, 0, 1::2] = cos
    d[:, 1, 1::2] = sin
    return z, d


@dataclass(frozen=True)
class PaddedChains:
    """Which padded slots are constants and which hold joint variables, per chain (b chains).

    ``const`` (b, 7) marks the constants; ``var_slot`` (b, 2) is the slot of each joint
    variable and ``has_var`` (b, 2) whether the chain has it.
    """

    const: np.ndarray
    var_slot: np.ndarray
    has_var: np.ndarray

    @cached_property
    def chain_rows(self) -> np.ndarray:
        """(b, 2): each joint variable's chain, to gather its column of the derivatives."""
        return np.repeat(np.arange(len(self.has_var))[:, None], 2, axis=1)

    @cached_property
    def revolute(self) -> np.ndarray:
        """(b, 2): joint variables that are angles (the even slots)."""
        return self.has_var & (self.var_slot % 2 == 0)

    @cached_property
    def absent(self) -> np.ndarray:
        """(b, 2, 2): 1 on the diagonal where a chain lacks that joint variable, which keeps the
        per-sample block B^T B regular."""
        out = np.zeros((len(self.has_var), 2, 2))
        out[:, 0, 0] = ~self.has_var[:, 0]
        out[:, 1, 1] = ~self.has_var[:, 1]
        return out

    def take(self, rows: np.ndarray) -> PaddedChains:
        """The chains at ``rows`` (an index array; repeats allowed)."""
        return PaddedChains(self.const[rows], self.var_slot[rows], self.has_var[rows])


@dataclass
class PaddedFit:
    """Result of :func:`fit_padded`: symbol values (b, 7), joint variables (b, l, 2) and each
    chain's cost, half its whitened sum of squares (b,)."""

    values: FloatArray
    q: FloatArray
    cost: FloatArray


def _residuals(chains: PaddedChains, z: FloatArray, whiten: FloatArray, values: FloatArray,
               q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Whitened residuals (b, l, 3), dz/dx (b, l, 3, 7) and dz/dq (b, l, 3, 2)."""
    b, l = q.shape[:2]
    per_sample = np.repeat(values[:, None, :], l, axis=1)  # (b, l, 7)
    rows = np.repeat(np.arange(b)[:, None], 2, axis=1)[chains.has_var]
    slots = chains.var_slot[chains.has_var]
    per_sample[rows, :, slots] = q.transpose(0, 2, 1)[chains.has_var]
    z_hat, d = padded_evaluate(per_sample.reshape(b * l, PAD))
    r = z[None, :, :] - z_hat.reshape(b, l, 3)
    r[..., 2] = (r[..., 2] + math.pi) % (2 * math.pi) - math.pi
    d = d.reshape(b, l, 3, PAD) * whiten[None, None, :, None]
    jq = d.transpose(0, 3, 1, 2)[chains.chain_rows, chains.var_slot]  # (b, 2, l, 3)
    jq = jq.transpose(0, 2, 3, 1) * chains.has_var[:, None, None, :]
    return r * whiten, d * chains.const[:, None, None, :], jq
def _inverse2(v: FloatArray) -> FloatArray:
    """Inverse of regular 2 x 2 matrices (..., 2, 2)."""
    det = v[..., 0, 0] * v[..., 1, 1] - v[..., 0, 1] * v[..., 1, 0]
    inv = np.empty_like(v)
    inv[..., 0, 0] = v[..., 1, 1]
    inv[..., 1, 1] = v[..., 0, 0]
    inv[..., 0, 1] = -v[..., 0, 1]
    inv[..., 1, 0] = -v[..., 1, 0]
    return inv / det[..., None, None]


def fit_padded(chains: PaddedChains, z: FloatArray, whiten: FloatArray, values: FloatArray,
               q: FloatArray, max_iter: int, ftol: float = FTOL) -> PaddedFit:
    """Levenberg-Marquardt on b padded chains at once, each with its own damping.

    ``z`` (l, 3) are the poses every chain is fitted to, ``whiten`` (3,) the residual weights
    (1 / noise std), ``values`` (b, 7) the starting symbol values (fixed slots at their fixed
    values), ``q`` (b, l, 2) the starting joint variables.  Each iteration tries one step per
    chain (Marquardt's diagonal scaling, Nielsen's damping update) and keeps it where it lowers
    that chain's cost; ``max_iter`` bounds the iterations, which end early once every chain has
    converged (an accepted step lowering its cost by less than ``ftol`` of it) or stopped.
    """
    values = np.array(values, dtype=float)
    q = np.array(q, dtype=float) * chains.has_var[:, None, :]
    b = values.shape[0]
    free = ~chains.const  # slots the step must not move: kept regular by a unit diagonal
    absent = chains.absent
    r, a, jq = _residuals(chains, z, whiten, values, q)
    cost = 0.5 * np.sum(r * r, axis=(1, 2))
    damping = np.full(b, INITIAL_DAMPING)
    nu = np.full(b, 2.0)
    active = np.isfinite(cost)
    eye7, eye2 = np.eye(PAD), np.eye(2)
    free = free.astype(float)
    for _ in range(max_iter):
        if not active.any():
            break
        at = a.transpose(0, 1, 3, 2)  # (b, l, 7, 3)
        flat_a = a.reshape(b, -1, PAD)  # (b, 3 l, 7)
        u = flat_a.transpose(0, 2, 1) @ flat_a
        ga = (flat_a.transpose(0, 2, 1) @ r.reshape(b, -1, 1))[..., 0]
        w = at @ jq  # (b, l, 7, 2)
        v = jq.transpose(0, 1, 3, 2) @ jq  # (b, l, 2, 2)
        gb = (jq.transpose(0, 1, 3, 2) @ r[..., None])[..., 0]  # (b, l, 2)
        diag_u = np.einsum("bii->bi", u)
        diag_v = np.einsum("blii->bli", v)
        floor = _TINY * np.maximum(np.maximum(diag_u.max(axis=1), diag_v.max(axis=(1, 2))), 1.0)
        du = damping[:, None] * np.maximum(diag_u, floor[:, None])
        dv = damping[:, None, None] * np.maximum(diag_v, floor[:, None, None])
        v_inv = _inverse2(v + dv[..., None] * eye2 + absent[:, None])
        wv = w @ v_inv  # (b, l, 7, 2)
        wv_rows = wv.transpose(0, 2, 1, 3).reshape(b, PAD, -1)  # (b, 7, 2 l)
        w_rows = w.transpose(0, 2, 1, 3).reshape(b, PAD, -1)
        s = u + (du + free)[..., None] * eye7 - wv_rows @ w_rows.transpose(0, 2, 1)
        rhs = ga - (wv_rows @ gb.reshape(b, -1, 1))[..., 0]
        dx = np.linalg.solve(s, rhs[..., None])[..., 0] * chains.const
        resid_q = gb - (w.transpose(0, 1, 3, 2) @ dx[:, None, :, None])[..., 0]
        dq = (v_inv @ resid_q[..., None])[..., 0] * chains.has_var[:, None, :]
        new_values, new_q = values + dx, q + dq
        with np.errstate(all="ignore"):
            r_new, a_new, jq_new = _residuals(chains, z, whiten, new_values, new_q)
            cost_new = 0.5 * np.sum(r_new * r_new, axis=(1, 2))
            predicted = 0.5 * (np.einsum("bi,bi->b", dx, du * dx + ga)
                               + np.einsum("bli,bli->b", dq, dv * dq + gb))
            rho = np.where(predicted > 0, (cost - cost_new) / predicted, -1.0)
        better = active & np.isfinite(cost_new) & (cost_new < cost)
        converged = better & (cost - cost_new <= ftol * cost)
        damping = np.where(better, damping * np.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3),
                           damping * nu)
        nu = np.where(better, 2.0, 2.0 * nu)
        values = np.where(better[:, None], new_values, values)
        q = np.where(better[:, None, None], new_q, q)
        r = np.where(better[:, None, None], r_new, r)
        a = np.where(better[:, None, None, None], a_new, a)
        jq = np.where(better[:, None, None, None], jq_new, jq)
        cost = np.where(better, cost_new, cost)
        active &= ~converged & (damping <= MAX_DAMPING)
    q = np.where(chains.revolute[:, None, :], (q + math.pi) % (2 * math.pi) - math.pi, q)
    return PaddedFit(values, q, cost)
