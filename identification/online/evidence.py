"""Evidence that a joint is absent, not merely stuck: the loads it would have had to hold.

A joint with dry friction does not move until the load across it exceeds its breakaway
(stiction).  Poses alone cannot tell such a joint from no joint at all: while it holds, the
chain with the joint fits the poses exactly as the chain without it, and the Bayesian
information criterion then prefers the simpler chain by its complexity penalty alone.  The
evidence of absence is in the efforts: a chain that was loaded past the largest breakaway the
public prior allows, and did not give, has no joint there.

:class:`BreakawayPrior` is that public prior (the ranges of friction and of the
breakaway-to-friction ratio an environment documents, never one object's draw).
:class:`JointLoads` keeps, for every place and direction a missing joint could have, the
largest load the chain was seen to put across it while the arms moved steadily (so that the
efforts read a load, not an acceleration): from the generalized force dual to
the relative pose z, which the arms' efforts give through the pose's Jacobian (virtual work:
efforts = J^T Q).  A revolute joint at point c feels the moment of Q about c; a sliding joint
of axis u the force along u.

A candidate with more joints than a simpler one that fits as well is then "there, but stuck"
with the prior probability that its extra joint's breakaway exceeds every load seen where it
could be (:meth:`JointLoads.stuck_probability`); :meth:`JointLoads.reweigh` moves that share of
the simpler candidate's probability to it.  The bound is conservative by construction: the
load at a place is taken at its least over the grid cell around it (the grid value less the
largest force times the cell's half-diagonal), each sample's load less ``NOISE_SIGMAS`` of its
noise and :data:`STATIC_LOAD_ERROR`, and a joint's placement at the least-loaded place or
axis the prior allows (within a link's length of its grasp, in the directions the grasp angles
allow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from ..se2 import BoolArray, FloatArray

GRID_STEP = 5e-3
"""Spacing (m) of the grid of places where a missing revolute joint could be: the least load
over a cell is bounded by the grid value less the largest force seen times the half-diagonal
(3.5 mm: 0.1 N m at 30 N, a sixth of the default tiers' largest revolute breakaway)."""

DIRECTIONS = 180
"""Directions (over a half-turn, 1 deg apart) of a missing sliding joint's axis; the least over
each 1 deg sector is bounded by the direction's load less the largest force times sin(0.5 deg)
(0.26 N at 30 N, a twentieth of the largest slide breakaway)."""

NOISE_SIGMAS = 4.0
"""Each sample's load is counted at this many standard deviations of its effort noise below
its measured value: the largest of some hundreds of noisy loads overstates the true largest by
about 3 sigma."""

STATIC_LOAD_ERROR = (1.5, 0.45)
"""What the quasi-static reading of the efforts may overstate a load by while the arms move
steadily (N, N m), subtracted from every sample's load: the efforts also move the arms' and the
object's inertia, which the public model does not know.  The largest error read across
frictionless free joints (zero load in truth) over 3,302 and 3,011 steady steps was 1.47 N and
0.44 N m (q99 0.68 N and 0.27 N m; ``benchmarks/bench_joint_loads.py``, record
``joint_loads.txt``), rounded up."""

SEPARATION_MARGIN = 0.01
"""How much nearer (m) than the prior's shortest link a left-out revolute joint is still looked
for around a kept one: far more than the kept joint's estimate is off at a claim (a third of a
millimetre)."""

BREAKAWAY_QUADRATURE = 64
"""Midpoints over the breakaway-to-friction ratio's range at which the breakaway's
distribution function is integrated (its error is far below the probabilities' 1 % scale)."""


Intervals = tuple[tuple[float, float], ...]
"""A union of closed intervals (low, high)."""


@dataclass(frozen=True)
class BreakawayPrior:
    """Public prior on the breakaway loads of the joints an object may have, and on where a
    joint can be.

    revolute : range of a revolute joint's sliding friction (N m), drawn uniformly.
    slide : range of a sliding joint's friction (N), drawn uniformly.
    ratio : range of the breakaway-to-friction ratio (>= 1), drawn uniformly.
    lengths : range (m) of a link's length: how far a revolute joint is from the grasp frame
        of its link, and from any other revolute joint (a free one holds no moment about
        itself, so a second one could never be ruled out right beside it).
    first_grasp : the directions (rad, in arm 1's end-effector frame) in which the object's
        first link leaves that grasp: the first joint lies that way, a first slide's axis a
        quarter-turn from it.
    last_grasp : the last grasp's angle to a half-turn (rad): the last joint lies at minus that
        angle in arm 2's end-effector frame, and a last slide's axis along it.
    """

    revolute: tuple[float, float]
    slide: tuple[float, float]
    ratio: tuple[float, float]
    lengths: tuple[float, float]
    first_grasp: Intervals = ((-math.pi, math.pi),)
    last_grasp: Intervals = ((-math.pi, math.pi),)

    def __post_init__(self) -> None:
        for name in ("revolute", "slide", "ratio", "lengths"):
            lo, hi = getattr(self, name)
            if not (0.0 <= lo <= hi and math.isfinite(hi)):
                raise ValueError(f"breakaway prior {name} must be 0 <= low <= high, got "
                                 f"{(lo, hi)}")
        if self.ratio[0] < 1.0:
            raise ValueError(f"breakaway ratio must be at least 1, got {self.ratio}")
        if not self.lengths[1] > 0.0:
            raise ValueError(f"lengths must reach beyond 0, got {self.lengths}")
        for name in ("first_grasp", "last_grasp"):
            if not getattr(self, name) or any(lo > hi for lo, hi in getattr(self, name)):
                raise ValueError(f"{name} must be one or more (low, high), got "
                                 f"{getattr(self, name)}")

    def largest(self, revolute: bool) -> float:
        """The largest breakaway the prior allows (N m revolute, N sliding)."""
        return (self.revolute if revolute else self.slide)[1] * self.ratio[1]

    def stuck_probability(self, revolute: bool, load: float) -> float:
        """Prior probability that a joint's breakaway exceeds ``load``: that it held."""
        lo, hi = self.revolute if revolute else self.slide
        if load <= 0.0:
            return 1.0
        if load >= hi * self.ratio[1]:
            return 0.0
        r_lo, r_hi = self.ratio
        ratios = r_lo + (np.arange(BREAKAWAY_QUADRATURE) + 0.5) / BREAKAWAY_QUADRATURE * (
            r_hi - r_lo)
        friction = load / ratios  # the friction at which each ratio breaks away at ``load``
        if hi > lo:
            below = np.clip((friction - lo) / (hi - lo), 0.0, 1.0)
        else:
            below = (friction >= lo).astype(float)
        return float(1.0 - np.mean(below))


def _within(angles: FloatArray, intervals: Intervals, pad: float | FloatArray,
            period: float) -> BoolArray:
    """Which ``angles`` lie within ``pad`` (one for all, or one each) of one of
    ``intervals``, modulo ``period``."""
    inside = np.zeros(angles.shape, dtype=bool)
    for lo, hi in intervals:
        centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        off = (angles - centre + 0.5 * period) % period - 0.5 * period
        inside |= np.abs(off) <= half + pad
    return inside


def _sector(lengths: tuple[float, float], directions: Intervals, step: float) -> FloatArray:
    """Grid points (n, 2), ``step`` apart, of every cell that meets the annular sector of radii
    ``lengths`` and directions ``directions`` (rad)."""
    reach = lengths[1] + step
    axis = np.arange(-reach, reach + 0.5 * step, step)
    xx, yy = np.meshgrid(axis, axis)
    points = np.column_stack([xx.ravel(), yy.ravel()])
    radius = np.hypot(points[:, 0], points[:, 1])
    near = (radius >= lengths[0] - step) & (radius <= reach)
    pad = np.arcsin(np.clip(step / np.maximum(radius, step), 0.0, 1.0))  # a cell's half-width
    angle = np.arctan2(points[:, 1], points[:, 0])
    return points[near & _within(angle, directions, pad, 2.0 * math.pi)]


class JointLoads:
    """The largest loads the chain held while moving steadily, at every place and axis of a
    joint that a simpler candidate leaves out, and what they say of such a joint (module
    docstring).

    Frame 0 is arm 1's end effector (the grasp of the object's first link), frame 1 arm 2's
    (the grasp of its last link): a joint that a simpler chain leaves out sits on one of its
    end links, fixed in the frame of that link's grasp, where :class:`BreakawayPrior` says.
    """

    def __init__(self, candidates: tuple[str, ...], prior: BreakawayPrior) -> None:
        self.candidates = candidates
        self.prior = prior
        last = tuple((-hi, -lo) for lo, hi in prior.last_grasp)  # where the last joint lies
        self._points = (_sector(prior.lengths, prior.first_grasp, GRID_STEP),
                        _sector(prior.lengths, last, GRID_STEP))
        step = math.pi / DIRECTIONS
        angles: FloatArray = np.arange(DIRECTIONS, dtype=float) * step
        slides = (tuple((lo + 0.5 * math.pi, hi + 0.5 * math.pi) for lo, hi in prior.first_grasp),
                  last)
        self._axes = tuple(np.column_stack([np.cos(a), np.sin(a)])
                           for a in (angles[_within(angles, axes, step, math.pi)]
                                     for axes in slides))
        self._point_slack = GRID_STEP / math.sqrt(2.0)
        self._axis_slack = math.sin(0.5 * step)
        self._extensions = _extensions(candidates)
        self.reset()

    def reset(self) -> None:
        """Forget every load."""
        # per frame: the largest |moment| at each place, the largest |force| along each axis
        self._moment = [np.zeros(len(p)) for p in self._points]
        self._force = [np.zeros(len(a)) for a in self._axes]
        self._largest_force = 0.0
        self._least: FloatArray | None = None

    def add(self, z: FloatArray, force: FloatArray, std: float) -> None:
        """Take one reading of a steady step: the relative pose z (x m, y m, phi rad), the
        generalized force dual to it (3,) (force N on frame 1's origin in frame 0's axes,
        moment N m about that origin) and the std (N, N m) bounding its noise in any unit
        direction."""
        fx, fy, moment = (float(v) for v in force)
        ox, oy, phi = (float(v) for v in z)
        lever = math.hypot(ox, oy) + self.prior.lengths[1]
        margin_m = NOISE_SIGMAS * std * math.sqrt(1.0 + lever * lever) + STATIC_LOAD_ERROR[1]
        margin_f = NOISE_SIGMAS * std + STATIC_LOAD_ERROR[0]
        c, s = math.cos(phi), math.sin(phi)
        forces = ((fx, fy), (c * fx + s * fy, -s * fx + c * fy))  # in frame 0's, frame 1's axes
        # The moment about a point p of frame 0: M + (o - p) x F; about a point p' of frame 1:
        # M - p' x F' (F' the force in frame 1's axes).
        base = (moment + ox * fy - oy * fx, moment)
        for k, ((gx, gy), m0) in enumerate(zip(forces, base, strict=True)):
            px, py = self._points[k][:, 0], self._points[k][:, 1]
            load = np.abs(m0 - (px * gy - py * gx)) - margin_m
            np.maximum(self._moment[k], load, out=self._moment[k])
            along = np.abs(self._axes[k] @ np.array([gx, gy])) - margin_f
            np.maximum(self._force[k], along, out=self._force[k])
        self._largest_force = max(self._largest_force, math.hypot(fx, fy))
        self._least = None

    def least_loads(self) -> FloatArray:
        """(2, 2): the least, over a joint's possible places (revolute, column 0) or axes
        (sliding, column 1), of the largest load it was seen to hold, per frame (row): a lower
        bound (N m, N)."""
        if self._least is None:
            f = self._largest_force
            moment = [m.min(initial=math.inf) - f * self._point_slack for m in self._moment]
            force = [a.min(initial=math.inf) - f * self._axis_slack for a in self._force]
            self._least = np.column_stack([moment, force])
        return self._least

    def _least_moment_apart(self, frame: int, kept: FloatArray) -> float:
        """The least load over the places of frame ``frame``'s grid at least the prior's
        shortest link (less ``SEPARATION_MARGIN``) from a kept revolute joint at ``kept`` (2,)."""
        radius = self.prior.lengths[0] - SEPARATION_MARGIN
        apart = np.hypot(*(self._points[frame] - kept).T) >= radius
        return float(self._moment[frame][apart].min(initial=math.inf) - self._largest_force
                     * self._point_slack)

    def stuck_probability(self, revolute: bool, frame: int,
                          kept: FloatArray | None = None) -> float:
        """Prior probability that a joint of that kind on frame ``frame``'s link stayed stuck
        under every load seen (a revolute one apart from a kept revolute joint at ``kept``,
        frame ``frame``'s coordinates, when given)."""
        if revolute and kept is not None and self.prior.lengths[0] > SEPARATION_MARGIN:
            return self.prior.stuck_probability(True, self._least_moment_apart(frame, kept))
        least = self.least_loads()[frame, 0 if revolute else 1]
        return self.prior.stuck_probability(revolute, float(least))

    def reweigh(self, probs: FloatArray, top: int | None = None,
                x: FloatArray | None = None) -> FloatArray:
        """Probabilities with each candidate's "there, but stuck" share: every simpler
        candidate's probability times the chance that the joints it leaves out held, moved to
        the candidate with them, then normalized.  ``top`` and its constants ``x`` (canonical
        form) place the revolute joints it keeps (:func:`revolute_joints`), around which a
        left-out one is not looked for nearer than the prior's shortest link."""
        out = probs.copy()
        for simple, richer, ways in self._extensions:
            kept = (revolute_joints(self.candidates[simple], x)
                    if simple == top and x is not None else {})
            stuck = max(min(self.stuck_probability(revolute, frame, kept.get(frame))
                            for revolute, frame in way) for way in ways)
            out[richer] += probs[simple] * stuck
        return out / out.sum()


def revolute_joints(structure: str, x: FloatArray) -> dict[int, FloatArray]:
    """Where a one-joint revolute chain's joint sits, in frame 0's and frame 1's coordinates
    (m), from its constants ``x`` = (a0, a1, theta0, theta2): a0 along theta0 from frame 0,
    and (-a1 cos theta2, a1 sin theta2) from frame 1.  Other structures place none (their
    left-out joints are looked for everywhere: the bound only loosens nothing)."""
    if structure != "R":
        return {}
    a0, a1, theta0, theta2 = (float(v) for v in x)
    return {0: np.array([a0 * math.cos(theta0), a0 * math.sin(theta0)]),
            1: np.array([-a1 * math.cos(theta2), a1 * math.sin(theta2)])}


Way = tuple[tuple[bool, int], ...]
"""The joints (revolute?, frame) a richer chain must hold stuck to look like a simpler one."""


def _extensions(candidates: tuple[str, ...]) -> list[tuple[int, int, list[Way]]]:
    """Every (simpler, richer, ways) of the candidates: the richer chain looks like the simpler
    one when the joints of any one of its ``ways`` are stuck.  A left-out joint before every
    joint the simpler chain keeps sits on the link of frame 0, one after them on that of frame
    1 (of a rigid one: the first on frame 0's, any other on frame 1's); a left-out joint
    between two kept ones is not placed (that way is not counted)."""
    out: list[tuple[int, int, list[Way]]] = []
    for richer, structure in enumerate(candidates):
        ways: dict[int, list[Way]] = {}
        for k in range(1, len(structure) + 1):
            for dropped in combinations(range(len(structure)), k):
                kept = [j for j in range(len(structure)) if j not in dropped]
                simple = "".join(structure[j] for j in kept)
                if simple not in candidates:
                    continue
                if kept and any(kept[0] < j < kept[-1] for j in dropped):
                    continue
                way = tuple((structure[j] == "R",
                             0 if (j < kept[0] if kept else j == 0) else 1) for j in dropped)
                ways.setdefault(candidates.index(simple), []).append(way)
        out.extend((simple, richer, w) for simple, w in ways.items())
    return out
