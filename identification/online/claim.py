"""The posterior the online identifier reports, the uncertainty it reports with it, and the
check before it may claim an identification.

The reported std of a constant accounts for what the sensors do not explain
(:func:`reported_std`): the std from the pose noise alone is scaled by the fit's residual where
that exceeds the noise (s^2 = chi^2 / degrees of freedom, a chi-square with more than the noise
means the poses hold an error the model lacks), and a floor of model error is added in
quadrature (the error a fit keeps however many samples it has, such as a simulated joint's
give).  The claim rule (:func:`~kinexplore.identification.scoring.is_confident`) reads that
std.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..chain import chain_model
from ..scoring import is_confident
from ..se2 import FloatArray
from .bank import FilterBank
from .restarts import Restarts

CONFIRM_GROWTH = 1.1
"""After a check of every rival that did not confirm the leader, the next check waits until
the samples have grown by this factor."""


@dataclass
class Posterior:
    """The identifier's state of knowledge (SI units).

    ``probabilities`` maps every candidate to its posterior probability; ``structure`` is the
    top one (None before the first fit), ``estimate`` and ``std`` its constants by name
    (canonical form), ``residual`` the RMS pose residual of its fit (m, angles through the
    angle lever), ``n_samples`` the samples behind it; ``settled`` says whether the top
    structure's estimate agrees with the point its uncertainty was computed at (within
    :data:`~.bank.RELINEARIZE_STEP`), without which it is never confident.
    """

    probabilities: dict[str, float]
    structure: str | None = None
    estimate: dict[str, float] = field(default_factory=dict)
    std: dict[str, float] = field(default_factory=dict)
    residual: float = 0.0
    n_samples: int = 0
    settled: bool = False

    @property
    def probability(self) -> float:
        """The top structure's posterior probability (0 before the first fit)."""
        return self.probabilities.get(self.structure, 0.0) if self.structure is not None else 0.0

    def x(self) -> FloatArray | None:
        """The top structure's constants in its ``param_names`` order, or None."""
        if self.structure is None:
            return None
        return np.array([self.estimate[n] for n in chain_model(self.structure).param_names])

    def std_array(self) -> FloatArray | None:
        if self.structure is None:
            return None
        return np.array([self.std[n] for n in chain_model(self.structure).param_names])

    @property
    def confident(self) -> bool:
        """The confident-identification test (:func:`~kinexplore.identification.scoring.
        is_confident`)."""
        return self.settled and is_confident(self.probability, self.structure,
                                             self.std_array())


def reported_std(noise_std: FloatArray, chi2: float, dof: int, floor: FloatArray) -> FloatArray:
    """Each constant's reported std: ``noise_std`` (from the pose noise alone) scaled by
    sqrt(s^2) where s^2 = ``chi2`` / ``dof`` exceeds 1, with ``floor`` (the model error, same
    units) added in quadrature."""
    s2 = max(1.0, chi2 / dof) if dof > 0 else 1.0
    return np.sqrt(s2 * noise_std**2 + floor**2)


def check_rivals(bank: FilterBank, restarts: Restarts, step: FloatArray,
                 chi2: FloatArray) -> tuple[FloatArray, FloatArray, bool]:
    """Before the posterior may claim an identification, every rival is brought up to date (a
    rival linearized long ago has an overstated chi-square) and every rival that fits worse is
    restarted.  A restart may hand the lead to another candidate; the old leader is then a rival
    that may itself be stuck, so rivals are checked until the leader stays.  ``step`` and
    ``chi2`` are the bank's :meth:`~.bank.FilterBank.solve`'s; returns them updated and whether
    the leader is settled."""
    step, chi2, settled = bank.settle(range(len(bank.candidates)), step, chi2)
    for _ in bank.candidates:
        before = bank.leader(chi2)
        restarts.restart_stuck(every=True, force=True)
        step, chi2 = bank.solve()
        step, chi2, settled = bank.settle([bank.leader(chi2)], step, chi2)
        if bank.leader(chi2) == before:
            break
    return step, chi2, settled
