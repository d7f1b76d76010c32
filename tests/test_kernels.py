"""The online identifier's compiled kernels compute what the array form states: a sample's
information with its joint variables eliminated (against numpy's padded chain), the bank's solve
and the constants' variances, each against numpy on random inputs."""

from __future__ import annotations

import numpy as np
import pytest

from kinexplore.identification.online import kernels
from kinexplore.identification.online.bank import RIDGE
from kinexplore.identification.online.layout import Layout
from kinexplore.identification.padded import PAD, padded_evaluate

CANDIDATES = ("", "R", "P", "RR", "RP", "PR")


@pytest.fixture
def layout():
    return Layout(CANDIDATES)


def random_values(rng, n=1):
    return rng.normal(0.0, 1.0, (n, PAD)) * np.array([1.0, 0.3] * 3 + [1.0])


def whitening(rng):
    m = rng.normal(size=(3, 3))
    return np.linalg.inv(np.linalg.cholesky(m @ m.T + 0.5 * np.eye(3)))


def eliminated(values, const, slots, p, z, w, q):
    """Method II's sums over samples at joints q (l, 2), in numpy: A^T P A, A^T P r, r^T P r."""
    info, grad, chi0 = np.zeros((PAD, PAD)), np.zeros(PAD), 0.0
    for zi, wi, qi in zip(z, w, q, strict=True):
        v = values.copy()
        v[slots[:p]] = qi[:p]
        z_hat, d = padded_evaluate(v[None])
        r = zi - z_hat[0]
        r[2] = (r[2] + np.pi) % (2 * np.pi) - np.pi
        r, d = wi @ r, wi @ d[0]
        b = d[:, slots[:p]]
        btb = b.T @ b
        proj = np.eye(3) - b @ np.linalg.inv(btb + RIDGE * (np.trace(btb) + RIDGE)
                                             * np.eye(p)) @ b.T if p else np.eye(3)
        a = d * const
        info += a.T @ proj @ a
        grad += a.T @ proj @ r
        chi0 += float(r @ proj @ r)
    return info, grad, chi0


@pytest.mark.parametrize("c", range(len(CANDIDATES)))
def test_a_relinearization_eliminates_the_joint_variables(layout, rng, c):
    values = np.where(layout.const[c], random_values(rng)[0], layout.fixed[c])
    p = int(layout.p[c])
    z = rng.normal(0.0, 0.3, (15, 3))
    w = np.stack([whitening(rng) for _ in z])
    q = rng.normal(0.0, 0.5, (15, 2))
    info, grad = np.empty((PAD, PAD)), np.empty(PAD)
    chi0 = kernels.relinearize_samples(values, layout.const[c], layout.var_slot[c], p, z, w,
                                       q.copy(), 0, RIDGE, info, grad)
    ref = eliminated(values, layout.const[c], layout.var_slot[c], p, z, w, q)
    np.testing.assert_allclose(info, ref[0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(grad, ref[1], rtol=1e-9, atol=1e-9)
    assert chi0 == pytest.approx(ref[2], rel=1e-9)


def test_a_folded_sample_adds_its_eliminated_information(layout, rng):
    n = len(CANDIDATES)
    lin = np.where(layout.const, random_values(rng, n), layout.fixed)
    last, prev = rng.normal(0.0, 0.5, (n, 2)), rng.normal(0.0, 0.5, (n, 2))
    z, w = rng.normal(0.0, 0.3, 3), whitening(rng)
    info, grad, chi0 = np.zeros((n, PAD, PAD)), np.zeros((n, PAD)), np.zeros(n)
    q = np.empty((n, 2))
    kernels.fold_sample(lin, layout.const, layout.var_slot, layout.p, layout.revolute, last,
                        prev, z, w, RIDGE, info, grad, chi0, q)
    for c in range(n):
        p = int(layout.p[c])
        # the sample is folded in at the once-corrected joints: one Newton step from the
        # prediction, here by the relinearization's own step
        once = np.zeros((1, 2))
        once[0, :p] = (2.0 * last[c] - prev[c])[:p]
        one, g = np.empty((PAD, PAD)), np.empty(PAD)
        kernels.relinearize_samples(lin[c], layout.const[c], layout.var_slot[c], p, z[None],
                                    w[None], once, 1, RIDGE, one, g)
        for j in range(p):
            if layout.revolute[c, j]:
                once[0, j] = (once[0, j] + np.pi) % (2 * np.pi) - np.pi
        ref = eliminated(lin[c], layout.const[c], layout.var_slot[c], p, z[None], w[None],
                         once)
        np.testing.assert_allclose(info[c], ref[0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(grad[c], ref[1], rtol=1e-9, atol=1e-9)
        assert chi0[c] == pytest.approx(ref[2], rel=1e-9, abs=1e-12)


def test_the_solve_and_the_variances_are_numpys(layout, rng):
    n = len(CANDIDATES)
    m = rng.normal(size=(n, PAD, PAD))
    info = m @ m.transpose(0, 2, 1) * layout.const[:, :, None] * layout.const[:, None, :]
    grad = rng.normal(size=(n, PAD)) * layout.const
    chi0 = rng.uniform(50.0, 100.0, n)
    step, chi2 = np.empty((n, PAD)), np.empty(n)
    kernels.solve_bank(info, layout.prior, grad, chi0, layout.const, step, chi2)
    h = info + layout.prior[:, :, None] * np.eye(PAD)
    ref = np.linalg.solve(h, grad[..., None])[..., 0] * layout.const
    np.testing.assert_allclose(step, ref, rtol=1e-9, atol=1e-12)
    ref_chi2 = chi0 - 2 * np.sum(grad * ref, 1) + np.einsum("ci,cij,cj->c", ref, info, ref)
    np.testing.assert_allclose(chi2, np.maximum(ref_chi2, 0.0), rtol=1e-9)
    for c in range(n):
        out = np.empty(PAD)
        assert kernels.constant_variances(info[c], layout.prior[c], out)
        np.testing.assert_allclose(out, np.diag(np.linalg.inv(h[c])), rtol=1e-9)


def test_a_singular_matrix_is_reported():
    out = np.full(PAD, -1.0)
    assert not kernels.constant_variances(np.zeros((PAD, PAD)), np.zeros(PAD), out)
    assert np.all(out == -1.0)  # untouched


def test_arrays_of_the_wrong_kind_are_refused(layout):
    info, prior = np.zeros((PAD, PAD)), np.ones(PAD)
    with pytest.raises(ValueError, match="C-contiguous"):
        kernels.constant_variances(np.zeros((PAD, 2 * PAD))[:, ::2], prior, np.empty(PAD))
    with pytest.raises(ValueError, match="writable"):
        out = np.empty(PAD)
        out.flags.writeable = False
        kernels.constant_variances(info, prior, out)
    with pytest.raises(TypeError, match="float64"):
        kernels.constant_variances(info.astype(np.int64), prior, np.empty(PAD))
    with pytest.raises(TypeError, match="int64"):
        kernels.relinearize_samples(np.zeros(PAD), layout.const[0], layout.var_slot[0] * 1.0,
                                    0, np.zeros((1, 3)), np.zeros((1, 3, 3)), np.zeros((1, 2)),
                                    0, RIDGE, np.empty((PAD, PAD)), np.empty(PAD))
    with pytest.raises(ValueError, match="grad has 6 items, expected 7"):
        kernels.relinearize_samples(np.zeros(PAD), layout.const[0], layout.var_slot[0], 0,
                                    np.zeros((1, 3)), np.zeros((1, 3, 3)), np.zeros((1, 2)), 0,
                                    RIDGE, np.empty((PAD, PAD)), np.empty(PAD - 1))


def poses(values, slots, p, q):
    per_sample = np.repeat(values[None], len(q), axis=0)
    per_sample[:, slots[:p]] = q[:, :p]
    return padded_evaluate(per_sample)[0]


@pytest.mark.parametrize("c", [1, 3, 4, 5])
def test_the_restarts_fit_finds_a_chain_from_near_its_truth(layout, rng, c):
    # noiseless poses of a known chain: Levenberg-Marquardt from a start near the truth lands
    # on it, and a second start far off is fitted in the same call without disturbing it
    truth = np.where(layout.const[c], [0.3, 0.25, 0.4, 0.2, -0.5, 0.15, 0.8], layout.fixed[c])
    p = int(layout.p[c])
    q = rng.uniform(-0.6, 0.6, (30, 2)) * layout.has_var[c]
    z = poses(truth, layout.var_slot[c], p, q)
    start = np.where(layout.const[c], truth + rng.normal(0.0, 0.02, PAD), truth)
    far = np.where(layout.const[c], rng.normal(0.0, 1.0, PAD), truth)
    chains = layout.chains.take(np.array([c, c]))
    fit = kernels.fit_chains(chains, z, np.full(3, 1e3), np.stack([start, far]),
                             np.stack([q + rng.normal(0.0, 0.02, q.shape)] * 2), 40)
    assert fit.cost[0] < 1e-12
    np.testing.assert_allclose(fit.values[0], truth, atol=1e-6)
    np.testing.assert_allclose(poses(fit.values[0], layout.var_slot[c], p, fit.q[0]), z,
                               atol=1e-8)
    assert np.isfinite(fit.cost[1])


def test_the_restarts_fit_refuses_mismatched_shapes(layout):
    chains = layout.chains.take(np.array([1]))
    with pytest.raises(ValueError, match="do not match"):
        kernels.fit_chains(chains, np.zeros((5, 3)), np.ones(3), np.zeros((1, PAD)),
                           np.zeros((1, 4, 2)), 3)


def test_the_whitening_is_the_inverse_cholesky_factor(rng):
    for _ in range(20):
        m = rng.normal(size=(3, 3))
        cov = m @ m.T + 1e-3 * np.eye(3)
        np.testing.assert_allclose(kernels.whitening(cov), np.linalg.inv(np.linalg.cholesky(cov)),
                                   rtol=1e-10, atol=1e-12)
    with pytest.raises(np.linalg.LinAlgError):
        kernels.whitening(-np.eye(3))
