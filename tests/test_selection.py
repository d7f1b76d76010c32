import numpy as np
import pytest

from kinexplore.identification import STRUCTURES, select_structure

from conftest import random_params, sample_chain


@pytest.mark.slow
@pytest.mark.parametrize("structure", ["", "R", "P", "RR", "RP", "PR"])
def test_auto_picks_the_true_structure(structure):
    rng = np.random.default_rng(99)
    for _ in range(3):
        x = random_params(structure, rng)
        z, _ = sample_chain(structure, x, 300, rng, noise=1e-3)
        selection = select_structure(z)
        assert selection.structure == structure, selection.bic
        assert selection.probabilities[structure] > 0.9
        assert sum(selection.probabilities.values()) == pytest.approx(1.0)


def test_pp_only_on_request(rng):
    z, _ = sample_chain("PP", [0.7], 200, rng, noise=1e-3)
    assert "PP" not in select_structure(z).bic
    assert select_structure(z, candidates=STRUCTURES).structure == "PP"


def test_known_noise_model(rng):
    z, _ = sample_chain("R", [0.25, 0.25, 0.0, np.pi], 200, rng, noise=1e-3)
    assert select_structure(z, noise=1e-3).structure == "R"
