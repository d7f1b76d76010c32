"""The filter bank's hot paths as compiled loops: one sample folded into every candidate's
filter, the bank's solve, the constants' variances, and one candidate's relinearization over
every sample.

They compute what :mod:`.bank`'s docstring states, in the padded form of
:mod:`~kinexplore.identification.padded`, with explicit loops over the handful of symbols a
chain has, so that a sample costs microseconds instead of the tens of small array operations
numpy would spend on it.  Only the summation order differs from the array form, so results
agree with it to the last bits (``tests/test_kernels.py`` compares the two).

The loops are C (``_kernels.c``), a small extension module built with the package: nothing is
compiled at run time, and ``kinexplore identify`` never loads it.  Arrays passed in must be
C-contiguous float64, bool or int64 as each function states (checked: a ValueError or
TypeError otherwise); outputs are written in place.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..padded import PaddedChains
from ..se2 import FloatArray
from . import _kernels

INITIAL_DAMPING = 1e-3
"""Levenberg-Marquardt's first damping in :func:`fit_chains`, relative to the normal matrix's
diagonal (as in :func:`~kinexplore.identification.block_solver.solve_block_least_squares`)."""

MAX_DAMPING = 1e16
"""Relative damping at which a chain's steps are too small to lower its cost: it has stopped."""

FTOL = 1e-8
"""A chain has converged once an accepted step lowers its cost by less than this fraction."""

FLOOR = 1e-12
"""Relative floor (dimensionless) of the damped diagonals, which keeps the normal blocks
regular where a constant or joint variable has no information yet."""


def fold_sample(lin: FloatArray, const: np.ndarray, var_slot: np.ndarray, p: np.ndarray,
                revolute: np.ndarray, q_last: FloatArray, q_prev: FloatArray, z: FloatArray,
                w: FloatArray, ridge: float, info: FloatArray, grad: FloatArray,
                chi0: FloatArray, q_out: FloatArray) -> None:
    """Fold sample z (3,) with whitening w (3, 3) into every candidate's filter (the loop form
    of :meth:`~.bank.FilterBank.update`): per candidate c (``lin`` (n, 7) its linearization
    point, ``const`` (n, 7) bool its constants, ``var_slot`` (n, 2) int64 and ``p`` (n,) int64
    its joint variables' slots and count, ``revolute`` (n, 2) bool the angles among them), its
    joint variables predicted from ``q_last`` and ``q_prev`` (n, 2) are corrected twice by
    Gauss-Newton on this sample, the sample's projected information is added to ``info``
    (n, 7, 7), ``grad`` (n, 7) and ``chi0`` (n,) at the once-corrected joints, and the
    twice-corrected joints are written to ``q_out`` (n, 2)."""
    _kernels.fold_sample(lin, const, var_slot, p, revolute, q_last, q_prev, z, w, ridge, info,
                         grad, chi0, q_out)


def solve_bank(info: FloatArray, prior: FloatArray, grad: FloatArray, chi0: FloatArray,
               const: np.ndarray, step: FloatArray, chi2: FloatArray) -> None:
    """Every candidate's step from its linearization point, (info + diag(prior))^-1 grad on
    its constants, into ``step`` (n, 7), and its linearized chi-square, clipped at 0, into
    ``chi2`` (n,) (the loop form of :meth:`~.bank.FilterBank.solve`); NaN where the matrix is
    singular."""
    _kernels.solve_bank(info, prior, grad, chi0, const, step, chi2)


def constant_variances(info: FloatArray, prior: FloatArray, out: FloatArray) -> bool:
    """The diagonal of (info + diag(prior))^-1 (7, 7), clipped at 0, into ``out`` (7,); False
    (and ``out`` untouched) where the matrix is singular."""
    return bool(_kernels.constant_variances(info, prior, out))


def relinearize_samples(values: FloatArray, const: np.ndarray, slots: np.ndarray, p: int,
                        z: FloatArray, w: FloatArray, q: FloatArray, newton: int,
                        ridge: float, info: FloatArray, grad: FloatArray) -> float:
    """One candidate at padded ``values`` (7,) with constants ``const`` (7,) bool over every
    sample z (l, 3) with whitening w (l, 3, 3): each sample's joint variables q (l, 2), in the
    slots ``slots[:p]`` (int64), take ``newton`` Gauss-Newton steps in place, then the sample's
    information with its joint variables eliminated is summed into ``info`` (7, 7) and
    ``grad`` (7,), zeroed first; the chi-square is returned (the loop form of
    :meth:`~.bank.FilterBank.relinearize`)."""
    return float(_kernels.relinearize_samples(values, const, slots, p, z, w, q, newton, ridge,
                                              info, grad))


def whitening(covariance: FloatArray) -> FloatArray:
    """The whitening matrix L^-1 (3, 3) of a pose's noise covariance (3, 3) = L L^T, L lower
    triangular (the Cholesky factor); LinAlgError where the covariance is not positive
    definite."""
    out = np.empty((3, 3))
    if not _kernels.whitening(np.ascontiguousarray(covariance, dtype=float), out):
        raise np.linalg.LinAlgError("a pose's noise covariance must be positive definite")
    return out


@dataclass
class ChainFit:
    """Result of :func:`fit_chains`: symbol values (b, 7), joint variables (b, l, 2) and each
    chain's cost, half its whitened sum of squares (b,)."""

    values: FloatArray
    q: FloatArray
    cost: FloatArray


def fit_chains(chains: PaddedChains, z: FloatArray, whiten: FloatArray, values: FloatArray,
               q: FloatArray, max_iter: int, ftol: float = FTOL) -> ChainFit:
    """Levenberg-Marquardt on b padded chains, each with its own damping: Method II (every
    sample's joint variables eliminated, as in :mod:`~kinexplore.identification.block_solver`)
    for each chain.

    ``z`` (l, 3) are the poses every chain is fitted to, ``whiten`` (3,) the residual weights
    (1 / noise std), ``values`` (b, 7) the starting symbol values (fixed slots at their fixed
    values), ``q`` (b, l, 2) the starting joint variables.  Each iteration tries one step per
    chain (Marquardt's diagonal scaling, Nielsen's damping update) and keeps it where it lowers
    that chain's cost; ``max_iter`` bounds the iterations, which end early once a chain has
    converged (an accepted step lowering its cost by less than ``ftol`` of it) or stopped
    (damping beyond :data:`MAX_DAMPING`).  The restarts fit every suspect candidate from every
    start in one call.
    """
    values = np.array(values, dtype=float)
    q = np.array(q, dtype=float) * chains.has_var[:, None, :]
    if values.ndim != 2 or q.shape[:1] != values.shape[:1] or q.shape[1:] != (len(z), 2):
        raise ValueError(f"values (b, 7) and q (b, l, 2) do not match: {values.shape}, "
                         f"{q.shape} for {len(z)} samples")
    cost = np.empty(len(values))
    _kernels.fit_chains(np.ascontiguousarray(chains.const), np.ascontiguousarray(
        chains.var_slot, dtype=np.int64), chains.has_var.sum(axis=1).astype(np.int64),
        np.ascontiguousarray(chains.revolute), np.ascontiguousarray(z, dtype=float),
        np.ascontiguousarray(whiten, dtype=float), values, q, cost, int(max_iter), float(ftol),
        INITIAL_DAMPING, MAX_DAMPING, FLOOR)
    return ChainFit(values, q, cost)
