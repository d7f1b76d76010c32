"""Hidden dynamics of the object, drawn per object at reset and never observed.

:class:`HiddenDynamics` is the distribution (an environment argument, a dict works too); each
of its parts is off when None, and an off part draws nothing from the env's generator, so the
default ``HiddenDynamics()`` leaves every episode exactly as it was without one.  What a reset
draws is an :class:`ObjectDynamics`, the hidden truth of that episode's object
(``env.unwrapped.dynamics``: for the harness and the privileged oracle, never for an agent),
with the travel stops written into the episode's :class:`~kinexplore.envs.linkage.Linkage`
(``env.unwrapped.linkage.joint_limits``).

- :class:`Friction`: dry friction with stiction in every hidden joint.  A joint at rest holds
  until the load across it reaches its stiction; then it slides against its (lower) sliding
  friction until it comes to rest again.  Revolute joints in N m, sliding joints in N.
- :class:`Stops`: the travel between a joint's two stops, from narrow to wide, centred on its
  nominal value.  An impact at a stop is carried by the stop's constraint, whose load is judged
  on every substep like any other.
- :class:`Fragility`: the damage thresholds of the object (force N, torque N m), so that how
  hard an agent may push is itself unknown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..identification.chain import chain_model
from .config import coerce, interval
from .linkage import DEG, REVOLUTE_RANGE, SLIDE_RANGE, Linkage


@dataclass(frozen=True)
class Friction:
    """Dry friction with stiction, drawn per hidden joint (uniform in each range).

    revolute : range of a revolute joint's sliding friction torque (N m).  From 0.03 N m, ten
        times the std of the disturbance torque (0.02 N m) spread over a link: a disturbance
        alone never breaks a joint loose, so a joint the agent does not drive stays put -- the
        drift by which a loose chain shows itself is gone.  Up to 0.3 N m, so that even the
        strongest stiction (0.6 N m) is broken by arm torques far below the strain effort
        (6 N m) at which the scripted agents and the shield back off.
    slide : range of a sliding joint's friction force (N): 0.3 N (the disturbance force's std)
        to 2.5 N, whose strongest stiction (5 N) an arm breaks with under 5 N m at full reach
        (0.85 m), again below the strain effort.
    stiction : range of the ratio of a joint's stiction (breakaway) to its sliding friction,
        at least 1: 1.2 to 2, the span of static over kinetic friction of dry metal and
        polymer bearings.
    """

    revolute: tuple[float, float] = (0.03, 0.3)
    slide: tuple[float, float] = (0.3, 2.5)
    stiction: tuple[float, float] = (1.2, 2.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "revolute", interval(self.revolute, "friction.revolute"))
        object.__setattr__(self, "slide", interval(self.slide, "friction.slide"))
        object.__setattr__(self, "stiction", interval(self.stiction, "friction.stiction", 1.0))


@dataclass(frozen=True)
class Stops:
    """Travel stops, drawn per hidden joint (uniform in each range), centred on the joint's
    nominal value.

    revolute : range of a revolute joint's half-travel (rad): 20 deg to 80 deg.  80 deg is
        ``Linkage-v0``'s fixed half-range (:data:`~kinexplore.envs.linkage.REVOLUTE_RANGE`);
        20 deg still leaves the start's 15 % jitter and a swing of several degrees each way,
        enough to resolve the joint's constants to 0.5 deg.
    slide : range of a sliding joint's full travel (m): 4 cm to ``Linkage-v0``'s 12 cm
        (:data:`~kinexplore.envs.linkage.SLIDE_RANGE`).
    """

    revolute: tuple[float, float] = (20.0 * DEG, REVOLUTE_RANGE)
    slide: tuple[float, float] = (0.04, SLIDE_RANGE)

    def __post_init__(self) -> None:
        object.__setattr__(self, "revolute",
                           interval(self.revolute, "stops.revolute", 1.0 * DEG, math.pi))
        object.__setattr__(self, "slide", interval(self.slide, "stops.slide", 0.005, 0.3))


@dataclass(frozen=True)
class Fragility:
    """The object's damage thresholds, drawn per object (uniform in each range).

    force : range of the force (N) above which the object breaks: 50 N to 150 N, the fixed
        threshold of ``Linkage-v0`` (so a fragile object is never stronger than a standard
        one).  50 N is about two and a half times the median peak force of the
        info-seeking agent on ``Linkage-v0`` (18.5 N on development seeds 30000-30029,
        benchmarks/results/tiers.txt), so that careful exploration is safe, yet within reach
        of servos that fight the closure.
    torque : range of the torque (N m) above which it breaks: 10 N m to ``Linkage-v0``'s
        30 N m, in the same proportion.
    """

    force: tuple[float, float] = (50.0, 150.0)
    torque: tuple[float, float] = (10.0, 30.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", interval(self.force, "fragility.force", 1e-3))
        object.__setattr__(self, "torque", interval(self.torque, "fragility.torque", 1e-3))


@dataclass(frozen=True)
class HiddenDynamics:
    """The hidden dynamics an environment draws per object; each part off when None.

    Each part may be given as its dataclass, a dict of its fields (``{"friction": {"revolute":
    [0.1, 0.2]}}``), ``True`` for its documented defaults, or None / False for off.
    """

    friction: Friction | None = None
    stops: Stops | None = None
    fragility: Fragility | None = None

    def __post_init__(self) -> None:
        for name, kind in (("friction", Friction), ("stops", Stops),
                           ("fragility", Fragility)):
            value = getattr(self, name)
            if value is True:
                value = kind()
            elif value is False:
                value = None
            object.__setattr__(self, name, coerce(value, kind, f"dynamics.{name}"))


@dataclass(frozen=True)
class ObjectDynamics:
    """The hidden dynamics of one object (the truth of an episode; never for an agent).

    friction : each hidden joint's sliding friction (N m revolute, N sliding; 0 = none).
    stiction : each hidden joint's breakaway load, in the same units (>= its friction).
    damage_force, damage_torque : the object's damage thresholds (N, N m).
    """

    friction: tuple[float, ...]
    stiction: tuple[float, ...]
    damage_force: float
    damage_torque: float

    @property
    def has_friction(self) -> bool:
        return any(s > 0.0 for s in self.stiction)


def draw_stops(rng: np.random.Generator, linkage: Linkage, stops: Stops | None) -> Linkage:
    """``linkage`` with each joint's stops redrawn around its nominal value (itself if off)."""
    if stops is None or not linkage.p:
        return linkage
    limits = []
    for revolute, q0 in zip(chain_model(linkage.structure).angle_joints, linkage.nominal,
                            strict=True):
        half = rng.uniform(*stops.revolute) if revolute else rng.uniform(*stops.slide) / 2
        limits.append((q0 - float(half), q0 + float(half)))
    return replace(linkage, joint_limits=tuple(limits))


def draw_dynamics(rng: np.random.Generator, linkage: Linkage, spec: HiddenDynamics,
                  thresholds: tuple[float, float]) -> ObjectDynamics:
    """The friction and fragility of one object (``thresholds`` (N, N m) when fragility is
    off); nothing is drawn for a part that is off."""
    p = linkage.p
    friction = stiction = (0.0,) * p
    if spec.friction is not None and p:
        f = spec.friction
        friction = tuple(float(rng.uniform(*(f.revolute if revolute else f.slide)))
                         for revolute in chain_model(linkage.structure).angle_joints)
        stiction = tuple(float(rng.uniform(*f.stiction)) * s for s in friction)
    force, torque = thresholds
    if spec.fragility is not None:
        force = float(rng.uniform(*spec.fragility.force))
        torque = float(rng.uniform(*spec.fragility.torque))
    return ObjectDynamics(friction, stiction, float(force), float(torque))
