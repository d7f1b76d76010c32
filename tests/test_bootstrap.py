"""The sweep's bootstrap interval against rliable's estimator (where rliable's library imports:
it needs arch, which imports with pandas 2 but not pandas 3)."""

from __future__ import annotations

import numpy as np
import pytest

from kinexplore.agents.training.sweep import CONFIDENCE, iqm, iqm_interval

REPS = 5000
"""Resamples on both sides: each end of a 95 % interval then moves by well under 5 % of its
width from one bootstrap seed to another."""

AGREEMENT = 0.05
"""Largest difference of either end, as a fraction of the interval's width."""


def _rliable_library():
    try:
        from rliable import library
    except Exception as err:  # noqa: BLE001 - arch fails on import with pandas 3 (TypeError)
        pytest.skip(f"rliable.library does not import here: {err}")
    return library


@pytest.mark.parametrize("shape", [(3, 20), (5, 100)])
def test_the_sweep_interval_is_rliables_stratified_bootstrap(shape):
    library = _rliable_library()
    from rliable import metrics

    scores = np.random.default_rng(0).lognormal(3.0, 0.6, size=shape)  # runs x episodes
    point, intervals = library.get_interval_estimates(
        {"recipe": scores}, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=REPS,
        confidence_interval_size=CONFIDENCE, random_state=np.random.RandomState(1))
    theirs = intervals["recipe"].ravel()
    ours = np.array(iqm_interval(scores, np.random.default_rng(1), reps=REPS))
    assert iqm(scores) == pytest.approx(float(point["recipe"][0]))
    width = theirs[1] - theirs[0]
    assert width > 0
    np.testing.assert_array_less(np.abs(ours - theirs), AGREEMENT * width)
