"""Input checks at the public edge of the identification library."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .chain import ChainModel, display_name
from .se2 import FloatArray


class IdentificationError(ValueError):
    """The data cannot support the requested fit (too few samples, non-finite values, ...)."""


def check_samples(z: ArrayLike) -> FloatArray:
    """Relative poses as a finite float array of shape (l, 3)."""
    arr = np.asarray(z, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise IdentificationError(f"samples must have shape (l, 3) = (x, y, phi), got {arr.shape}")
    bad = ~np.all(np.isfinite(arr), axis=1)
    if np.any(bad):
        rows = np.flatnonzero(bad)
        raise IdentificationError(
            f"{rows.size} sample(s) contain NaN or inf (first at row {int(rows[0])})"
        )
    return arr


def samples_needed(model: ChainModel, equations_per_sample: int = 3,
                   per_sample: int | None = None) -> int:
    """The fewest samples l whose equations outnumber the unknowns, the identifiability count.

    Each sample gives ``equations_per_sample`` equations (3: x, y, phi) and brings
    ``per_sample`` unknowns of its own (default: the chain's p joint variables), so the k
    constants need ``equations_per_sample * l > k + per_sample * l``.
    """
    per_sample = model.p if per_sample is None else per_sample
    spare = equations_per_sample - per_sample  # equations per sample left for the constants
    if spare <= 0:
        raise IdentificationError(
            f"structure {display_name(model.structure)} has {per_sample} unknowns per sample "
            f"and {equations_per_sample} equations: no number of samples identifies it"
        )
    return model.n_params // spare + 1


def check_enough(model: ChainModel, n_samples: int, equations_per_sample: int,
                 per_sample: int) -> int:
    """Raise unless the equations outnumber the unknowns (positive residual dof)."""
    unknowns = model.n_params + per_sample * n_samples
    equations = equations_per_sample * n_samples
    if equations <= unknowns:
        need = samples_needed(model, equations_per_sample, per_sample)
        raise IdentificationError(
            f"{n_samples} samples give {equations} equations for {unknowns} unknowns of structure "
            f"{display_name(model.structure)}; at least {need} samples are needed"
        )
    return equations - unknowns


def check_initial(model: ChainModel, x0: ArrayLike | dict | None) -> FloatArray | None:
    """An initial guess as an array in parameter order, from an array or a dict by name."""
    if x0 is None:
        return None
    if isinstance(x0, dict):
        unknown = set(x0) - set(model.param_names)
        if unknown:
            raise IdentificationError(
                f"unknown constant(s) {sorted(unknown)} for structure "
                f"{display_name(model.structure)}; expected {list(model.param_names)}"
            )
        missing = [n for n in model.param_names if n not in x0]
        if missing:
            raise IdentificationError(f"initial guess lacks {missing}")
        x0 = [x0[n] for n in model.param_names]
    arr = np.asarray(x0, dtype=float).reshape(-1)
    if arr.size != model.n_params or not np.all(np.isfinite(arr)):
        raise IdentificationError(
            f"initial guess must be {model.n_params} finite numbers {model.param_names}, got {x0}"
        )
    return arr
