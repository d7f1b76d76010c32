"""The online identifier: a posterior over candidate structures and their constants, updated
from every pose sample at every step.

One bank of information filters (:mod:`.bank`), one per candidate structure, all written in one
padded form of the chain (:mod:`~kinexplore.identification.padded`): the seven symbols theta0,
a0, theta1, a1, theta2, a2, theta3, where a structure with fewer joints fixes its trailing
symbols to zero.  Every candidate is thus evaluated in the same vectorized pass, whatever its
joints, and each sample costs O(1): one Gauss-Newton step of Method II on all samples so far,
relinearized in one vectorized pass when a candidate's estimate has moved.

A candidate whose fit may be stuck in a local minimum is restarted (:mod:`.restarts`), and
before the posterior may claim an identification every rival is brought up to date and checked
(:mod:`.claim`): a wrong structure is claimed only if the true one stays stuck through all of
these.

Structure probabilities come from the Bayesian information criterion with the known noise,
chi^2 + (k + p l) ln(3 l), as in :func:`~kinexplore.identification.select_structure`.
"""

from ..padded import SYMBOLS
from .claim import Posterior
from .identifier import OnlineIdentifier
from .samples import PoseSamples, moved

__all__ = ["SYMBOLS", "OnlineIdentifier", "PoseSamples", "Posterior", "moved"]
