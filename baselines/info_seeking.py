"""The information-seeking explorer: compliant excitation, with the partition chosen by the
information each one is observed to bring.

**Compliant excitation.**  One primary joint (PAS) is driven back and forth and the other three
comply (zero torque).  With fewer primary joints than the chain's mobility the chain is
under-constrained -- section 3.2's "loose" case -- so the servos can never fight each other
through the object: the interaction force stays at the inertial level of the moving links,
however many joints the object hides.  The object's free joints swing through their range under
the arms' motion, which is the excitation identification needs, and the relative pose is
measured whatever moves, so the environment's identifier learns from every step.  No mobility
search is needed first: the found mobility is read from the belief once its structure is
settled (its joints plus one).

**Choosing the partition.**  Each one-joint partition leads for ``DWELL`` steps at a time.  Its
worth is the information it was seen to add: while the belief's structure holds, the gain in
precision (1 / std^2, in units of the tolerance) of the constant that is worst known, per step
-- the quantity the success test is about, and one that, unlike the std itself, does not shrink
merely because samples accumulate.  Every partition is measured once the structure holds; then
the best-measured one leads, and a partition whose measurement is older than ``REVISIT`` dwells
is measured again (what a joint brings changes as the chain moves).  While the structure is
still uncertain the partitions simply take turns.  This is entropy-driven action selection in
the spirit of Barragan, Kaelbling and Lozano-Perez (ICRA 2014) and Hausman et al. (ICRA 2015),
with the expected gain of an action estimated from its observed gain instead of a dynamic model,
which an agent here does not have.

**Reading the efforts.**  The driven joint's motion reverses when its effort exceeds the robot's
strain effort: an object joint has met its limit or the chain has locked.

**Pressing.**  A joint with stiction that the swing never loads looks absent, and where the
environment's prior allows stiction the identifier does not claim it absent until the chain has
held loads that would have broken it loose (:mod:`kinexplore.identification.online.evidence`).
So where the environment's public prior has friction, while the structure stays uncertain each
dwell ends with presses (:class:`~.motion.Presses`): every joint primary, the servos pushing
against the locked chain up to the strain effort.
"""

from __future__ import annotations

import math

import numpy as np

from ..constants import N_JOINTS
from ..identification.chain import chain_model
from ..identification.kinematics import DualArmRobot
from ..identification.scoring import IDENTIFIED_PROBABILITY, worst_std_ratio
from .base import ObservedBelief
from .motion import Backoff, Presses, pas_mask

PARTITIONS: tuple[tuple[int, ...], ...] = ((0,), (2,), (1,), (3,))
"""The one-joint partitions, in the order they are first tried: the shoulders, which swing
the most of the chain, before the elbows (joints by index in JOINT_NAMES)."""

DWELL = 40
"""Steps a partition leads before the next choice: one period of its swing."""

PERIOD = 40
"""Steps per period of the driven joint's swing (4 s at the default 0.1 s control period)."""

AMPLITUDE = 0.8
"""Peak normalized speed of the driven joint (a fraction of the arm's top joint speed)."""

REVISIT = 4
"""A partition is measured again once its last measurement is this many dwells old."""

def information(belief: ObservedBelief | None) -> tuple[str | None, float]:
    """The settled structure (None while uncertain) and the precision of its worst-known
    constant, 1 / (std / tolerance)^2 (inf when nothing is left to learn)."""
    if belief is None or belief.probability < IDENTIFIED_PROBABILITY:
        return None, 0.0
    names = chain_model(belief.structure).param_names
    ratio = worst_std_ratio(belief.structure, [belief.std[n] for n in names])
    return belief.structure, (math.inf if ratio <= 0.0 else ratio**-2)


class PartitionChooser:
    """Chooses which partition leads next from the precision gains observed under each."""

    def __init__(self, n_partitions: int) -> None:
        self.rates: list[float | None] = [None] * n_partitions  # precision gain per step
        self.measured_at = [-REVISIT - 1] * n_partitions  # dwell of the last measurement
        self.dwell = 0
        self.current = 0
        self._start: tuple[str | None, float] = (None, 0.0)

    def begin(self, info: tuple[str | None, float]) -> int:
        """Start a dwell of the current partition at belief ``info``; return the partition."""
        self._start = info
        return self.current

    def end(self, info: tuple[str | None, float]) -> int:
        """End the dwell at belief ``info``: record the current partition's gain when the
        structure held throughout, then choose the next partition (returned)."""
        (before, p0), (after, p1) = self._start, info
        if before is not None and before == after and math.isfinite(p0) and math.isfinite(p1):
            self.rates[self.current] = (p1 - p0) / DWELL
            self.measured_at[self.current] = self.dwell
        self.dwell += 1
        self.current = self.choose(after is not None)
        return self.current

    def choose(self, settled: bool) -> int:
        """The next partition: in turn while the structure is uncertain; else one never (or
        long ago) measured, else the one with the best measured gain."""
        n = len(self.rates)
        if not settled:
            return (self.current + 1) % n
        stale = [k for k in range(n) if self.dwell - self.measured_at[k] > REVISIT]
        if stale:
            return stale[0] if stale[0] != self.current or len(stale) == 1 else stale[1]
        return int(np.argmax([-math.inf if r is None else r for r in self.rates]))


class CompliantExplorer:
    """A sub-policy: one joint swung, the others compliant, partitions chosen by the
    information they bring (see the module docstring)."""

    def __init__(self, robot: DualArmRobot, press: bool = False) -> None:
        self.backoff = Backoff(robot.actuation.strain_effort)
        self.pressing = press  # whether joints may stick, so that presses are needed
        self.chooser = PartitionChooser(len(PARTITIONS))
        self.left = 0  # steps left in the current dwell
        self.started = False
        self.phase = 0.0
        self.partition = PARTITIONS[0]
        self.presses = Presses(self.backoff)  # the swing's back-off, shared

    def act(self, obs: dict, belief: ObservedBelief | None) -> dict[str, np.ndarray]:
        if (self.pressing and self.left <= 0 and not self.presses.active and self.started
                and information(belief)[0] is None):
            self.presses.start()
        if self.presses.active:
            return self.presses.act(obs)
        if self.left <= 0:
            info = information(belief)
            if self.started:
                self.chooser.end(info)
            self.partition = PARTITIONS[self.chooser.begin(info)]
            self.started = True
            self.left = DWELL
        self.left -= 1
        pas = pas_mask(self.partition)
        sign = self.backoff.sign
        if self.backoff.update(obs, pas) != sign:  # strained: the swing turns back at once
            self.phase += math.pi
        self.phase += 2.0 * math.pi / PERIOD
        move = np.zeros(N_JOINTS)
        move[list(self.partition)] = AMPLITUDE * math.sin(self.phase)
        return {"pas": pas, "move": move.astype(np.float32)}
