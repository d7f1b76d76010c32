"""A few numbers per set of episodes, for learning curves and model selection."""

from __future__ import annotations

import numpy as np

from .episode import Episode


def episode_scores(episodes: list[Episode]) -> dict[str, float]:
    """Success, damage and false-identification rates, the median steps to success (failures
    count as the budget) and the selection score."""
    n = max(1, len(episodes))
    steps = [e.steps_to_success for e in episodes]
    return {
        "success_rate": sum(e.success for e in episodes) / n,
        "median_steps_to_success": float(np.median(steps)) if steps else float("nan"),
        "damage_rate": sum(e.damaged for e in episodes) / n,
        "false_identification_rate": sum(e.false_identification for e in episodes) / n,
        "peak_force_n": max((e.peak_force for e in episodes), default=0.0),
        "selection_score": selection_score(episodes),
    }


def selection_score(episodes: list[Episode]) -> float:
    """Mean steps to success, a failure counting as the budget: what picks the best model
    during training (lower is better; a damaged or falsely identified object is a failure)."""
    if not episodes:
        return float("nan")
    return float(np.mean([e.steps_to_success for e in episodes]))
