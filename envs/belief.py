"""The identification back end inside an environment: samples, periodic refits, the belief.

Each step adds one relative pose z = T1^-1 T2 computed from the *measured* joint positions with
the public robot model.  Every ``every`` steps the back end refits: structure selection over the
candidates (:func:`kinexplore.identification.select_structure`), each candidate warm-started from
its previous estimate so that a refit costs a few milliseconds.  The belief it exposes -- structure
probabilities, the best structure's estimate, standard deviations and residual -- is what the
observation carries; its error against the hidden truth is what the reward measures.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..identification import chain_model, identify
from ..identification.online import PoseSamples, warm_selection
from ..identification.se2 import FloatArray
from .linkage import Linkage

PARAM_SLOTS: tuple[str, ...] = ("a0", "a1", "a2", "theta0", "theta1", "theta2", "theta3")
"""Every constant any structure can have; the observation's estimate has one slot each."""

ANGLE_LEVER = 0.25
"""Lever (m/rad) that converts an angle error into a length error when scoring an estimate."""

ERROR_CAP = 0.25
"""Score (m) of a wrong structure or of no estimate at all; parameter errors saturate here."""

MIN_SAMPLES = 12
"""Fewest samples the back end fits."""

FIT_ITERATIONS = 8
"""Solver iterations per candidate and refit (warm starts carry the work across refits)."""


def estimate_error(linkage: Linkage, structure: str, x: FloatArray | None) -> float:
    """Error (m) of an estimate: the largest parameter error, angles times ``ANGLE_LEVER``.

    Symmetry-aware (:meth:`ChainModel.parameter_errors`); ``ERROR_CAP`` if the structure is not
    the true one or there is no estimate.
    """
    if x is None or structure != linkage.structure:
        return ERROR_CAP
    model = chain_model(structure)
    err = model.parameter_errors(x, linkage.x, angle_scale=ANGLE_LEVER)
    scaled = np.where(model.angle_params, err * ANGLE_LEVER, err)
    return float(min(ERROR_CAP, np.max(scaled)))


@dataclass
class Belief:
    """The back end's current state of knowledge (all in SI units)."""

    probabilities: dict[str, float]
    structure: str | None = None
    estimate: dict[str, float] = field(default_factory=dict)
    std: dict[str, float] = field(default_factory=dict)
    residual: float = 0.0
    n_samples: int = 0

    def slots(self) -> tuple[FloatArray, FloatArray]:
        """Estimate and std in :data:`PARAM_SLOTS` order (0 where the structure has none)."""
        est = np.array([self.estimate.get(n, 0.0) for n in PARAM_SLOTS])
        std = np.array([self.std.get(n, 0.0) for n in PARAM_SLOTS])
        return est, std


class Backend:
    """Accumulates relative poses and refits the belief every ``every`` steps.

    Parameters
    ----------
    candidates : structures to select among.
    every : refit cadence in steps (0 disables the back end: the belief stays uninformed).
    max_samples : the fit sees at most this many samples, evenly thinned from all collected.
    min_motion : a new sample is kept only if it differs from the last kept one by this much
        (m, or rad times ``ANGLE_LEVER``): a still chain adds no information, only cost.
    noise : (position m, angle rad) std of a relative-pose sample, or None to estimate it from
        the residuals.  Knowing it makes structure selection far more reliable: with the noise
        estimated, a chain with a spare joint absorbs part of the noise and wins on BIC.
    """

    def __init__(
        self,
        candidates: tuple[str, ...],
        every: int = 100,
        max_samples: int = 40,
        min_motion: float = 5e-4,
        noise: tuple[float, float] | None = None,
    ) -> None:
        self.noise = noise
        self.candidates = tuple(candidates)
        self.every = int(every)
        self.max_samples = int(max_samples)
        self.min_motion = float(min_motion)
        self.reset()

    def reset(self, prior: Belief | None = None) -> None:
        self.buffer = PoseSamples(self.min_motion, ANGLE_LEVER)
        self.steps = 0
        self._warm: dict[str, FloatArray] = {}
        uniform = 1.0 / len(self.candidates)
        self.belief = prior or Belief({s: uniform for s in self.candidates})
        if prior is not None and prior.structure is not None:
            model = chain_model(prior.structure)
            self._warm[prior.structure] = np.array([prior.estimate[n]
                                                    for n in model.param_names])

    def add(self, z: FloatArray) -> bool:
        """Record one relative pose; refit when the cadence says so.  True if refitted."""
        self.steps += 1
        self.buffer.add(z)
        if self.every > 0 and self.steps % self.every == 0:
            return self.refit()
        return False

    @property
    def samples(self) -> list[FloatArray]:
        return self.buffer.samples

    def _fit(self, z, structure, **options):
        x0 = self._warm.get(structure)
        if x0 is not None:
            options["x0"] = x0
        # One start: a refit that does not converge now gets another chance at the next one.
        return identify(z, structure, warn=False, n_starts=1, **options)

    def refit(self) -> bool:
        """Refit the belief from the samples so far; False if there are too few."""
        if len(self.samples) < MIN_SAMPLES:
            return False
        z = self.buffer.data(self.max_samples)
        sel = warm_selection(z, self.candidates, self._fit, self._warm,
                             max_iter=FIT_ITERATIONS, noise=self.noise)
        if sel is None:
            return False
        best = sel.best
        probs = {s: float(sel.probabilities.get(s, 0.0)) for s in self.candidates}
        self.belief = Belief(
            probabilities=probs,
            structure=sel.structure,
            estimate=dict(zip(best.param_names, map(float, best.x), strict=True)),
            std=dict(zip(best.param_names, map(float, best.std), strict=True)),
            residual=float(best.residual_rms),
            n_samples=len(z),
        )
        return True

    def estimate_array(self) -> FloatArray | None:
        b = self.belief
        if b.structure is None:
            return None
        return np.array([b.estimate[n] for n in chain_model(b.structure).param_names])
