"""Evidence that a joint is absent, not merely stuck: the loads it would have had to hold.

A joint with dry friction does not move until the load across it exceeds its breakaway
(stiction).  Poses alone cannot tell such a joint from no joint at all: while it holds, the
chain with the joint fits the poses exactly as the chain without it, and the Bayesian
information criterion then prefers the simpler chain by its complexity penalty alone.  The
evidence of absence is in the efforts: a chain that was loaded, at rest, past the largest
breakaway the public prior allows, and did not give, has no joint there.

:class:`BreakawayPrior` is that public prior (the ranges of friction and of the
breakaway-to-friction ratio an environment documents, never one object's draw).
:class:`JointLoads` keeps, for every place and direction a missing joint could have, the
largest load the chain was seen to put across it at rest: from the generalized force dual to
the relative pose z, which the arms' efforts give through the pose's Jacobian (virtual work:
efforts = J^T Q).  A revolute joint at point c feels the moment of Q about c; a sliding joint
of axis u the force along u.

A candidate with more joints than a simpler one that fits as well is then "there, but stuck"
with the prior probability that its extra joint's breakaway exceeds every load seen where it
could be (:meth:`JointLoads.stuck_probability`); :meth:`JointLoads.reweigh` moves that share of
the simpler candidate's probability to it.  The bound is conservative by construction: the
load at a place is taken at its least over the grid cell around it (the grid value less the
largest force times the cell's half-diagonal), each sample's load less ``NOISE_SIGMAS`` of its
noise and :data:`STATIC_LOAD_ERROR`, and a joint's placement at the least-loaded place its
reach allows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from ..se2 import FloatArray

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

STATIC_LOAD_ERROR = (1.0, 0.35)
"""What the quasi-static reading of the efforts may overstate a load by at rest (N, N m),
subtracted from every sample's load: the efforts also hold the arms' and the object's
inertia, which the public model does not know.  Set from the loads read across frictionless
free joints at rest, which are zero in truth
(``benchmarks/bench_joint_loads.py``, record ``joint_loads.txt``)."""

BREAKAWAY_QUADRATURE = 64
"""Midpoints over the breakaway-to-friction ratio's range at which the breakaway's
distribution function is integrated (its error is far below the probabilities' 1 % scale)."""


@dataclass(frozen=True)
class BreakawayPrior:
    """Public prior on the breakaway loads of the joints an object may have.

    revolute : range of a revolute joint's sliding friction (N m), drawn uniformly.
    slide : range of a sliding joint's friction (N), drawn uniformly.
    ratio : range of the breakaway-to-friction ratio (>= 1), drawn uniformly.
    reach : the farthest (m) a joint can be from the grasp frame of its link: the longest link
        the prior allows.
    """

    revolute: tuple[float, float]
    slide: tuple[float, float]
    ratio: tuple[float, float]
    reach: float

    def __post_init__(self) -> None:
        for name in ("revolute", "slide", "ratio"):
            lo, hi = getattr(self, name)
            if not (0.0 <= lo <= hi and math.isfinite(hi)):
                raise ValueError(f"breakaway prior {name} must be 0 <= low <= high, got "
                                 f"{(lo, hi)}")
        if self.ratio[0] < 1.0:
            raise ValueError(f"breakaway ratio must be at least 1, got {self.ratio}")
        if not (self.reach > 0.0 and math.isfinite(self.reach)):
            raise ValueError(f"reach must be positive, got {self.reach}")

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


def _disk(reach: float, step: float) -> FloatArray:
    """Grid points (n, 2) within ``reach`` of the origin, ``step`` apart."""
    axis = np.arange(-reach, reach + 0.5 * step, step)
    xx, yy = np.meshgrid(axis, axis)
    points = np.column_stack([xx.ravel(), yy.ravel()])
    return points[np.hypot(points[:, 0], points[:, 1]) <= reach + step]


class JointLoads:
    """The largest loads the chain held at rest, at every place and direction of a joint that
    a simpler candidate leaves out, and what they say of such a joint (module docstring).

    Frame 0 is arm 1's end effector (the grasp of the object's first link), frame 1 arm 2's
    (the grasp of its last link): a joint that a simpler chain leaves out sits on one of its
    links, fixed in the frame of that link's grasp, within ``prior.reach`` of it.
    """

    def __init__(self, candidates: tuple[str, ...], prior: BreakawayPrior) -> None:
        self.candidates = candidates
        self.prior = prior
        self._points = _disk(prior.reach, GRID_STEP)
        angles = np.arange(DIRECTIONS) * math.pi / DIRECTIONS
        self._axes = np.column_stack([np.cos(angles), np.sin(angles)])
        self._point_slack = GRID_STEP / math.sqrt(2.0)
        self._axis_slack = math.sin(0.5 * math.pi / DIRECTIONS)
        self._extensions = _extensions(candidates)
        self.reset()

    def reset(self) -> None:
        """Forget every load."""
        n = len(self._points)
        self._moment = np.zeros((2, n))  # per frame: largest |moment| at each grid point
        self._force = np.zeros((2, DIRECTIONS))  # per frame: largest |force| along each axis
        self._largest_force = 0.0
        self._least: FloatArray | None = None

    def add(self, z: FloatArray, force: FloatArray, std: float) -> None:
        """Take one reading at rest: the relative pose z (x m, y m, phi rad), the generalized
        force dual to it (3,) (force N on frame 1's origin in frame 0's axes, moment N m about
        that origin) and the std (N, N m) bounding its noise in any unit direction."""
        fx, fy, moment = (float(v) for v in force)
        ox, oy, phi = (float(v) for v in z)
        lever = math.hypot(ox, oy) + self.prior.reach
        margin_m = NOISE_SIGMAS * std * math.sqrt(1.0 + lever * lever) + STATIC_LOAD_ERROR[1]
        margin_f = NOISE_SIGMAS * std + STATIC_LOAD_ERROR[0]
        c, s = math.cos(phi), math.sin(phi)
        forces = ((fx, fy), (c * fx + s * fy, -s * fx + c * fy))  # in frame 0's, frame 1's axes
        # The moment about a point p of frame 0: M + (o - p) x F; about a point p' of frame 1:
        # M - p' x F' (F' the force in frame 1's axes).
        base = (moment + ox * fy - oy * fx, moment)
        px, py = self._points[:, 0], self._points[:, 1]
        for k, ((gx, gy), m0) in enumerate(zip(forces, base, strict=True)):
            load = np.abs(m0 - (px * gy - py * gx)) - margin_m
            np.maximum(self._moment[k], load, out=self._moment[k])
            along = np.abs(self._axes @ np.array([gx, gy])) - margin_f
            np.maximum(self._force[k], along, out=self._force[k])
        self._largest_force = max(self._largest_force, math.hypot(fx, fy))
        self._least = None

    def least_loads(self) -> FloatArray:
        """(2, 2): the least, over a joint's possible places (revolute, column 0) or axes
        (sliding, column 1), of the largest load it was seen to hold at rest, per frame (row):
        a lower bound (N m, N)."""
        if self._least is None:
            f = self._largest_force
            moment = self._moment.min(axis=1) - f * self._point_slack
            force = self._force.min(axis=1) - f * self._axis_slack
            self._least = np.column_stack([moment, force])
        return self._least

    def stuck_probability(self, revolute: bool, frame: int) -> float:
        """Prior probability that a joint of that kind on frame ``frame``'s link stayed stuck
        under every load seen."""
        least = self.least_loads()[frame, 0 if revolute else 1]
        return self.prior.stuck_probability(revolute, float(least))

    def reweigh(self, probs: FloatArray) -> FloatArray:
        """Probabilities with each candidate's "there, but stuck" share: every simpler
        candidate's probability times the chance that the joints it leaves out held, moved to
        the candidate with them, then normalized."""
        out = probs.copy()
        for simple, richer, ways in self._extensions:
            stuck = max(min(self.stuck_probability(revolute, frame) for revolute, frame in way)
                        for way in ways)
            out[richer] += probs[simple] * stuck
        return out / out.sum()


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
