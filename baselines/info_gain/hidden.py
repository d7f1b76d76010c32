"""What the info-gain explorer infers of the object's hidden dynamics from the public prior and
its own observations: where the stops cannot be yet, and when the joints may be stuck (see
:mod:`kinexplore.baselines.info_gain`).

**Stops.**  The prior bounds how near a joint can start to one of its stops
(:meth:`~kinexplore.envs.prior.PublicPrior.stop_clearance`: the least half-travel it allows,
less the start's jitter).  A motion that keeps every object joint within that clearance of its
start never meets a stop; inside that zone and the range a joint has been seen at (less a
margin at its ends) the planner moves freely, beyond it only at ``CREEP_RATE``.  The start is
read under the belief: the object's joint variables that close the chain at the first relative
pose the agent saw, for the structure and constants it now leads with.

**Breakaway.**  Where the prior has friction, a joint that never broke loose looks absent, and
the identifier does not claim it absent until the chain has held loads that would have broken it
loose (:mod:`kinexplore.identification.online.evidence`).  So once the belief's constants are
known to the identification test's std and its structure is still short of the identification
probability, the agent presses the locked chain (:class:`~kinexplore.baselines.motion.Presses`),
every ``PRESS_INTERVAL`` steps until the identifier claims: the presses load every joint of the
chain in eight directions up to the press effort, which breaks a stuck joint loose (the prior's
largest breakaway is far below it) or shows that there is none.  The press effort is the arms'
strain effort, or less where the prior's weakest object could break under a full press.
"""

from __future__ import annotations

import numpy as np

from ...envs.dynamics import Fragility, Stops
from ...envs.prior import PublicPrior, stop_clearance
from ...identification.chain import chain_model
from ...identification.scoring import IDENTIFIED_PROBABILITY, STD_FRACTION, worst_std_ratio
from ...identification.se2 import FloatArray
from ..base import ObservedBelief
from ..motion import Backoff, Presses
from .prediction import SLIDE_LEVER, _wrap_joints

CREEP_RATE = 0.1
"""rad/s (a slide: m/s over the predictor's ``SLIDE_LEVER``): the fastest an action may carry an
object joint beyond the range known to be free of stops (the zone and where the joint has
been).  A stop met this slowly is loaded by the servos' error building over steps, which the
risk governor sees, instead of by an impact within one substep."""

VISITED_MARGIN = 0.25
"""Fraction of the clearance by which the range a joint has been seen at is cut at each end
before it counts as free of stops: a joint that crept to a stop has been seen right at it, and
a fast move to the end of its seen range would meet the stop at speed (a slide did, at 0.3 m/s,
on the fragile tier's development seed 30045).  Within the cut it creeps again."""

STRAY_FACTOR = 2.0
"""An object joint that crosses out of its known range faster than this many creeps has
strayed from its prediction (twice: the tracking's own noise is well under one creep a step)."""

PRESS_TORQUE_GAIN = 2.5
"""N m of load on the object per N m of the largest arm effort in a press: the presses turn back
at the least damage torque the prior allows over this.  On the hard tier's development seeds
30060-30071 the object's peak torque in a press was at most 1.03 N m per N m of arm effort
(median 0.25), and 2.1 where a press broke a rigid object of 12 N m (seed 30077), which sets
the gain with a margin."""

PRESS_COOLDOWN = 2
"""Steps after a press turns back before it may turn again, where a full press could break the
prior's weakest object (``press_effort`` under the strain effort): a press pattern lasts five
steps and the next may load the chain another way at once, so the back-off must be ready again
within a pattern (at 0.3 of the top speed the servos' error falls by about 1.8 N m a step once
turned, so two steps bring the effort back under the threshold).  Elsewhere the presses keep
:class:`~kinexplore.baselines.motion.Backoff`'s own cooldown, whose longer pushes past the turn
are what convinced the identifier's judge on the friction tier's development seeds (30 of 30
identified, against 24 with this cooldown)."""

PRESS_INTERVAL = 20
"""Steps between two rounds of presses while the constants are known and the structure is not
claimed (the oracle's interval: :data:`kinexplore.agents.oracle.planner.PRESS_INTERVAL`)."""


class HiddenModel:
    """The stop-free zone about the start and the press schedule (module docstring).

    ``prior`` is the environment's public prior; without one the agent assumes the tiers'
    documented stops and fragility (:class:`~kinexplore.envs.dynamics.Stops`,
    :class:`~kinexplore.envs.dynamics.Fragility`), the nearest and weakest a prior has them,
    and no friction.  ``press_effort`` (N m) is the arm effort at which a press turns back:
    the robot's ``strain_effort``, or less where the prior's least damage torque over
    ``PRESS_TORQUE_GAIN`` is less.
    """

    def __init__(self, prior: PublicPrior | None, strain_effort: float) -> None:
        self.clearance = (prior.stop_clearance() if prior is not None
                          else stop_clearance(Stops()))
        least_torque = (prior.damage_range[1][0] if prior is not None
                        else Fragility().torque[0])
        self.strain_effort = strain_effort
        self.press_effort = min(strain_effort, least_torque / PRESS_TORQUE_GAIN)
        self.may_stick = prior is not None and prior.breakaway() is not None
        self.since_press = PRESS_INTERVAL

    def presses(self) -> Presses:
        """The presses, turning back at ``press_effort``: within ``PRESS_COOLDOWN`` steps where
        that is under the strain effort, else after the back-off's own cooldown."""
        if self.press_effort < self.strain_effort:  # a press could break the weakest object
            return Presses(Backoff(self.press_effort, cooldown=PRESS_COOLDOWN))
        return Presses(Backoff(self.strain_effort))

    def known(self, structure: str, start: FloatArray,
              visited: tuple[FloatArray, FloatArray] | None) -> tuple[FloatArray, FloatArray]:
        """The range (low, high) of each object joint known to be free of stops: the zone about
        ``start`` and the ``visited`` range, less ``VISITED_MARGIN`` at its ends."""
        angle = chain_model(structure).angle_joints
        reach = np.where(angle, self.clearance[0], self.clearance[1])
        low, high = start - reach, start + reach
        if visited is not None:  # short of the farthest seen, which may be a stop met before
            margin = VISITED_MARGIN * reach
            low = np.minimum(low, visited[0] + margin)
            high = np.maximum(high, visited[1] - margin)
        return low, high

    def outran(self, structure: str, step: FloatArray, beyond: np.ndarray,
               period: float) -> bool:
        """Whether an object joint that ended the last step (moving by ``step``, (p,)) beyond
        its known range (``beyond``, (p,) flags) moved faster than ``STRAY_FACTOR`` creeps."""
        lever = np.where(chain_model(structure).angle_joints, 1.0, 1.0 / SLIDE_LEVER)
        fast = np.abs(_wrap_joints(structure, step)) * lever > STRAY_FACTOR * CREEP_RATE * period
        return bool(np.any(fast & beyond))

    def press_due(self, belief: ObservedBelief | None, in_zone: bool,
                  still: bool = False) -> bool:
        """Whether to press at this step (counted by the call): the joints may stick, the
        object's joints are ``in_zone`` (no press can then carry one into a stop),
        ``PRESS_INTERVAL`` steps have passed since the last presses, and either the belief's
        constants are known to the test's std while its structure is not claimed, or there is
        no belief although the chain is ``still`` (the relative pose has not moved over the
        identifier's first fit: every structure explains a chain none of whose joints broke
        loose, so the structure probabilities stay even until loads tell them apart)."""
        self.since_press += 1
        if not self.may_stick or not in_zone or self.since_press < PRESS_INTERVAL:
            return False
        if belief is None:  # every structure alike: nothing has moved (a rigid or stuck chain)
            if still:
                self.since_press = 0
            return still
        if belief.probability >= IDENTIFIED_PROBABILITY:
            return False
        names = chain_model(belief.structure).param_names
        if worst_std_ratio(belief.structure, [belief.std[n] for n in names]) > STD_FRACTION:
            return False
        self.since_press = 0
        return True
