"""The online identifier: the filter bank (:mod:`.bank`), its restarts (:mod:`.restarts`) and
the check before a claim (:mod:`.claim`), driven one pose sample at a time."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ...constants import PARAM_SLOTS
from ..scoring import is_confident
from ..se2 import FloatArray
from . import kernels
from .bank import FilterBank
from .claim import CONFIRM_GROWTH, Posterior, check_rivals, reported_std
from .evidence import BreakawayPrior, JointLoads
from .restarts import Restarts
from .samples import MIN_JOINT_MOTION, MIN_MOTION, MIN_SAMPLES, moved


class OnlineIdentifier:
    """Posterior over ``candidates`` and their constants, updated with :meth:`add` per pose.

    Parameters
    ----------
    candidates : structures to select among (``""`` rigid, ``"R"``, ``"P"``, ``"RR"``, ...).
    noise : (position m, angle rad) std of one relative-pose sample.
    min_motion : see :data:`~.samples.MIN_MOTION`.
    model_error : (length m, angle rad) std of the error a fit keeps however many samples it
        has, added in quadrature to every reported std (:func:`~.claim.reported_std`); the
        environments pass their simulator's
        (:data:`~kinexplore.envs.linkage_env.MODEL_ERROR`).
    breakaway : the public prior on the joints' breakaway loads where joints may stick (None:
        they never do).  With it, a joint that was never loaded past its breakaway is not
        taken for absent: a richer candidate keeps the chance that its extra joint held
        (:mod:`~.evidence`), from the loads :meth:`add` is given.
    """

    def __init__(self, candidates: tuple[str, ...], noise: tuple[float, float],
                 min_motion: float = MIN_MOTION,
                 model_error: tuple[float, float] = (0.0, 0.0),
                 breakaway: BreakawayPrior | None = None) -> None:
        if not candidates:
            raise ValueError("the online identifier needs at least one candidate structure")
        if not (noise[0] > 0 and noise[1] > 0):
            raise ValueError(f"pose noise must be positive, got {noise}")
        if not (model_error[0] >= 0 and model_error[1] >= 0):
            raise ValueError(f"model error must be non-negative, got {model_error}")
        self.candidates = tuple(candidates)
        self.noise = (float(noise[0]), float(noise[1]))
        self.min_motion = float(min_motion)
        self.model_error = (float(model_error[0]), float(model_error[1]))
        whiten = 1.0 / np.array([self.noise[0], self.noise[0], self.noise[1]])
        self._diag_whiten = np.diag(whiten)
        self._bank = FilterBank(self.candidates, whiten)
        self._restarts = Restarts(self._bank)
        self._loads = JointLoads(self.candidates, breakaway) if breakaway else None
        self.reset()

    # -- state --------------------------------------------------------------------------------

    def reset(self, guess: dict[str, float] | None = None) -> None:
        """Forget every sample.  ``guess`` (constants by name, e.g. a coarse vision reading of
        every slot) is where each candidate's first fit starts instead of the blind guess."""
        n = len(self.candidates)
        self._bank.reset(guess)
        self._restarts.reset()
        if self._loads is not None:
            self._loads.reset()
        self._solved: tuple[FloatArray, FloatArray] | None = None
        self._last_joints: FloatArray | None = None
        self._started = False
        self._settled = False
        self._confirmed = 0  # samples at the last check of every rival
        self._probs = np.full(n, 1.0 / n)
        self._top: int | None = None
        self._x = self._std = np.zeros(0)
        self._residual = 0.0
        self._posterior: Posterior | None = Posterior({s: 1.0 / n for s in self.candidates})

    @property
    def n_samples(self) -> int:
        return self._bank.n_samples

    @property
    def relinearizations(self) -> int:
        """Batch relinearizations of any candidate since the last reset."""
        return self._bank.relinearizations

    def samples(self) -> FloatArray:
        """Every kept sample, (l, 3)."""
        return self._bank.samples()

    # -- updates ------------------------------------------------------------------------------

    def add(self, z: ArrayLike, joints: ArrayLike | None = None,
            covariance: ArrayLike | None = None,
            load: tuple[FloatArray, float] | None = None) -> bool:
        """Take one relative pose z (x m, y m, phi rad); True if it was kept and the posterior
        updated.

        A pose is kept when the chain moved since the last kept one: judged on the arms'
        measured ``joints`` (rad) when given -- a rigid object moves the arms but not z, and
        its still poses are its evidence -- else on z itself (see
        :data:`~.samples.MIN_MOTION`).  ``covariance`` (3, 3) is this pose's noise covariance
        (m^2, rad^2), for example the encoder noise carried through the arms' kinematics;
        without it the identifier's ``noise`` is used, uncorrelated.  ``load``, given only
        while the arms move steadily, is the generalized force dual to z that the arms' efforts
        read (force N on arm 2's end effector in arm 1's axes, moment N m about it) with the
        std (N, N m) bounding its noise: evidence against joints that did not give
        (:class:`~.evidence.JointLoads`; ignored without a ``breakaway`` prior).
        """
        bank = self._bank
        z = np.ascontiguousarray(z, dtype=float).reshape(3)
        if not np.all(np.isfinite(z)):
            raise ValueError(f"relative pose must be finite, got {z}")
        if joints is not None:
            joints = np.asarray(joints, dtype=float).reshape(-1)
        keep = self._keeps(z, joints)
        if self._loads is not None and load is not None:
            self._loads.add(z, *load)
            if not keep and self._solved is not None:
                self._publish(*self._solved)  # the same fit, weighed anew
        if not keep:
            return False
        if joints is not None:
            self._last_joints = joints
        if covariance is None:
            whitening = self._diag_whiten
        else:
            whitening = kernels.whitening(np.asarray(covariance, dtype=float).reshape(3, 3))
        bank.keep(z, whitening)
        if not self._started:
            if bank.n_samples >= MIN_SAMPLES:
                self._start()
            return self._started
        bank.update(z)
        step, chi2 = bank.solve()
        poor = self._restarts.poor_fit(chi2)
        if self._restarts.scheduled() or poor:
            self._restarts.restart_stuck(every=poor)
            step, chi2 = bank.solve()
        self._publish(step, chi2)
        return True

    def _keeps(self, z: FloatArray, joints: FloatArray | None) -> bool:
        """Whether pose z (with the arms' ``joints``, if given) moved enough to be kept."""
        if joints is not None:
            return self._last_joints is None or float(
                np.max(np.abs(joints - self._last_joints))) > MIN_JOINT_MOTION
        bank = self._bank
        return not bank.n_samples or moved(z, bank.samples()[-1], self.min_motion)

    def _start(self) -> None:
        """First fit of every candidate on the samples so far: from the blind (algebraic)
        guess, or the vision reading, by Gauss-Newton."""
        bank = self._bank
        z = bank.samples()
        for c in range(len(self.candidates)):
            bank.relinearize(c, bank.first_guess(c, z), fresh=True)
        self._started = True
        bank.settle(range(len(self.candidates)), *bank.solve())
        self._publish(*bank.solve())

    def _publish(self, step: FloatArray, chi2: FloatArray) -> None:
        """Relinearize candidates whose estimate moved away from their linearization points
        (``step`` and ``chi2`` of the bank's solve), then form the posterior."""
        bank = self._bank
        step, chi2 = bank.refresh(step, chi2)
        # The leading candidate is what the posterior reports: it is always iterated to where
        # its estimate and linearization point agree (a Gauss-Newton solve of Method II).
        step, chi2, self._settled = bank.settle([bank.leader(chi2)], step, chi2)
        leader = self._form_posterior(step, chi2)
        top = bank.layout.models[leader].structure
        # Only the best fit may be claimed (a candidate that leads as "there, but stuck" may not).
        claims = (self._settled and leader == bank.leader(chi2)
                  and is_confident(float(self._probs[leader]), top, self._std))
        if claims and self.n_samples >= CONFIRM_GROWTH * self._confirmed:
            self._confirmed = self.n_samples
            step, chi2, self._settled = check_rivals(bank, self._restarts, step, chi2)
            self._form_posterior(step, chi2)
        # Only a posterior whose rivals were checked at this very sample may be confident, and
        # only for the best fit.
        self._settled = (self._settled and self._confirmed == self.n_samples
                         and self._top == bank.leader(chi2))
        self._solved = (step, chi2)

    # -- the posterior ------------------------------------------------------------------------

    def _form_posterior(self, step: FloatArray, chi2: FloatArray) -> int:
        """Form the top structure's estimate, std and the probabilities; return the top."""
        bank = self._bank
        lay = bank.layout
        n_eq = 3 * self.n_samples
        bic = bank.bic(chi2)
        weights = np.exp(-0.5 * (bic - bic.min()))
        self._probs = weights / weights.sum()
        top = int(np.argmax(self._probs))
        x = self._estimate(top, step)
        if self._loads is not None:  # a richer candidate may hold the lead as "there, but stuck"
            self._probs = self._loads.reweigh(self._probs, top, x)
            best, top = top, int(np.argmax(self._probs))
            x = x if top == best else self._estimate(top, step)
        model = lay.models[top]
        floor = np.where(model.angle_params, self.model_error[1], self.model_error[0])
        dof = n_eq - model.n_params - model.p * self.n_samples
        std = reported_std(bank.constant_std(top), float(chi2[top]), dof, floor)
        self._top = top
        self._x = x
        self._std = std
        self._residual = self.noise[0] * math.sqrt(float(chi2[top]) / n_eq)
        self._posterior = None
        return top

    def _estimate(self, c: int, step: FloatArray) -> FloatArray:
        """Candidate c's constants (canonical form) at its linearization point plus ``step``."""
        lay = self._bank.layout
        x = (self._bank.lin[c] + step[c])[lay.param_slots[c]]
        return lay.models[c].canonical(x)[0] if lay.models[c].n_params else x

    @property
    def posterior(self) -> Posterior:
        """The current :class:`~.claim.Posterior` (built on demand from the latest update)."""
        if self._posterior is None:
            if self._top is None:  # pragma: no cover - reset() publishes the uninformed one
                raise RuntimeError("no posterior has been formed")
            model = self._bank.layout.models[self._top]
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
        where = self._bank.layout.obs_slots[self._top]
        est[where] = self._x
        std[where] = self._std
        return self._probs, est, std, self._residual
