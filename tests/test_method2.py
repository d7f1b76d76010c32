import warnings

import numpy as np
import pytest

from kinexplore.identification import (
    STRUCTURES,
    IdentifiabilityWarning,
    IdentificationError,
    chain_model,
    cramer_rao_bound,
    fit_method1,
    fit_method2,
    identify,
)

from conftest import random_params, sample_chain


@pytest.mark.parametrize("structure", STRUCTURES)
def test_recovers_truth_on_noise_free_data(structure, rng):
    x = random_params(structure, rng)
    z, _ = sample_chain(structure, x, 60, rng, noise=0.0)
    result = identify(z, structure)
    assert result.converged
    err = chain_model(structure).parameter_errors(result.x, x)
    assert np.all(err < 1e-7), (result, x)


@pytest.mark.parametrize("structure", ["", "R", "P"])
def test_method1_batch_recovers_truth(structure, rng):
    x = random_params(structure, rng)
    z, _ = sample_chain(structure, x, 40, rng, noise=0.0)
    result = fit_method1(z, structure)
    assert result.converged
    assert np.all(chain_model(structure).parameter_errors(result.x, x) < 1e-7)


def test_method1_refuses_two_joints(rng):
    z, _ = sample_chain("RR", [0.2, 0.3, 0.2, 0.0, np.pi], 20, rng)
    with pytest.raises(IdentificationError, match="Method II"):
        identify(z, "RR", method="I")


def test_far_initial_guess_table1_style(rng):
    """Levenberg-Marquardt converges from the paper's far guess (1, 1, 45 deg, 120 deg)."""
    truth = np.array([0.25, 0.25, 0.0, np.pi])
    z, _ = sample_chain("R", truth, 100, rng, noise=1e-3)
    result = fit_method2(z, "R", x0=[1.0, 1.0, np.radians(45), np.radians(120)])
    assert result.converged
    assert np.all(chain_model("R").parameter_errors(result.x, truth) < 5 * result.std)


@pytest.mark.parametrize("structure", ["", "R", "RR"])
def test_unseen_chains_within_reported_std(structure):
    """300 samples at 1 mm / 1 mrad: every constant within 4 std of the truth."""
    rng = np.random.default_rng(2024)
    model = chain_model(structure)
    for _ in range(10):
        x = random_params(structure, rng)
        z, _ = sample_chain(structure, x, 300, rng, noise=1e-3)
        result = identify(z, structure)
        err = model.parameter_errors(result.x, x)
        assert np.all(err < 4.0 * result.std), (x, result)


@pytest.mark.parametrize("structure", ["", "R", "RR"])
def test_reported_std_is_calibrated(structure):
    """Monte Carlo: errors / reported std have unit spread (within +-40 %), std matches spread."""
    rng = np.random.default_rng(7)
    model = chain_model(structure)
    x = random_params(structure, rng)
    _, q = sample_chain(structure, x, 300, rng, noise=0.0)
    clean = model.predict(x, q)
    runs = 120
    normalized, estimates, stds = [], [], []
    for _ in range(runs):
        z = clean + rng.normal(0.0, 1e-3, clean.shape)
        result = identify(z, structure)
        signed = result.x - x
        signed[model.angle_params] = np.angle(np.exp(1j * signed[model.angle_params]))
        normalized.append(signed / result.std)
        estimates.append(signed)
        stds.append(result.std)
    spread = np.std(normalized, axis=0)
    assert np.all(np.abs(spread - 1.0) < 0.25), spread
    ratio = np.mean(stds, axis=0) / np.std(estimates, axis=0)
    assert np.all(np.abs(ratio - 1.0) < 0.4), ratio
    crlb = cramer_rao_bound(structure, x, q, 1e-3).std
    np.testing.assert_allclose(np.mean(stds, axis=0), crlb, rtol=0.15)


def test_unidentifiable_constants_are_flagged(rng):
    """A scissors that never opens cannot reveal where its pivot is."""
    truth = np.array([0.25, 0.25, 0.0, np.pi])
    model = chain_model("R")
    q = np.full((50, 1), -2.3)
    z = model.predict(truth, q) + rng.normal(0, 1e-4, (50, 3))
    with pytest.warns(IdentifiabilityWarning, match="do not determine"):
        result = identify(z, "R", x0=truth + 0.01)
    assert result.unexcited
    assert np.any(np.isinf(result.std))


@pytest.mark.parametrize("bad", [np.zeros((3, 2)), np.full((5, 3), np.nan)])
def test_bad_samples_rejected(bad):
    with pytest.raises(IdentificationError):
        identify(bad, "R")


def test_too_few_samples(rng):
    z, _ = sample_chain("RR", [0.2, 0.3, 0.2, 0.0, np.pi], 5, rng)
    with pytest.raises(IdentificationError, match="at least"):
        identify(z, "RR")


def test_unknown_structure():
    with pytest.raises(ValueError, match="unknown structure"):
        identify(np.zeros((10, 3)), "RRR")


def test_gauss_newton_history_and_result_fields(rng):
    truth = np.array([0.2, 0.3, 0.2, 0.0, np.pi])
    z, _ = sample_chain("RR", truth, 30, rng, noise=0.0)
    result = fit_method2(z, "RR", x0=[0.1, 0.4, 0.25, np.radians(10), np.radians(160)],
                         algorithm="gn")
    assert result.converged and result.method == "II-gn"
    assert len(result.history) == result.iterations + 1
    costs = [h["cost"] for h in result.history]
    assert costs[-1] < 1e-20 < costs[0]
    assert set(result.params) == {"a0", "a1", "a2", "theta0", "theta3"}
    assert result.joints.shape == (30, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        repr(result)
        result.to_dict()
