"""The bank of information filters, one per candidate structure, all in one padded form.

Per new sample z (the relative pose, eq. 5), at each candidate's linearization point x_lin:

1. its joint variables q are predicted from the last two samples' and corrected by one
   Gauss-Newton step on this sample alone;
2. the whitened residual r, dz/dx (A) and dz/dq (B) are evaluated there, and the sample's joint
   variables are eliminated (Method II's Schur complement, one sample at a time): with
   P = I - B (B^T B)^-1 B^T,  J += A^T P A,  g += A^T P r,  chi0 += r^T P r.

The estimate is then x_lin + (J + L)^-1 g, its covariance (J + L)^-1 (L a weak prior, see
:data:`~kinexplore.identification.scoring.PRIOR_STD`), and its chi-square the linearized
chi0 - 2 g^T d + d^T J d.  That is one Gauss-Newton step of Method II on all samples so far, at
O(1) cost per sample.  When a candidate's estimate has moved more than about one standard
deviation from its linearization point, the candidate is relinearized: every stored sample's
joint variables are re-solved at the estimate and J, g, chi0 rebuilt in one vectorized pass
(O(l), and rarer as the estimate settles).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable

import numpy as np

from ..initial import blind_guess, initial_joints
from ..padded import PAD
from ..scoring import POSITION_TOLERANCE
from ..se2 import FloatArray
from . import kernels
from .layout import Layout
from .samples import Rows

EARLY_RELINEARIZE_FACTOR = 10.0
"""While a candidate's constants are still uncertain beyond their tolerances, it is
relinearized only when its estimate moved this many times ``RELINEARIZE_STEP`` (1 cm): the
linearization error then stays far below the estimate's own uncertainty."""

RELINEARIZE_STEP = 1e-3
"""Largest distance (m; angles through the angle lever) between a candidate's estimate and its
linearization point before it is relinearized: one tolerance, where the neglected second-order
terms (about 0.3 m of lever times the squared angle step of 9 mrad) stay near 2e-5 m, a fiftieth
of a tolerance."""

RELINEARIZE_GROWTH = 1.5
"""A candidate is relinearized again only once its samples have grown by this factor since its
last relinearization: at most O(log l) batch passes per candidate, O(1) amortized per sample
(a wrong candidate's estimate wanders off at every sample and would otherwise be rebuilt at
each)."""

MAX_LEADER_ITERATIONS = 5
"""Relinearizations of the leading candidate per sample at most; one or two suffice once it
has settled, the rest are for the first samples."""

FRESH_JOINT_ITERATIONS = 3
"""Gauss-Newton steps on every sample's joint variables when a candidate is linearized at a new
point: from the closed-form first values (:func:`~..initial.initial_joints`, exact for noiseless
poses) they converge quadratically, to far below the noise after two or three."""

RIDGE = 1e-12
"""Relative ridge (dimensionless) that keeps a sample's joint-variable block invertible when a
candidate's fit makes two of its joints move alike."""


class FilterBank:
    """Every candidate's information filter over the kept samples (see the module docstring).

    ``whiten`` (3,) are the default residual weights (1 / pose noise std), used where a sample
    comes without its own covariance and by the restarts' fits.
    """

    def __init__(self, candidates: tuple[str, ...], whiten: FloatArray) -> None:
        self.candidates = candidates
        self.layout = Layout(candidates)
        self.whiten = whiten
        self.reset()

    def reset(self, guess: dict[str, float] | None = None) -> None:
        """Forget every sample; ``guess`` is where each candidate's first fit starts."""
        n = len(self.candidates)
        self.guess = dict(guess) if guess else None
        self.z = Rows((3,))  # the kept samples
        self.w = Rows((3, 3))  # per sample: the whitening matrix L^-1, covariance L L^T
        self.q = Rows((n, 2))  # per sample: every candidate's joint variables
        self.lin = np.zeros((n, PAD))
        self.info = np.zeros((n, PAD, PAD))
        self.grad = np.zeros((n, PAD))
        self.chi0 = np.zeros(n)
        self.lin_samples = np.zeros(n)
        self.relinearizations = 0
        self._penalty_at = -1  # samples the cached BIC penalty was computed for
        self._penalty = np.zeros(n)
        self._leader_memo: tuple[FloatArray | None, int, int] = (None, -1, 0)
        self._distance_memo: tuple[FloatArray | None, FloatArray] = (None, np.zeros(n))
        self._std_memo: dict[int, FloatArray] = {}  # constant_std per candidate

    @property
    def n_samples(self) -> int:
        return len(self.z)

    def samples(self) -> FloatArray:
        """Every kept sample, (l, 3)."""
        return self.z.view()

    def keep(self, z: FloatArray, whitening: FloatArray) -> None:
        """Store sample z (3,) and its whitening matrix (3, 3)."""
        self.z.append(z)
        self.w.append(whitening)

    # -- per sample ---------------------------------------------------------------------------

    def update(self, z: FloatArray) -> None:
        """Fold the newest kept sample z into every candidate's filter (O(1)).

        The sample's joint variables are predicted from the last two samples' and corrected by
        one Gauss-Newton step on this sample alone, and the sample is folded in at the
        corrected values: the projection removes a joint variable's error to first order only,
        so a residual taken at the prediction (off by up to a few hundredths of a radian where
        the chain turns) would carry that error's square into the estimate, several standard
        deviations at an identification.  The joint variables kept for the next prediction
        take a second step from the same evaluation.
        """
        lay = self.layout
        qs = self.q.view()
        last = qs[-1]
        prev = qs[-2] if len(qs) >= 2 else last
        q = np.empty_like(last)
        kernels.fold_sample(self.lin, lay.const, lay.var_slot, lay.p, lay.revolute, last, prev,
                            z, self.w.view()[-1], RIDGE, self.info, self.grad, self.chi0, q)
        self.q.append(q)
        self._std_memo.clear()

    def solve(self) -> tuple[FloatArray, FloatArray]:
        """Steps from the linearization points (n, 7) and the linearized chi-squares (n,)."""
        lay = self.layout
        step = np.empty_like(self.grad)
        chi2 = np.empty_like(self.chi0)
        kernels.solve_bank(self.info, lay.prior, self.grad, self.chi0, lay.const, step, chi2)
        return step, chi2

    # -- the model selection's view -----------------------------------------------------------

    def bic(self, chi2: FloatArray) -> FloatArray:
        """Bayesian information criterion of each candidate with the known noise:
        chi^2 + (k + p l) ln(3 l)."""
        n = self.n_samples
        if self._penalty_at != n:
            lay = self.layout
            self._penalty = (lay.n_params + lay.p * n) * math.log(3 * n)
            self._penalty_at = n
        return chi2 + self._penalty

    def leader(self, chi2: FloatArray) -> int:
        """The candidate with the least BIC at ``chi2`` (a :meth:`solve`'s, never changed in
        place: the last answer is kept for the same array and samples)."""
        held, n, top = self._leader_memo
        if held is not chi2 or n != self.n_samples:
            top = int(np.argmin(self.bic(chi2)))
            self._leader_memo = (chi2, self.n_samples, top)
        return top

    def constant_std(self, c: int) -> FloatArray:
        """Standard deviations of candidate c's constants (its ``param_names`` order) from
        its information and the prior (the sensor noise alone); inf where the matrix cannot be
        inverted."""
        std = self._std_memo.get(c)
        if std is None:
            lay = self.layout
            slots = lay.param_slots[c]
            variances = np.empty(PAD)
            if kernels.constant_variances(self.info[c], lay.prior[c], variances):
                std = np.sqrt(variances[slots])
            else:
                std = np.full(len(slots), np.inf)
            self._std_memo[c] = std  # until candidate c's information changes
        return std.copy()

    def distances(self, step: FloatArray) -> FloatArray:
        """How far each candidate's estimate is from its linearization point (m, angles
        through the angle lever)."""
        held, far = self._distance_memo
        if held is not step:  # a solve's step, never changed in place
            far = np.max(np.abs(step) * self.layout.lever, axis=1)
            self._distance_memo = (step, far)
        return far

    # -- relinearization ----------------------------------------------------------------------

    def first_guess(self, c: int, z: FloatArray) -> FloatArray:
        """Padded symbol values of candidate c's first guess: the reset's ``guess`` if given,
        else the blind (algebraic) guess from ``z``."""
        lay = self.layout
        model = lay.models[c]
        values = lay.fixed[c].copy()
        if self.guess is not None:
            x = np.array([self.guess.get(n, 0.0) for n in model.param_names])
        else:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                x = blind_guess(model, z)
        if np.all(np.isfinite(x)):
            values[lay.param_slots[c]] = x
        return values

    def refresh(self, step: FloatArray, chi2: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Relinearize the candidates whose estimate moved more than ``RELINEARIZE_STEP`` from
        their linearization points and whose samples grew by ``RELINEARIZE_GROWTH`` since;
        ``step`` and ``chi2`` are :meth:`solve`'s, returned updated."""
        due = self.n_samples >= RELINEARIZE_GROWTH * self.lin_samples
        far = np.flatnonzero((self.distances(step) > RELINEARIZE_STEP) & due)
        for c in far:
            self.relinearize(int(c), self.lin[c] + step[c])
        if far.size:
            step, chi2 = self.solve()
        return step, chi2

    def settle(self, which: Iterable[int], step: FloatArray,
               chi2: FloatArray) -> tuple[FloatArray, FloatArray, bool]:
        """Relinearize each candidate in ``which`` until its estimate and linearization point
        agree (at most ``MAX_LEADER_ITERATIONS`` times); return the updated step and chi2 and
        whether the leader's estimate now sits within ``RELINEARIZE_STEP`` of its point."""
        for c in which:
            for _ in range(MAX_LEADER_ITERATIONS):
                if not self._needs_relinearizing(c, step):
                    break
                self.relinearize(c, self.lin[c] + step[c])
                step, chi2 = self.solve()
        top = self.leader(chi2)
        return step, chi2, bool(self.distances(step)[top] <= RELINEARIZE_STEP)

    def _needs_relinearizing(self, c: int, step: FloatArray) -> bool:
        """Whether candidate c's estimate is far enough from its linearization point to
        matter: beyond ``RELINEARIZE_STEP`` once its constants are known to within their
        tolerances (where a confident identification is near), beyond ten times that before."""
        distance = self.distances(step)[c]
        if distance <= RELINEARIZE_STEP:
            return False
        if distance > EARLY_RELINEARIZE_FACTOR * RELINEARIZE_STEP:
            return True
        slots = self.layout.param_slots[c]
        std = self.constant_std(c)
        if not len(slots) or not np.all(np.isfinite(std)):
            return True
        return bool(np.max(std * self.layout.lever[slots]) <= POSITION_TOLERANCE)

    def relinearize(self, c: int, values: FloatArray, fresh: bool = False) -> None:
        """Re-solve every sample's joint variables of candidate c at ``values`` and rebuild its
        information, gradient and chi-square there."""
        lay = self.layout
        model = lay.models[c]
        values = np.where(lay.const[c], values, lay.fixed[c])
        x = values[lay.param_slots[c]]
        z = self.samples()
        if fresh or len(self.q) < len(z):
            with np.errstate(all="ignore"):
                q = np.nan_to_num(initial_joints(model, x, z)) if model.p else np.zeros((len(z), 0))
            newton = FRESH_JOINT_ITERATIONS
        else:
            q = self.q.view()[:, c, : model.p]
            newton = 1
        joints = np.zeros((len(z), 2))
        joints[:, : model.p] = q
        self.chi0[c] = kernels.relinearize_samples(
            values, lay.const[c], lay.var_slot[c], int(model.p), z, self.w.view(), joints,
            newton, RIDGE, self.info[c], self.grad[c])  # rebuilt in place
        q = joints[:, : model.p]
        self.lin[c] = values
        self.lin_samples[c] = len(z)
        while len(self.q) < len(z):  # the first fit: make room for every sample's joints
            self.q.append(np.zeros((len(self.candidates), 2)))
        self.q.view()[:, c, : model.p] = q
        self.relinearizations += 1
        self._std_memo.pop(c, None)

    def save(self, c: int) -> tuple:
        """Candidate c's filter state, for :meth:`restore`."""
        return (self.lin[c].copy(), self.info[c].copy(), self.grad[c].copy(), self.chi0[c],
                self.q.view()[:, c].copy())

    def restore(self, c: int, saved: tuple) -> None:
        """Put back candidate c's filter state from :meth:`save`."""
        self.lin[c], self.info[c], self.grad[c], self.chi0[c], qs = saved
        self.q.view()[:, c] = qs
        self._std_memo.pop(c, None)
