"""Restarts of candidates whose fit may be stuck in a local minimum.

A suspect candidate is fitted afresh by Levenberg-Marquardt on a thinned subset, from the
library's blind guess and from random starts, keeping the better of the old and the new fit;
every suspect candidate and every start is one chain of a single batched solve
(:func:`~.kernels.fit_chains`).  Which candidates are suspect: at a few
sample counts, the more flexible rivals that fit worse than the leader; whenever the leader
itself fits worse than the noise explains or leaves a constant undetermined, every rival that
fits worse (and the leader); and before every claim of an identification, every rival that fits
worse, again after any restart that changes the leader.  A wrong structure is then claimed only
if the true one stays stuck through all of these.
"""

from __future__ import annotations

import math

import numpy as np

from ..api import random_start
from ..initial import initial_joints
from ..scoring import PRIOR_STD
from ..se2 import FloatArray
from .bank import FilterBank
from .kernels import fit_chains
from .samples import MIN_SAMPLES

RESTART_SIGMAS = 4.0
"""A candidate with at least the leader's joints is restarted when its chi-square exceeds the
leader's by this many standard deviations of a chi-square with 3 l degrees of freedom."""

RESTART_ITERATIONS = 15
"""Levenberg-Marquardt iterations of a restart, rejected trial steps included (the blind guess
is algebraic and usually close)."""

RESTART_STARTS = 3
"""Random starts (besides the first guess) a restart tries."""

RESTART_FTOL = 1e-4
"""A restart's fit has converged once a step lowers its cost by less than this fraction: it
only has to find the basin, which the Gauss-Newton relinearizations that follow settle."""

RESTART_SAMPLES = 40
"""Samples (evenly thinned) a restart fits: eight times what a two-joint chain's 5 constants
and 2 joint variables per sample need (3 l > 5 + 2 l), cheap to solve for every start at once."""

RESTART_SCHEDULE = 4.0
"""Stuck candidates are looked for at ``2 MIN_SAMPLES`` samples and then each time the samples
have grown by this factor (besides every check before a claimed identification): a restart
costs tens of milliseconds, and later ones rarely change the leader before that check."""

DEGENERATE_FRACTION = 0.5
"""A leader with a constant whose std is still above this fraction of the prior's, after
``2 MIN_SAMPLES`` samples, is degenerate: the poses do not determine that constant at all."""

RESTART_GROWTH = 2.0
"""Between checks before a claim, a candidate is restarted again only once its samples have
grown by this factor since its last restart: a wrong candidate stays stuck however often it is
restarted, so its restarts are kept to O(log l).  The check before a claim restarts every
suspect rival regardless (those checks are themselves spaced by ``CONFIRM_GROWTH``)."""


def chi2_spread(n_samples: int) -> float:
    """Standard deviation of a chi-square with 3 l degrees of freedom (l samples)."""
    return math.sqrt(2.0 * 3 * n_samples)


def chi2_bound(n_samples: int) -> float:
    """A chi-square with 3 l degrees of freedom (l samples) exceeds this rarely: its mean plus
    ``RESTART_SIGMAS`` of its standard deviations."""
    return 3 * n_samples + RESTART_SIGMAS * chi2_spread(n_samples)


class Restarts:
    """When and which candidates of a :class:`~.bank.FilterBank` are restarted."""

    def __init__(self, bank: FilterBank) -> None:
        self.bank = bank
        self.reset()

    def reset(self) -> None:
        self.due_at = 2.0 * MIN_SAMPLES  # samples at the next scheduled look
        self.restarted = np.zeros(len(self.bank.candidates))  # samples at each last restart

    def scheduled(self) -> bool:
        """Whether a scheduled look for stuck candidates is due (and schedule the next)."""
        if self.bank.n_samples < self.due_at:
            return False
        self.due_at *= RESTART_SCHEDULE
        return True

    def stuck(self, chi2: FloatArray, every: bool = False) -> np.ndarray:
        """Candidates whose fit may be stuck: the leader if its chi-square is beyond what the
        noise explains (:func:`chi2_bound`); others with a chi-square above the leader's by
        more than ``RESTART_SIGMAS`` of its spread and (unless ``every``) at least as many
        joints and constants as the leader.  A less flexible candidate may fit worse because
        it is wrong; a more flexible one that fits worse is in a local minimum.  Before a
        claim, or when nothing fits, ``every`` rival that fits worse is suspect: a wrong leader
        is confident only while the true structure sits in a local minimum, whatever its
        flexibility."""
        bank = self.bank
        lay = bank.layout
        top = bank.leader(chi2)
        worse = chi2 > chi2[top] + RESTART_SIGMAS * chi2_spread(bank.n_samples)
        if chi2[top] > chi2_bound(bank.n_samples):  # the leader explains the poses poorly
            worse[top] = True
        if every:
            return np.flatnonzero(worse)
        flexible = (lay.p >= lay.p[top]) & (lay.n_params >= lay.n_params[top])
        return np.flatnonzero(flexible & worse)

    def poor_fit(self, chi2: FloatArray) -> bool:
        """Whether the leading candidate is suspect, so that the true structure's fit may be
        stuck somewhere, whatever its flexibility: the leader explains the poses worse than the
        noise would (its chi-square beyond :func:`chi2_bound`), or some of its constants are
        still at the prior's spread (``DEGENERATE_FRACTION`` of ``PRIOR_STD``) although it
        leads on enough samples -- a more flexible chain mimicking a simpler one, such as an RR
        chain with links metres long standing in for a slide.  ``chi2`` is the bank's
        :meth:`~.bank.FilterBank.solve`'s."""
        bank = self.bank
        top = bank.leader(chi2)
        if chi2[top] > chi2_bound(bank.n_samples):
            return True
        slots = bank.layout.param_slots[top]
        if bank.n_samples < 2 * MIN_SAMPLES or not len(slots):
            return False
        std = bank.constant_std(top) * bank.layout.lever[slots]
        return bool(np.max(std) > DEGENERATE_FRACTION * PRIOR_STD)

    def restart_stuck(self, every: bool = False, force: bool = False) -> None:
        """Stuck candidates (see :meth:`stuck`; ``every`` suspect rival if asked) are fitted
        again from the blind guess and random starts (:meth:`refit`); the better of the two
        fits is kept.  Unless ``force``, a candidate is restarted at most once per
        ``RESTART_GROWTH`` growth of the samples."""
        bank = self.bank
        _, chi2 = bank.solve()
        n = bank.n_samples
        suspects = [int(c) for c in self.stuck(chi2, every)
                    if force or n >= RESTART_GROWTH * self.restarted[c]]
        if not suspects:
            return
        for c, values in zip(suspects, self.refit(suspects, bank.samples()), strict=True):
            self.restarted[c] = n
            before = float(chi2[c])
            saved = bank.save(c)
            bank.relinearize(c, values, fresh=True)
            bank.settle([c], *bank.solve())
            _, after = bank.solve()
            if after[c] >= before:
                bank.restore(c, saved)

    def refit(self, which: list[int], z: FloatArray) -> list[FloatArray]:
        """Padded symbol values of each candidate in ``which`` fitted afresh on a thinned subset
        of ``z``: Levenberg-Marquardt from its first guess and ``RESTART_STARTS`` random
        starts, all of them in one batched solve, keeping each candidate's lowest cost."""
        bank = self.bank
        lay = bank.layout
        thin = z
        if len(z) > RESTART_SAMPLES:
            thin = z[np.linspace(0, len(z) - 1, RESTART_SAMPLES).round().astype(int)]
        starts, joints, owner = [], [], []
        for c in which:
            model = lay.models[c]
            slots = lay.param_slots[c]
            rng = np.random.default_rng([c, len(z)])
            first = bank.first_guess(c, thin)
            for k in range(1 + RESTART_STARTS):
                values = first if k == 0 else lay.fixed[c].copy()
                if k:
                    values[slots] = random_start(model.structure, thin, rng)
                q = np.zeros((len(thin), 2))
                with np.errstate(all="ignore"):
                    q[:, : model.p] = initial_joints(model, values[slots], thin)
                starts.append(values)
                joints.append(np.nan_to_num(q))
                owner.append(c)
        rows = np.array(owner)
        fit = fit_chains(lay.chains.take(rows), thin, bank.whiten, np.array(starts),
                         np.array(joints), RESTART_ITERATIONS, ftol=RESTART_FTOL)
        finite = np.isfinite(fit.cost) & np.all(np.isfinite(fit.values), axis=1)
        cost = np.where(finite, fit.cost, np.inf)
        out = []
        for c in which:
            mine = np.flatnonzero(rows == c)
            best = mine[np.argmin(cost[mine])]
            values = lay.fixed[c].copy()
            if np.isfinite(cost[best]):
                model, slots = lay.models[c], lay.param_slots[c]
                x = fit.values[best][slots]
                values[slots] = model.canonical(x)[0] if model.n_params else x
            out.append(values)
        return out
