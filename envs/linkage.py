"""The hidden object: a planar serial linkage between the two grasp frames.

A :class:`Linkage` is the ground truth an environment hides from its agent: the structure
(``""`` rigid, ``"R"``, ``"P"``, ``"RR"``, ``"RP"``, ``"PR"``, ``"PP"``), the constants in the
canonical minimal form of :mod:`kinexplore.identification.chain` (metres and radians), and the
joint limits.  Its geometry follows the chain form exactly, so that the relative pose of the two
grasp frames is ``chain_model(structure).predict(x, q)`` for the object's joint variables ``q``.

:func:`link_frames` gives, for given joint variables, the world pose of every object link and the
world positions of its joints; the physics world is built from these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..identification.chain import DEFAULT_CANDIDATES, chain_model, parse_structure
from ..identification.se2 import FloatArray, compose
from .config import interval

DEG = np.pi / 180.0
"""One degree in radians."""

REVOLUTE_RANGE = 80.0 * DEG
"""Default half-range (rad) of a revolute joint's limits around its start value."""

SLIDE_RANGE = 0.12
"""Default half-range (m) of a sliding joint's travel around its start value."""


@dataclass(frozen=True)
class Linkage:
    """Ground truth of one object: structure, canonical constants and joint limits.

    ``params`` maps the names of ``chain_model(structure).param_names`` to values (m, rad).
    ``joint_limits`` holds one ``(low, high)`` pair per joint variable, in
    ``chain_model(structure).joint_names`` order (rad for revolute, m for sliding joints).
    ``nominal`` is a joint configuration inside the limits from which episodes start.
    """

    structure: str
    params: dict[str, float]
    joint_limits: tuple[tuple[float, float], ...] = ()
    nominal: tuple[float, ...] = ()
    name: str = ""
    link_mass: float = 0.5  # kg per object link

    def __post_init__(self) -> None:
        structure = parse_structure(self.structure)
        object.__setattr__(self, "structure", structure)
        model = chain_model(structure)
        if set(self.params) != set(model.param_names):
            raise ValueError(
                f"structure {structure or 'rigid'} needs params {model.param_names}, "
                f"got {tuple(self.params)}"
            )
        x, _ = model.canonical(self.x)
        object.__setattr__(self, "params", dict(zip(model.param_names, map(float, x),
                                                    strict=True)))
        if len(self.joint_limits) != model.p or len(self.nominal) != model.p:
            raise ValueError(f"need {model.p} joint limits and nominal values")
        for (lo, hi), q0 in zip(self.joint_limits, self.nominal, strict=True):
            if not lo < q0 < hi:
                raise ValueError(f"nominal joint value {q0} outside its limits ({lo}, {hi})")

    @property
    def p(self) -> int:
        """Number of hidden joints."""
        return len(self.structure)

    @property
    def x(self) -> FloatArray:
        """Constants as an array in ``param_names`` order."""
        model = chain_model(self.structure)
        return np.array([self.params[n] for n in model.param_names], dtype=float)

    @property
    def param_names(self) -> tuple[str, ...]:
        return chain_model(self.structure).param_names

    def relative_pose(self, joints: ArrayLike) -> FloatArray:
        """Pose of grasp frame p+1 in grasp frame 0 for joint variables ``joints`` (p,)."""
        q = np.asarray(joints, dtype=float).reshape(1, self.p)
        return chain_model(self.structure).predict(self.x, q)[0]


def _symbol_values(linkage: Linkage, joints: ArrayLike) -> list[tuple[str, float, bool]]:
    """Chain symbols in order theta0, a0, theta1, ... with values and whether they vary."""
    model = chain_model(linkage.structure)
    q = np.asarray(joints, dtype=float).reshape(-1)
    out = []
    for s in model.symbols:
        if s.role == "const":
            value = linkage.params[s.name]
        elif s.role == "var":
            value = float(q[model.joint_names.index(s.name)])
        else:
            value = s.fixed_value
        out.append((s.name, float(value), s.role == "var"))
    return out


@dataclass(frozen=True)
class LinkFrames:
    """World geometry of an object at one configuration.

    ``links[i]`` is the pose (x, y, heading) of link i's frame: its origin is where the link
    starts, its x-axis along the link.  ``segments[i]`` is the (2, 2) start/end of link i's
    material (for a sliding link, a tube along the axis ending at its frame origin).
    ``joint_points[j]`` is the world position of hidden joint j+1: the pivot of a
    revolute joint, or the point on the slide axis where link j ends for a sliding joint.
    ``slide_axes[j]`` is the unit direction of a sliding joint's axis (zeros for revolute).
    ``grasps`` are the poses of grasp frames 0 and p+1.
    """

    links: FloatArray
    segments: FloatArray
    joint_points: FloatArray
    slide_axes: FloatArray
    grasps: FloatArray


def link_frames(linkage: Linkage, grasp0: ArrayLike, joints: ArrayLike) -> LinkFrames:
    """Geometry of ``linkage`` with grasp frame 0 at world pose ``grasp0`` and joints ``joints``.

    Walks the chain Rot(theta0) Trans(a0) Rot(theta1) Trans(a1) ... Rot(theta_{p+1}).  A link
    begins after each rotation and ends after the following translation; a sliding joint's
    translation a_i moves link i along its axis, so link i's material starts at the end of that
    slide (its frame origin is the slide's moving point).
    """
    symbols = _symbol_values(linkage, joints)
    frame = np.asarray(grasp0, dtype=float).copy()
    p = linkage.p
    links, segments, points, axes = [], [], [], []
    # symbols: theta0, a0, theta1, a1, ..., theta_p, a_p, theta_{p+1}
    for k in range(p + 1):
        theta_name, theta, _ = symbols[2 * k]
        a_name, a, a_varies = symbols[2 * k + 1]
        frame = compose(frame, [0.0, 0.0, theta])
        if k > 0:
            points.append(frame[:2].copy())
            if a_varies:  # sliding joint k: axis along the current direction
                axes.append(np.array([np.cos(frame[2]), np.sin(frame[2])]))
            else:
                axes.append(np.zeros(2))
        if a_varies:
            # A sliding link is a tube along the axis that ends at its moving point and reaches
            # back over the joint's travel (its lower limit).
            travel = linkage.joint_limits[k - 1][1] - linkage.joint_limits[k - 1][0]
            frame = compose(frame, [a, 0.0, 0.0])
            link_start = frame.copy()
            links.append(link_start)
            back = compose(frame, [-travel, 0.0, 0.0])
            segments.append(np.array([back[:2], frame[:2]]))
        else:
            link_start = frame.copy()
            links.append(link_start)
            end = compose(frame, [a, 0.0, 0.0])
            segments.append(np.array([frame[:2], end[:2]]))
            frame = end
    grasp_end = compose(frame, [0.0, 0.0, symbols[-1][1]])
    return LinkFrames(
        links=np.array(links),
        segments=np.array(segments),
        joint_points=np.array(points).reshape(p, 2),
        slide_axes=np.array(axes).reshape(p, 2),
        grasps=np.array([np.asarray(grasp0, dtype=float), grasp_end]),
    )


# -- presets -----------------------------------------------------------------------------------


def scissors() -> Linkage:
    """The paper's Example 1: one revolute joint, a0 = a1 = 0.25 m, theta0 = 0, theta2 = 180 deg."""
    return Linkage(
        "R",
        {"a0": 0.25, "a1": 0.25, "theta0": 0.0, "theta2": np.pi},
        joint_limits=((-REVOLUTE_RANGE + 0.3, REVOLUTE_RANGE + 0.3),),
        nominal=(0.3,),
        name="scissors",
    )


def glasses() -> Linkage:
    """The paper's Example 2: two revolute joints, a = (0.2, 0.3, 0.2) m, theta0 = 0,
    theta3 = 180 deg."""
    return Linkage(
        "RR",
        {"a0": 0.2, "a1": 0.3, "a2": 0.2, "theta0": 0.0, "theta3": np.pi},
        joint_limits=((-0.2 - REVOLUTE_RANGE, -0.2 + REVOLUTE_RANGE),
                      (0.4 - REVOLUTE_RANGE, 0.4 + REVOLUTE_RANGE)),
        nominal=(-0.2, 0.4),
        name="glasses",
    )


PRESETS = {"scissors": scissors, "glasses": glasses}


@dataclass(frozen=True)
class LinkageRanges:
    """Where :func:`random_linkage` draws an object's constants: each field is one or more
    intervals, drawn from uniformly over their union.

    lengths : link lengths, and a sliding joint's nominal extension (m).
    offsets : offsets of a slide axis from the previous frame (a leading slide's a0, RP's a1), m.
    first_grasp : the first grasp's angle theta0 to arm 1's last link (deg).
    last_grasp : the last grasp's angle to a half-turn, theta_{p+1} - 180 deg (deg).

    The defaults are ``Linkage-v0``'s: both arms approach the object from either side, as in
    the paper's examples.
    """

    lengths: tuple[tuple[float, float], ...] = ((0.12, 0.3),)
    offsets: tuple[tuple[float, float], ...] = ((0.02, 0.15),)
    first_grasp: tuple[tuple[float, float], ...] = ((-45.0, 45.0),)
    last_grasp: tuple[tuple[float, float], ...] = ((-60.0, 60.0),)

    def __post_init__(self) -> None:
        bounds = {"lengths": (0.01, 1.0), "offsets": (0.0, 1.0), "first_grasp": (-180.0, 180.0),
                  "last_grasp": (-180.0, 180.0)}
        for name, (low, high) in bounds.items():
            value = getattr(self, name)
            if isinstance(value, str) or not value:
                raise ValueError(f"linkage_ranges.{name} must be one or more (low, high)")
            if len(value) == 2 and not isinstance(value[0], (list, tuple)):
                value = (value,)  # one interval given bare
            object.__setattr__(self, name, tuple(
                interval(v, f"linkage_ranges.{name}", low, high) for v in value))


OOD_RANGES = LinkageRanges(
    lengths=((0.07, 0.12), (0.30, 0.34)),
    offsets=((0.005, 0.02), (0.15, 0.19)),
    first_grasp=((-65.0, -45.0), (45.0, 65.0)),
    last_grasp=((-80.0, -60.0), (60.0, 80.0)),
)
"""``LinkageOOD-v0``'s ranges: every constant outside ``Linkage-v0``'s (:class:`LinkageRanges`
defaults) on either side, yet within both arms' reach: shorter and longer links, offsets
nearer and farther, grasps up to 20 deg more oblique.  An object both arms cannot hold (no
start configuration) is redrawn at reset, as for ``Linkage-v0``."""


def _uniform(rng: np.random.Generator, intervals: tuple[tuple[float, float], ...]) -> float:
    """A uniform draw over a union of intervals (one draw of ``rng``)."""
    if len(intervals) == 1:
        return float(rng.uniform(*intervals[0]))
    widths = [hi - lo for lo, hi in intervals]
    u = float(rng.uniform(0.0, sum(widths)))
    for (lo, _), width in zip(intervals, widths, strict=True):
        if u <= width:
            return lo + u
        u -= width
    return intervals[-1][1]


def random_linkage(
    rng: np.random.Generator,
    structures: tuple[str, ...] = DEFAULT_CANDIDATES,
    ranges: LinkageRanges | None = None,
) -> Linkage:
    """A random linkage: structure drawn uniformly from ``structures``, constants in ``ranges``
    (:class:`LinkageRanges`; default ``Linkage-v0``'s).

    Link lengths and a slide's nominal extension are drawn from ``ranges.lengths``, slide
    offsets (the distance of a slide axis from the previous frame, and RP's axis offset) from
    ``ranges.offsets``, the grasp angles from ``ranges.first_grasp`` and ``ranges.last_grasp``;
    the joint offsets between links are uniform over the full turn.  Whether both arms can hold
    the object is checked later, when a start configuration is solved for
    (:mod:`kinexplore.envs.start`).
    """
    ranges = ranges or LinkageRanges()
    structure = parse_structure(structures[int(rng.integers(len(structures)))])
    model = chain_model(structure)
    params: dict[str, float] = {}
    for name in model.param_names:
        if name == "theta0":
            params[name] = _uniform(rng, ranges.first_grasp) * DEG
        elif name == f"theta{model.p + 1}":
            params[name] = float(np.pi + _uniform(rng, ranges.last_grasp) * DEG)
        elif name.startswith("theta"):
            params[name] = float(rng.uniform(-np.pi, np.pi))
        else:
            # a0 of a leading slide and a1 of RP are offsets of a slide axis, not link lengths
            offset = (structure.startswith("P") and name == "a0") or (
                structure == "RP" and name == "a1")
            params[name] = _uniform(rng, ranges.offsets if offset else ranges.lengths)
    limits, nominal = [], []
    for joint in model.joint_names:
        if joint.startswith("theta"):
            q0 = float(rng.uniform(-0.6, 0.6))
            limits.append((q0 - REVOLUTE_RANGE, q0 + REVOLUTE_RANGE))
        else:
            q0 = _uniform(rng, ranges.lengths)
            limits.append((q0 - SLIDE_RANGE / 2, q0 + SLIDE_RANGE / 2))
        nominal.append(q0)
    return Linkage(structure, params, tuple(limits), tuple(nominal), name="random")
