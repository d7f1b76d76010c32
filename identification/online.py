"""The online identifier: a posterior over candidate structures and their constants, updated
from every pose sample at every step.

One bank of information filters, one per candidate structure, all written in one padded form
of the chain (:mod:`.padded`): the seven symbols theta0, a0, theta1, a1, theta2, a2, theta3,
where a structure with fewer joints fixes its trailing symbols to zero.  Every candidate is thus
evaluated in the same vectorized pass, whatever its joints.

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

A candidate whose fit may be stuck in a local minimum is restarted: fitted afresh by
Levenberg-Marquardt on a thinned subset, from the library's blind guess and from random starts,
keeping the better of the old and the new fit; every suspect candidate and every start is one
chain of a single batched solve (:func:`~.padded.fit_padded`).  Which
candidates are suspect: at a few sample counts, the more flexible rivals that fit worse than the
leader; whenever the leader itself fits worse than the noise explains or leaves a constant
undetermined, every rival that fits worse (and the leader); and before every claim of an
identification, every rival that fits worse, again after any restart that changes the leader.
A wrong structure is then claimed only if the true one stays stuck through all of these.

Structure probabilities come from the Bayesian information criterion with the known noise,
chi^2 + (k + p l) ln(3 l), as in :func:`~kinexplore.identification.select_structure`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..constants import PARAM_SLOTS
from .api import random_start
from .block_solver import batched_inverse
from .chain import CONST, FIXED, ChainModel, chain_model
from .initial import blind_guess, initial_joints
from .padded import PAD, SYMBOLS, PaddedChains, fit_padded, padded_evaluate
from .scoring import ANGLE_LEVER, POSITION_TOLERANCE, PRIOR_STD, is_confident
from .se2 import FloatArray, wrap_angle

__all__ = ["SYMBOLS", "OnlineIdentifier", "PoseSamples", "Posterior", "moved"]

MIN_SAMPLES = 12
"""Samples before the first fit: fewer cannot tell a two-joint chain's 5 constants and 2
joint variables per sample (3 l > 5 + 2 l needs l > 5) with any margin."""

MIN_MOTION = 5e-4
"""A sample is kept only if the pose moved this much since the last kept one (m; angles
through the angle lever): five times the pose noise of the default encoders, so a still chain
adds no samples, only cost."""

EARLY_RELINEARIZE_FACTOR = 10.0
"""While a candidate's constants are still uncertain beyond their tolerances, it is
relinearized only when its estimate moved this many times ``RELINEARIZE_STEP`` (1 cm): the
linearization error then stays far below the estimate's own uncertainty."""

MIN_JOINT_MOTION = 1e-3
"""A sample is kept only if some arm joint moved this much (rad) since the last kept one: ten
times the default encoder noise."""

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

CONFIRM_GROWTH = 1.1
"""After a check of every rival that did not confirm the leader, the next check waits until
the samples have grown by this factor."""

MAX_LEADER_ITERATIONS = 5
"""Relinearizations of the leading candidate per sample at most; one or two suffice once it
has settled, the rest are for the first samples."""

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

FRESH_JOINT_ITERATIONS = 3
"""Gauss-Newton steps on every sample's joint variables when a candidate is linearized at a new
point: from the closed-form first values (:func:`~.initial.initial_joints`, exact for noiseless
poses) they converge quadratically, to far below the noise after two or three."""

RIDGE = 1e-12
"""Relative ridge (dimensionless) that keeps a sample's joint-variable block invertible when a
candidate's fit makes two of its joints move alike."""

_PAD = PAD
_SLOT_OF = {name: SYMBOLS.index(name) for name in SYMBOLS}


@dataclass
class Posterior:
    """The identifier's state of knowledge (SI units).

    ``probabilities`` maps every candidate to its posterior probability; ``structure`` is the
    top one (None before the first fit), ``estimate`` and ``std`` its constants by name
    (canonical form), ``residual`` the RMS pose residual of its fit (m, angles through the
    angle lever), ``n_samples`` the samples behind it; ``settled`` says whether the top
    structure's estimate agrees with the point its uncertainty was computed at (within
    :data:`RELINEARIZE_STEP`), without which it is never confident.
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


class _Layout:
    """Where each candidate's constants, joint variables and fixed symbols sit in the padded
    form."""

    def __init__(self, candidates: tuple[str, ...]) -> None:
        n = len(candidates)
        self.models = [chain_model(s) for s in candidates]
        self.const = np.zeros((n, _PAD), dtype=bool)
        self.fixed = np.zeros((n, _PAD))
        self.var_slot = np.zeros((n, 2), dtype=int)  # padded slot of joint variable j
        self.has_var = np.zeros((n, 2), dtype=bool)
        self.param_slots: list[np.ndarray] = []  # padded slot of each constant, model order
        self.obs_slots: list[np.ndarray] = []  # PARAM_SLOTS index of each constant
        self.n_params = np.array([m.n_params for m in self.models])
        self.p = np.array([m.p for m in self.models])
        for c, model in enumerate(self.models):
            for symbol in model.symbols:
                slot = _SLOT_OF[symbol.name]
                if symbol.role == CONST:
                    self.const[c, slot] = True
                elif symbol.role == FIXED:
                    self.fixed[c, slot] = symbol.fixed_value
            for j, name in enumerate(model.joint_names):
                self.var_slot[c, j] = _SLOT_OF[name]
                self.has_var[c, j] = True
            self.param_slots.append(np.array([_SLOT_OF[n] for n in model.param_names], int))
            self.obs_slots.append(np.array([PARAM_SLOTS.index(n) for n in model.param_names],
                                           int))
        self.chains = PaddedChains(self.const, self.var_slot, self.has_var)
        self.missing_var = self.chains.absent  # keeps B^T B regular where a joint is absent
        self.eye3 = np.eye(3)
        self.eye2 = np.eye(2)
        self.revolute = self.chains.revolute  # angle joint variables
        self.lever = np.where(np.arange(_PAD) % 2 == 0, ANGLE_LEVER, 1.0)
        self.angle = np.zeros(_PAD, dtype=bool)
        self.angle[0::2] = True
        # Prior precision in natural units: lengths at PRIOR_STD, angles at PRIOR_STD through
        # the lever; slots that are no constant get 1 so that the padded matrix stays regular.
        prior = np.where(self.angle, (ANGLE_LEVER / PRIOR_STD) ** 2, PRIOR_STD**-2)
        self.prior = np.where(self.const, prior[None, :], 1.0)
        self.prior_matrix = self.prior[:, :, None] * np.eye(_PAD)  # (n, 7, 7)
        rows = np.repeat(np.arange(n)[:, None], 2, axis=1)
        self.var_index = (rows[self.has_var], self.var_slot[self.has_var])  # joint slots
        self.param_grid = [np.ix_(sl, sl) for sl in self.param_slots]


class OnlineIdentifier:
    """Posterior over ``candidates`` and their constants, updated with :meth:`add` per pose.

    Parameters
    ----------
    candidates : structures to select among (``""`` rigid, ``"R"``, ``"P"``, ``"RR"``, ...).
    noise : (position m, angle rad) std of one relative-pose sample.
    min_motion : see :data:`MIN_MOTION`.
    """

    def __init__(self, candidates: tuple[str, ...], noise: tuple[float, float],
                 min_motion: float = MIN_MOTION) -> None:
        if not candidates:
            raise ValueError("the online identifier needs at least one candidate structure")
        if not (noise[0] > 0 and noise[1] > 0):
            raise ValueError(f"pose noise must be positive, got {noise}")
        self.candidates = tuple(candidates)
        self.noise = (float(noise[0]), float(noise[1]))
        self.min_motion = float(min_motion)
        self._layout = _Layout(self.candidates)
        self._whiten = 1.0 / np.array([self.noise[0], self.noise[0], self.noise[1]])
        self._diag_whiten = np.diag(self._whiten)
        self.reset()

    # -- state --------------------------------------------------------------------------------

    def reset(self, guess: dict[str, float] | None = None) -> None:
        """Forget every sample.  ``guess`` (constants by name, e.g. a coarse vision reading of
        every slot) is where each candidate's first fit starts instead of the blind guess."""
        n = len(self.candidates)
        self._guess = dict(guess) if guess else None
        self._last_joints: FloatArray | None = None
        self._z = _Rows((3,))  # the kept samples
        self._w = _Rows((3, 3))  # per sample: the whitening matrix L^-1, covariance L L^T
        self._q = _Rows((n, 2))  # per sample: every candidate's joint variables
        self._lin = np.zeros((n, _PAD))
        self._info = np.zeros((n, _PAD, _PAD))
        self._grad = np.zeros((n, _PAD))
        self._chi0 = np.zeros(n)
        self._lin_samples = np.zeros(n)
        self._started = False
        self._settled = False
        self._confirmed = 0  # samples at the last check of every rival
        self._restart_at = 2.0 * MIN_SAMPLES
        self._restarted = np.zeros(n)  # samples at each candidate's last restart
        self.relinearizations = 0
        self._probs = np.full(n, 1.0 / n)
        self._top: int | None = None
        self._x = self._std = np.zeros(0)
        self._residual = 0.0
        self._posterior: Posterior | None = Posterior({s: 1.0 / n for s in self.candidates})

    @property
    def n_samples(self) -> int:
        return len(self._z)

    def samples(self) -> FloatArray:
        """Every kept sample, (l, 3)."""
        return self._z.view()

    # -- updates ------------------------------------------------------------------------------

    def add(self, z: ArrayLike, joints: ArrayLike | None = None,
            covariance: ArrayLike | None = None) -> bool:
        """Take one relative pose z (x m, y m, phi rad); True if it was kept and the posterior
        updated.

        A pose is kept when the chain moved since the last kept one: judged on the arms'
        measured ``joints`` (rad) when given -- a rigid object moves the arms but not z, and
        its still poses are its evidence -- else on z itself (see :data:`MIN_MOTION`).
        ``covariance`` (3, 3) is this pose's noise covariance (m^2, rad^2), for example the
        encoder noise carried through the arms' kinematics; without it the identifier's
        ``noise`` is used, uncorrelated.
        """
        z = np.asarray(z, dtype=float).reshape(3)
        if not np.all(np.isfinite(z)):
            raise ValueError(f"relative pose must be finite, got {z}")
        if joints is not None:
            joints = np.asarray(joints, dtype=float).reshape(-1)
            if self._last_joints is not None and float(
                    np.max(np.abs(joints - self._last_joints))) <= MIN_JOINT_MOTION:
                return False
            self._last_joints = joints
        elif len(self._z) and not moved(z, self._z.view()[-1], self.min_motion):
            return False
        self._z.append(z)
        if covariance is None:
            self._w.append(self._diag_whiten)
        else:
            cov = np.asarray(covariance, dtype=float).reshape(3, 3)
            self._w.append(np.linalg.inv(np.linalg.cholesky(cov)))
        if not self._started:
            if len(self._z) >= MIN_SAMPLES:
                self._start()
            return self._started
        self._update(z)
        step, chi2 = self._solve()
        poor = self._poor_fit(chi2)
        due = len(self._z) >= self._restart_at
        if due or poor:
            if due:
                self._restart_at *= RESTART_SCHEDULE
            self._restart_stuck(every=poor)
            step, chi2 = self._solve()
        self._publish(step, chi2)
        return True

    def _update(self, z: FloatArray) -> None:
        lay = self._layout
        qs = self._q.view()
        last = qs[-1]
        prev = qs[-2] if len(qs) >= 2 else last
        q = (2.0 * last - prev) * lay.has_var
        values = self._lin.copy()
        values[lay.var_index] = q[lay.has_var]
        z_hat, d = padded_evaluate(values)
        r = z[None, :] - z_hat
        r[:, 2] = (r[:, 2] + math.pi) % (2 * math.pi) - math.pi
        w = self._w.view()[-1]
        r = r @ w.T
        d = w @ d
        b = np.take_along_axis(d, lay.var_slot[:, None, :], axis=2) * lay.has_var[:, None, :]
        bt = b.transpose(0, 2, 1)
        btb = bt @ b
        ridge = RIDGE * (np.trace(btb, axis1=1, axis2=2) + RIDGE)[:, None, None] * lay.eye2
        inv = np.linalg.inv(btb + lay.missing_var + ridge)  # (n, 2, 2)
        bt_r = (bt @ r[..., None])[..., 0]
        q = q + (inv @ bt_r[..., None])[..., 0]
        self._q.append(np.where(lay.revolute, (q + math.pi) % (2 * math.pi) - math.pi, q))
        proj = lay.eye3 - b @ inv @ bt  # I - B (B^T B)^-1 B^T
        a = d * lay.const[:, None, :]
        pa = proj @ a
        pr = (proj @ r[..., None])[..., 0]
        self._info += a.transpose(0, 2, 1) @ pa
        self._grad += (pa.transpose(0, 2, 1) @ r[..., None])[..., 0]
        self._chi0 += np.sum(r * pr, axis=1)

    def _solve(self) -> tuple[FloatArray, FloatArray]:
        """Steps from the linearization points (n, 7) and the linearized chi-squares (n,)."""
        lay = self._layout
        h = self._info + lay.prior_matrix
        step = np.asarray(np.linalg.solve(h, self._grad[..., None])[..., 0] * lay.const, float)
        chi2 = (self._chi0 - 2.0 * np.einsum("ci,ci->c", self._grad, step)
                + np.einsum("ci,cij,cj->c", step, self._info, step))
        return step, np.asarray(np.maximum(chi2, 0.0), dtype=float)

    def _publish(self, step: FloatArray, chi2: FloatArray) -> None:
        """Relinearize candidates whose estimate moved away from their linearization points
        (``step`` and ``chi2`` of :meth:`_solve`), then form the posterior."""
        due = self.n_samples >= RELINEARIZE_GROWTH * self._lin_samples
        far = np.flatnonzero((self._distances(step) > RELINEARIZE_STEP) & due)
        for c in far:
            self._relinearize(int(c), self._lin[c] + step[c])
        if far.size:
            step, chi2 = self._solve()
        # The leading candidate is what the posterior reports: it is always iterated to where
        # its estimate and linearization point agree (a Gauss-Newton solve of Method II).
        step, chi2 = self._settle([self._leader(chi2)], step, chi2)
        leader = self._form_posterior(step, chi2)
        top = self._layout.models[leader].structure
        claims = self._settled and is_confident(float(self._probs[leader]), top, self._std)
        if claims and self.n_samples >= CONFIRM_GROWTH * self._confirmed:
            # Before the posterior may claim an identification every rival is brought up to
            # date too: a rival linearized long ago has an overstated chi-square.
            self._confirmed = self.n_samples
            step, chi2 = self._settle(range(len(self.candidates)), step, chi2)
            # A restart may hand the lead to another candidate; the old leader is then a
            # rival that may itself be stuck, so rivals are checked until the leader stays.
            for _ in self.candidates:
                before = self._leader(chi2)
                self._restart_stuck(every=True, force=True)
                step, chi2 = self._solve()
                step, chi2 = self._settle([self._leader(chi2)], step, chi2)
                if self._leader(chi2) == before:
                    break
            self._form_posterior(step, chi2)
        # Only a posterior whose rivals were checked at this very sample may be confident.
        self._settled = self._settled and self._confirmed == self.n_samples

    def _settle(self, which: Iterable[int], step: FloatArray,
                chi2: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Relinearize each candidate in ``which`` until its estimate and linearization point
        agree (at most ``MAX_LEADER_ITERATIONS`` times); rivals with a poor fit are restarted."""
        for c in which:
            for _ in range(MAX_LEADER_ITERATIONS):
                if not self._needs_relinearizing(c, step):
                    break
                self._relinearize(c, self._lin[c] + step[c])
                step, chi2 = self._solve()
        top = self._leader(chi2)
        self._settled = bool(self._distances(step)[top] <= RELINEARIZE_STEP)
        return step, chi2

    def _needs_relinearizing(self, c: int, step: FloatArray) -> bool:
        """Whether candidate c's estimate is far enough from its linearization point to
        matter: beyond ``RELINEARIZE_STEP`` once its constants are known to within their
        tolerances (where a confident identification is near), beyond ten times that before."""
        distance = self._distances(step)[c]
        if distance <= RELINEARIZE_STEP:
            return False
        if distance > EARLY_RELINEARIZE_FACTOR * RELINEARIZE_STEP:
            return True
        slots = self._layout.param_slots[c]
        std = self._constant_std(c)
        if not len(slots) or not np.all(np.isfinite(std)):
            return True
        return bool(np.max(std * self._layout.lever[slots]) <= POSITION_TOLERANCE)

    def _constant_std(self, c: int) -> FloatArray:
        """Standard deviations of candidate c's constants (its ``param_names`` order) from
        its information and the prior; inf where the matrix cannot be inverted."""
        lay = self._layout
        slots = lay.param_slots[c]
        h = self._info[c][lay.param_grid[c]] + np.diag(lay.prior[c][slots])
        try:
            return np.sqrt(np.clip(np.diag(np.linalg.inv(h)), 0.0, None))
        except np.linalg.LinAlgError:
            return np.full(len(slots), np.inf)

    def _distances(self, step: FloatArray) -> FloatArray:
        """How far each candidate's estimate is from its linearization point (m, angles
        through the angle lever)."""
        return np.max(np.abs(step) * self._layout.lever, axis=1)

    def _bic(self, chi2: FloatArray) -> FloatArray:
        lay = self._layout
        n = self.n_samples
        return chi2 + (lay.n_params + lay.p * n) * math.log(3 * n)

    def _leader(self, chi2: FloatArray) -> int:
        return int(np.argmin(self._bic(chi2)))

    # -- batch parts --------------------------------------------------------------------------

    def _start(self) -> None:
        """First fit of every candidate on the samples so far: from the blind (algebraic)
        guess, or the vision reading, by Gauss-Newton; stuck ones then get Levenberg-Marquardt.
        """
        z = self.samples()
        for c in range(len(self.candidates)):
            self._relinearize(c, self._first_guess(c, z), fresh=True)
        self._started = True
        self._settle(range(len(self.candidates)), *self._solve())
        self._publish(*self._solve())

    def _first_guess(self, c: int, z: FloatArray) -> FloatArray:
        """Padded symbol values of candidate c's first guess."""
        lay = self._layout
        model = lay.models[c]
        values = lay.fixed[c].copy()
        if self._guess is not None:
            x = np.array([self._guess.get(n, 0.0) for n in model.param_names])
        else:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                x = blind_guess(model, z)
        if np.all(np.isfinite(x)):
            values[lay.param_slots[c]] = x
        return values

    def _stuck(self, chi2: FloatArray, every: bool = False) -> np.ndarray:
        """Candidates whose fit may be stuck: the leader if its chi-square is beyond what the
        noise explains (:func:`_chi2_bound`); others with a chi-square above the leader's by
        more than ``RESTART_SIGMAS`` of its spread and (unless ``every``) at least as many
        joints and constants as the leader.  A less flexible candidate may fit worse because
        it is wrong; a more flexible one that fits worse is in a local minimum.  Before a
        claim, or when nothing fits, ``every`` rival that fits worse is suspect: a wrong leader
        is confident only while the true structure sits in a local minimum, whatever its
        flexibility."""
        lay = self._layout
        top = self._leader(chi2)
        worse = chi2 > chi2[top] + RESTART_SIGMAS * _chi2_spread(self.n_samples)
        if chi2[top] > _chi2_bound(self.n_samples):  # the leader explains the poses poorly
            worse[top] = True
        if every:
            return np.flatnonzero(worse)
        flexible = (lay.p >= lay.p[top]) & (lay.n_params >= lay.n_params[top])
        return np.flatnonzero(flexible & worse)

    def _poor_fit(self, chi2: FloatArray) -> bool:
        """Whether the leading candidate is suspect, so that the true structure's fit may be
        stuck somewhere, whatever its flexibility: the leader explains the poses worse than the
        noise would (its chi-square beyond :func:`_chi2_bound`), or some of its constants are
        still at the prior's spread (``DEGENERATE_FRACTION`` of ``PRIOR_STD``) although it
        leads on enough samples -- a more flexible chain mimicking a simpler one, such as an RR
        chain with links metres long standing in for a slide.  ``chi2`` is :meth:`_solve`'s."""
        top = self._leader(chi2)
        if chi2[top] > _chi2_bound(self.n_samples):
            return True
        slots = self._layout.param_slots[top]
        if self.n_samples < 2 * MIN_SAMPLES or not len(slots):
            return False
        std = self._constant_std(top) * self._layout.lever[slots]
        return bool(np.max(std) > DEGENERATE_FRACTION * PRIOR_STD)

    def _restart_stuck(self, every: bool = False, force: bool = False) -> None:
        """Stuck candidates (see :meth:`_stuck`; ``every`` suspect rival if asked) are fitted
        again from the blind guess and random starts (:meth:`_refit`); the better of the two
        fits is kept.  Unless ``force``, a candidate is restarted at most once per
        ``RESTART_GROWTH`` growth of the samples."""
        _, chi2 = self._solve()
        suspects = [int(c) for c in self._stuck(chi2, every)
                    if force or self.n_samples >= RESTART_GROWTH * self._restarted[c]]
        if not suspects:
            return
        for c, values in zip(suspects, self._refit(suspects, self.samples()), strict=True):
            self._restarted[c] = self.n_samples
            before = float(chi2[c])
            saved = (self._lin[c].copy(), self._info[c].copy(), self._grad[c].copy(),
                     self._chi0[c], self._q.view()[:, c].copy())
            self._relinearize(c, values, fresh=True)
            self._settle([c], *self._solve())
            _, after = self._solve()
            if after[c] >= before:
                self._lin[c], self._info[c], self._grad[c], self._chi0[c], qs = saved
                self._q.view()[:, c] = qs

    def _refit(self, which: list[int], z: FloatArray) -> list[FloatArray]:
        """Padded symbol values of each candidate in ``which`` fitted afresh on a thinned subset
        of ``z``: Levenberg-Marquardt from its first guess and ``RESTART_STARTS`` random
        starts, all of them in one batched solve, keeping each candidate's lowest cost."""
        lay = self._layout
        thin = z
        if len(z) > RESTART_SAMPLES:
            thin = z[np.linspace(0, len(z) - 1, RESTART_SAMPLES).round().astype(int)]
        starts, joints, owner = [], [], []
        for c in which:
            model = lay.models[c]
            slots = lay.param_slots[c]
            rng = np.random.default_rng([c, len(z)])
            first = self._first_guess(c, thin)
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
        fit = fit_padded(lay.chains.take(rows), thin, self._whiten, np.array(starts),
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

    def _relinearize(self, c: int, values: FloatArray, fresh: bool = False) -> None:
        """Re-solve every sample's joint variables of candidate c at ``values`` and rebuild its
        information, gradient and chi-square there."""
        lay = self._layout
        model = lay.models[c]
        values = np.where(lay.const[c], values, lay.fixed[c])
        x = values[lay.param_slots[c]]
        z = self.samples()
        if model.p:
            if fresh or len(self._q) < len(z):
                with np.errstate(all="ignore"):
                    q = np.nan_to_num(initial_joints(model, x, z))
                for _ in range(FRESH_JOINT_ITERATIONS - 1):
                    q = self._newton_joints(model, x, q, z)
            else:
                q = self._q.view()[:, c, : model.p]
            q = self._newton_joints(model, x, q, z)
        else:
            q = np.zeros((len(z), 0))
        r, a, b = self._whitened(model, x, q, z)
        k = model.n_params
        info_x = np.einsum("iml,jml->ij", a, a)
        grad_x = np.einsum("iml,ml->i", a, r)
        chi0 = float(np.sum(r * r))
        if model.p:
            v_inv = batched_inverse(np.einsum("iml,jml->ijl", b, b))
            wb = np.einsum("kml,jml->kjl", a, b)  # A^T B per sample (k, p, l)
            wv = np.einsum("kil,ijl->kjl", wb, v_inv)
            gb = np.einsum("jml,ml->jl", b, r)
            info_x -= np.einsum("kjl,ijl->ki", wv, wb)
            grad_x -= np.einsum("kjl,jl->k", wv, gb)
            chi0 -= float(np.einsum("il,ijl,jl->", gb, v_inv, gb))
        slots = lay.param_slots[c]
        self._lin[c] = values
        self._info[c] = 0.0
        self._grad[c] = 0.0
        if k:
            self._info[c][np.ix_(slots, slots)] = info_x
            self._grad[c][slots] = grad_x
        self._chi0[c] = chi0
        self._lin_samples[c] = len(z)
        while len(self._q) < len(z):  # the first fit: make room for every sample's joints
            self._q.append(np.zeros((len(self.candidates), 2)))
        self._q.view()[:, c, : model.p] = q
        self.relinearizations += 1

    def _whitened(self, model: ChainModel, x: FloatArray, q: FloatArray,
                  z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Whitened residuals (3, l), dz/dx (k, 3, l) and dz/dq (p, 3, l) of every sample."""
        z_hat, a, b = model.evaluate_planes(x, np.ascontiguousarray(q.T))
        r = z.T - z_hat
        r[2] = wrap_angle(r[2])
        w = self._w.view()  # (l, 3, 3)
        return (np.einsum("lmn,nl->ml", w, r), np.einsum("lmn,knl->kml", w, a),
                np.einsum("lmn,knl->kml", w, b))

    def _newton_joints(self, model: ChainModel, x: FloatArray, q: FloatArray,
                       z: FloatArray) -> FloatArray:
        """One Gauss-Newton step on every sample's joint variables from ``q`` (l, p)."""
        r, _, b = self._whitened(model, x, q, z)
        v_inv = batched_inverse(np.einsum("iml,jml->ijl", b, b))
        gb = np.einsum("jml,ml->jl", b, r)
        return q + np.einsum("ijl,jl->il", v_inv, gb).T

    # -- the posterior ------------------------------------------------------------------------

    def _form_posterior(self, step: FloatArray, chi2: FloatArray) -> int:
        """Form the top structure's estimate, std and the probabilities; return the top."""
        lay = self._layout
        n_eq = 3 * self.n_samples
        bic = self._bic(chi2)
        weights = np.exp(-0.5 * (bic - bic.min()))
        self._probs = weights / weights.sum()
        top = int(np.argmax(self._probs))
        model = lay.models[top]
        slots = lay.param_slots[top]
        std = self._constant_std(top)
        x = (self._lin[top] + step[top])[slots]
        self._top = top
        self._x = model.canonical(x)[0] if model.n_params else x
        self._std = std
        self._residual = self.noise[0] * math.sqrt(float(chi2[top]) / n_eq)
        self._posterior = None
        return top

    @property
    def posterior(self) -> Posterior:
        """The current :class:`Posterior` (built on demand from the latest update)."""
        if self._posterior is None:
            if self._top is None:  # pragma: no cover - reset() publishes the uninformed one
                raise RuntimeError("no posterior has been formed")
            model = self._layout.models[self._top]
            self._posterior = Posterior(
                probabilities={s: float(p)
                               for s, p in zip(self.candidates, self._probs, strict=True)},
                structure=model.structure,
                estimate=dict(zip(model.param_names, map(float, self._x), strict=True)),
                std=dict(zip(model.param_names, map(float, self._std), strict=True)),
                residual=self._residual,
                n_samples=self.n_samples,
                settled=self._settled,
            )
        return self._posterior

    def slot_values(self) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """Arrays for an observation: probabilities (n_candidates,), the top structure's
        estimate and std in :data:`PARAM_SLOTS` order (7,) (0 where it has no such constant),
        and its residual (m).  Before the first fit: uniform, zeros, zeros, 0."""
        est = np.zeros(len(PARAM_SLOTS))
        std = np.zeros(len(PARAM_SLOTS))
        if self._top is None:
            return self._probs, est, std, 0.0
        where = self._layout.obs_slots[self._top]
        est[where] = self._x
        std[where] = self._std
        return self._probs, est, std, self._residual


def _chi2_spread(n_samples: int) -> float:
    """Standard deviation of a chi-square with 3 l degrees of freedom (l samples)."""
    return math.sqrt(2.0 * 3 * n_samples)


def _chi2_bound(n_samples: int) -> float:
    """A chi-square with 3 l degrees of freedom (l samples) exceeds this rarely: its mean plus
    ``RESTART_SIGMAS`` of its standard deviations."""
    return 3 * n_samples + RESTART_SIGMAS * _chi2_spread(n_samples)


class _Rows:
    """A growing array of rows of one shape (amortized O(1) append, views without copies)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self._data = np.zeros((64, *shape))
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def append(self, row: ArrayLike) -> None:
        if self._n == len(self._data):
            self._data = np.concatenate([self._data, np.zeros_like(self._data)])
        self._data[self._n] = row
        self._n += 1

    def view(self) -> FloatArray:
        return self._data[: self._n]


def moved(z: FloatArray, last: FloatArray, min_motion: float,
          angle_lever: float = ANGLE_LEVER) -> bool:
    """Whether pose z differs from ``last`` by more than ``min_motion`` (m; angles through
    ``angle_lever`` m/rad)."""
    d = math.hypot(z[0] - last[0], z[1] - last[1])
    dphi = abs((z[2] - last[2] + math.pi) % (2 * math.pi) - math.pi)
    return max(d, angle_lever * dphi) > min_motion


class PoseSamples:
    """Relative poses kept when they moved by ``min_motion`` (m, or rad times ``angle_lever``
    metres per radian) since the last kept one: what an agent keeps to design its moves."""

    def __init__(self, min_motion: float = MIN_MOTION, angle_lever: float = ANGLE_LEVER) -> None:
        self.min_motion = float(min_motion)
        self.angle_lever = float(angle_lever)
        self.samples: list[FloatArray] = []

    def __len__(self) -> int:
        return len(self.samples)

    def add(self, z: FloatArray) -> bool:
        """Keep ``z`` if it moved; True if kept."""
        z = np.asarray(z, dtype=float)
        if self.samples and not moved(z, self.samples[-1], self.min_motion, self.angle_lever):
            return False
        self.samples.append(z.copy())
        return True
