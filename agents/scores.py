"""One number per episode for learning curves and comparisons: the final worst error."""

from __future__ import annotations

import numpy as np

from .harness import WRONG_STRUCTURE_MM, Episode, error_mm


def final_error_mm(episode: Episode) -> float:
    """The worst final error in mm, angles converted at 0.5 deg = 1 mm; a wrong structure is
    ``WRONG_STRUCTURE_MM``."""
    return error_mm(episode.worst_length_error, episode.worst_angle_error)


def episode_scores(episodes: list[Episode]) -> dict[str, float]:
    """Median and mean final error, structure and damage rates of a set of episodes."""
    errors = np.array([final_error_mm(e) for e in episodes])
    n = max(1, len(episodes))
    return {
        "median_final_error_mm": float(np.median(errors)) if len(errors) else float("nan"),
        "mean_final_error_mm": float(np.mean(errors)) if len(errors) else float("nan"),
        "structure_right": sum(e.found_structure == e.true_structure for e in episodes) / n,
        "damaged": sum(e.damaged for e in episodes) / n,
        "peak_force_n": max((e.peak_force for e in episodes), default=0.0),
        "mean_steps": float(np.mean([e.steps for e in episodes])) if episodes else 0.0,
        "selection_error_mm": selection_error_mm(episodes),
    }


def selection_error_mm(episodes: list[Episode]) -> float:
    """Mean final error with a damaged episode scored as a wrong structure: what picks the
    best model during training (a broken object is a failed exploration)."""
    if not episodes:
        return float("nan")
    return float(np.mean([WRONG_STRUCTURE_MM if e.damaged else final_error_mm(e)
                          for e in episodes]))
