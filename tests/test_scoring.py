"""What "identified" means at its edges: within_tolerance just inside and just outside 1 mm and
0.5 deg, angles compared modulo 2 pi."""

import numpy as np
import pytest

from kinexplore.identification.chain import chain_model
from kinexplore.identification.scoring import (
    ANGLE_TOLERANCE,
    POSITION_TOLERANCE,
    estimate_error,
    within_tolerance,
)

SCISSORS = np.array([0.25, 0.25, 0.0, np.pi])  # a0, a1, theta0, theta2
MARGIN = 1e-3  # fraction of a tolerance either side of its edge


def _moved(structure: str, truth: np.ndarray, name: str, by: float) -> np.ndarray:
    x = truth.copy()
    x[chain_model(structure).param_names.index(name)] += by
    return x


@pytest.mark.parametrize("name", ["a0", "a1", "theta0", "theta2"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_within_tolerance_at_the_edge_of_each_constant(name, sign):
    tolerance = ANGLE_TOLERANCE if name.startswith("theta") else POSITION_TOLERANCE
    inside = _moved("R", SCISSORS, name, sign * (1.0 - MARGIN) * tolerance)
    outside = _moved("R", SCISSORS, name, sign * (1.0 + MARGIN) * tolerance)
    assert within_tolerance("R", SCISSORS, "R", inside)
    assert not within_tolerance("R", SCISSORS, "R", outside)
    # the single-number error crosses one position tolerance at the same place
    assert estimate_error("R", SCISSORS, "R", inside) < POSITION_TOLERANCE
    assert estimate_error("R", SCISSORS, "R", outside) > POSITION_TOLERANCE


def test_an_angle_across_the_half_turn_is_compared_modulo_two_pi():
    # theta2 = pi + 0.499 deg is stored as about -179.5 deg: still 0.499 deg from the truth
    inside = _moved("R", SCISSORS, "theta2", (1.0 - MARGIN) * ANGLE_TOLERANCE)
    inside[3] -= 2 * np.pi
    assert within_tolerance("R", SCISSORS, "R", inside)
    outside = _moved("R", SCISSORS, "theta2", (1.0 + MARGIN) * ANGLE_TOLERANCE)
    outside[3] -= 2 * np.pi
    assert not within_tolerance("R", SCISSORS, "R", outside)


def test_every_constant_must_be_within_its_tolerance():
    x = SCISSORS + np.array([0.9e-3, -0.9e-3, 0.9 * ANGLE_TOLERANCE, 0.0])
    assert within_tolerance("R", SCISSORS, "R", x)
    x[3] = -1.1 * ANGLE_TOLERANCE + np.pi
    assert not within_tolerance("R", SCISSORS, "R", x)


def test_a_wrong_structure_or_no_estimate_is_never_within_tolerance():
    assert not within_tolerance("R", SCISSORS, "P", SCISSORS[:3])
    assert not within_tolerance("R", SCISSORS, None, None)
    assert not within_tolerance("R", SCISSORS, "R", None)
