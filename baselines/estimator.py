"""An agent's own identification: samples from its joint sensors, fitted at a cadence.

Samples are relative poses z = T1^-1 T2 computed from the observed joint positions with the
public robot model (eq. 5).  Once the agent knows the mobility m, the hidden-joint count is
p = m - 1 and the candidates are the structures with p joints (rigid; R or P; RR, RP or PR):
structure selection decides the joint types.  Method I fits one-joint and rigid chains
(joint variable eliminated, as in the paper's Example 1), Method II the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..identification import DEFAULT_CANDIDATES, chain_model, identify
from ..identification.kinematics import DualArmRobot
from ..identification.online import PoseSamples, warm_selection
from ..identification.se2 import FloatArray

MIN_SAMPLES = 12
"""Fewest samples an agent fits."""

MIN_MOTION = 2e-4
"""A sample is kept only if the pose moved this much since the last kept one (m, or rad)."""

MAX_SAMPLES = 400
"""Samples a fit uses at most (evenly thinned): keeps refits in the millisecond range."""


@dataclass
class AgentEstimate:
    structure: str
    params: dict[str, float]
    std: dict[str, float]
    probabilities: dict[str, float]
    n_samples: int
    method: str


def candidates_for(mobility: int | None) -> tuple[str, ...]:
    """Structures with p = m - 1 joints, or every default candidate if m is unknown."""
    if mobility is None:
        return DEFAULT_CANDIDATES
    p = mobility - 1
    return tuple(s for s in DEFAULT_CANDIDATES if len(s) == p)


class Estimator:
    """Collects samples and refits every ``refit_every`` new samples."""

    def __init__(self, robot: DualArmRobot, refit_every: int = 25) -> None:
        self.robot = robot
        self.refit_every = int(refit_every)
        self.reset()

    def reset(self) -> None:
        self.buffer = PoseSamples(MIN_MOTION)
        self.latest: AgentEstimate | None = None
        self._fitted_at = 0
        self._fitted_mobility: int | None = None
        self._warm: dict[str, FloatArray] = {}

    @property
    def samples(self) -> list[FloatArray]:
        return self.buffer.samples

    def observe(self, obs: dict) -> None:
        self.buffer.add(self.robot.relative_pose(np.asarray(obs["joint_pos"], dtype=float)))

    def data(self) -> FloatArray:
        return self.buffer.data(MAX_SAMPLES)

    def current(self, mobility: int | None, force: bool = False) -> AgentEstimate | None:
        """Refit if ``refit_every`` new samples arrived (or ``force``) and return the estimate."""
        new = len(self.samples) - self._fitted_at
        stale = new >= self.refit_every or (force and new > 0)
        if mobility != self._fitted_mobility:
            stale = True
        if stale and len(self.samples) >= MIN_SAMPLES:
            self.latest = self._fit(mobility) or self.latest
            self._fitted_at = len(self.samples)
            self._fitted_mobility = mobility
        return self.latest

    def _fit_one(self, z, structure, **options):
        """The better of a fit from the last estimate (warm) and one from the blind guess: a
        warm start from an early, poorly excited fit can sit in a local minimum."""
        method = "I" if len(structure) <= 1 else "II"
        best = identify(z, structure, method=method, warn=False, **options)
        x0 = self._warm.get(structure)
        if x0 is not None:
            warm = identify(z, structure, method=method, warn=False, x0=x0, **options)
            if warm.cost < best.cost:
                best = warm
        return best

    def _fit(self, mobility: int | None) -> AgentEstimate | None:
        z = self.data()
        candidates = candidates_for(mobility)
        sel = warm_selection(z, candidates, self._fit_one, self._warm, max_iter=40)
        if sel is None:
            return None
        best = sel.best
        return AgentEstimate(best.structure, best.params, best.std_dict, sel.probabilities,
                             len(z), best.method)

    def information(self, structure: str, x: FloatArray) -> FloatArray | None:
        """Reduced information matrix of the samples so far about x (unit noise)."""
        from ..identification.block_solver import reduced_information
        from ..identification.method2 import fit_joints

        z = self.data()
        if len(z) < 2:
            return None
        model = chain_model(structure)
        q = fit_joints(structure, x, z)
        _, a, b = model.evaluate_planes(np.asarray(x, float), np.ascontiguousarray(q.T))
        return reduced_information(a, b)
