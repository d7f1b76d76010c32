"""The online identifier's estimate is the batch fit's, and its std includes what the sensors do
not explain: the fit's excess residual and a floor of model error."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from kinexplore.envs.linkage_env import MODEL_ERROR
from kinexplore.identification import identify
from kinexplore.identification.chain import chain_model
from kinexplore.identification.online import OnlineIdentifier
from kinexplore.identification.online.claim import reported_std

CANDIDATES = ("", "R", "P", "RR", "RP", "PR")
NOISE = 1e-4  # m and rad
TRUTH = {"RR": np.array([0.2, 0.3, 0.2, 0.1, 2.5]), "R": np.array([0.25, 0.25, 0.2, 3.0])}


def _turning_chain(structure: str, seed: int = 3, n: int = 150, turns: float = 3.0):
    """Poses of a chain whose joints swing back and forth ``turns`` times: a joint moves about
    0.1 rad between samples and reverses, so predicting it from the last two samples is off by
    a few hundredths of a radian."""
    model = chain_model(structure)
    t = np.linspace(0.0, 1.0, n)
    q = np.stack([1.2 * np.sin(2 * np.pi * turns * t * (1 + 0.37 * j) + j)
                  for j in range(model.p)], axis=1)
    rng = np.random.default_rng(seed)
    return model.predict(TRUTH[structure], q) + rng.normal(0.0, NOISE, (n, 3))


def _online(z: np.ndarray, model_error: tuple[float, float] = (0.0, 0.0)) -> OnlineIdentifier:
    ident = OnlineIdentifier(CANDIDATES, (NOISE, NOISE), model_error=model_error)
    for k, zi in enumerate(z):
        ident.add(zi, np.full(4, 0.01 * k))  # the arms move at every sample
    return ident


@pytest.mark.parametrize("structure", ["R", "RR"])
def test_the_online_estimate_of_a_turning_chain_is_the_batch_fit(structure):
    """Folded in at the prediction of its joints, such a sample biased the estimate by 2 to 4
    standard deviations of the batch fit; folded in at the corrected joints it agrees."""
    z = _turning_chain(structure)
    posterior = _online(z).posterior
    assert posterior.structure == structure
    batch = identify(z, structure, x0=TRUTH[structure], noise=(NOISE, NOISE), warn=False)
    shift = chain_model(structure).parameter_errors(posterior.x(), batch.x) / batch.std
    assert np.max(shift) < 0.1


def test_the_reported_std_adds_the_excess_residual_and_the_floor():
    noise_std = np.array([3e-4, 1e-3])
    floor = np.array([1e-4, 2e-4])
    np.testing.assert_allclose(reported_std(noise_std, 90.0, 100, floor),
                               np.hypot(noise_std, floor))  # a residual within the noise
    np.testing.assert_allclose(reported_std(noise_std, 400.0, 100, floor),
                               np.hypot(2.0 * noise_std, floor))  # s^2 = 4
    np.testing.assert_allclose(reported_std(noise_std, 5.0, 0, np.zeros(2)), noise_std)


def test_the_model_error_floor_enters_every_reported_std():
    z = _turning_chain("RR")
    plain, floored = _online(z).posterior, _online(z, (2e-4, 1e-3)).posterior
    model = chain_model("RR")
    floor = np.where(model.angle_params, 1e-3, 2e-4)
    np.testing.assert_allclose(floored.std_array() ** 2,
                               plain.std_array() ** 2 + floor**2, rtol=1e-6)
    with pytest.raises(ValueError, match="model error"):
        OnlineIdentifier(CANDIDATES, (NOISE, NOISE), model_error=(-1.0, 0.0))


def test_the_environment_reports_its_simulator_model_error():
    env = gym.make("kinexplore/Glasses-v0")
    assert env.unwrapped.identifier.model_error == MODEL_ERROR
    assert all(e > 0 for e in MODEL_ERROR)
