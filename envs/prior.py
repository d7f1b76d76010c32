"""The public prior of an environment: the distribution its objects are drawn from, never a draw.

What an agent may know besides the robot model (``env.unwrapped.prior``, handed to every agent
factory as ``prior=``): which structures occur, the ranges of the constants, of friction and
breakaway, of the stops and of the damage thresholds, and the sensors' noise.  The hidden
object of an episode (``env.unwrapped.linkage``, ``env.unwrapped.dynamics``) is one draw from
it and is never disclosed.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..identification.online.evidence import BreakawayPrior
from .dynamics import HiddenDynamics, Stops
from .linkage import DEG, PRESETS, REVOLUTE_RANGE, SLIDE_RANGE, Linkage, LinkageRanges
from .sensors import Disturbance, SensorNoise
from .start import START_JITTER


def stop_clearance(stops: Stops | None) -> tuple[float, float]:
    """The least distance from a joint's start to either of its stops (rad for a revolute
    joint, m for a sliding one) where the stops are drawn from ``stops`` (None: the fixed
    ``REVOLUTE_RANGE`` and half ``SLIDE_RANGE`` either side of the nominal value).  A start
    lies within ``START_JITTER`` of its half-travel of the nominal value, so a motion that
    keeps each joint this near its start never meets a stop."""
    revolute, slide = ((stops.revolute[0], stops.slide[0] / 2) if stops is not None
                       else (REVOLUTE_RANGE, SLIDE_RANGE / 2))
    return (1.0 - START_JITTER) * revolute, (1.0 - START_JITTER) * slide


@dataclass(frozen=True)
class PublicPrior:
    """An environment's distribution of objects and sensing (SI units).

    structures : the structures objects are drawn from (``""`` rigid); for a fixed object
        (``Scissors-v0``, ``Glasses-v0``) the one structure it has.
    linkage_ranges : where a random object's constants are drawn (None for a fixed object).
    dynamics : the hidden dynamics' distribution: friction and breakaway ranges, stops,
        fragility (each None when off).
    damage_force, damage_torque : the damage thresholds (N, N m) when ``dynamics`` has no
        fragility (otherwise its ranges hold).
    noise, disturbance : the sensors' noise and the random pushes on the object.
    """

    structures: tuple[str, ...]
    linkage_ranges: LinkageRanges | None
    dynamics: HiddenDynamics
    damage_force: float
    damage_torque: float
    noise: SensorNoise
    disturbance: Disturbance

    @classmethod
    def of(cls, linkage: str | Linkage, structures: tuple[str, ...], ranges: LinkageRanges,
           dynamics: HiddenDynamics, thresholds: tuple[float, float], noise: SensorNoise,
           disturbance: Disturbance) -> PublicPrior:
        """The prior of an environment built with these arguments (``linkage`` a preset's
        name, ``"random"`` or a fixed :class:`~.linkage.Linkage`)."""
        if linkage == "random":
            return cls(structures, ranges, dynamics, *thresholds, noise, disturbance)
        fixed = linkage if isinstance(linkage, Linkage) else PRESETS[linkage]()
        return cls((fixed.structure,), None, dynamics, *thresholds, noise, disturbance)

    @property
    def damage_range(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The ranges (N, N m) the object's damage thresholds lie in."""
        fragility = self.dynamics.fragility
        if fragility is None:
            return (self.damage_force, self.damage_force), (self.damage_torque,
                                                            self.damage_torque)
        return fragility.force, fragility.torque

    def stop_clearance(self) -> tuple[float, float]:
        """The least distance from a joint's start to either of its stops that the prior
        allows (:func:`stop_clearance` of its stops)."""
        return stop_clearance(self.dynamics.stops)

    def breakaway(self) -> BreakawayPrior | None:
        """The prior on the joints' breakaway loads, for the identifier (None without
        friction): a joint is at most the longest length or offset the ranges allow from
        its grasp frame."""
        friction = self.dynamics.friction
        if friction is None:
            return None
        ranges = self.linkage_ranges or LinkageRanges()
        lengths = (min(lo for lo, _ in ranges.lengths), max(hi for _, hi in ranges.lengths))
        return BreakawayPrior(revolute=friction.revolute, slide=friction.slide,
                              ratio=friction.stiction, lengths=lengths,
                              first_grasp=tuple((lo * DEG, hi * DEG)
                                                for lo, hi in ranges.first_grasp),
                              last_grasp=tuple((lo * DEG, hi * DEG)
                                               for lo, hi in ranges.last_grasp))
