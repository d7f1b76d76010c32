"""The paper's mobility search (section 3.2), which the paper itself never simulated.

Start from the conservative assumption p = 0 (mobility m0 = 2r - d = 1) with a primary actuator
set S of one joint, and grow it.  Whether S is the whole mobility is asked of the chain by
pushing each secondary joint k in turn, lightly: k is made primary and driven a small step
(``push_amplitude``) while S holds, held there, then released (zero torque again):

* **under-constrained** (m > |S|): the chain lets k go with no lasting effort, and released, k
  stays where it was pushed (or drifts on under the outside pushes) instead of coming back --
  the paper's non-repeatable secondary displacement.  Then p grows by one: the next primary set
  is S plus k, a set just seen to move the chain freely.
* **over-constrained** (|S| + 1 > m): S already fixes the chain, so driving the |S| + 1 primary
  joints of S and k makes the efforts rise against the closure -- the paper's high PAS
  currents -- while k barely moves, and released, k springs back.  The push stops as soon as
  the efforts pass ``effort_cap`` (or any primary joint the robot's strain effort), so the
  search never forces the chain.

When every secondary joint is blocked, S fixes the chain: the mobility is |S| and S is the
primary set.  A set grown from a free push can drive the chain in every direction of its own
joints, so it is never itself over-constrained.  One plain yield is enough to call S loose;
a joint counts as blocked only when it is blocked both ways (an object's joint limit blocks
one way only), and S is called determined only when every secondary joint is blocked.

Efforts are judged once the push is held (``hold_steps``), from their mean over the hold, so
neither the inertia of a chain set moving nor a jolt of the outside pushes passes for a static
strain; the test needs no disturbance at all.  When the efforts are noisy (strong outside
pushes, judged from the efforts while the chain holds still before each push) the push is
twice as large and held twice as long, and a yield counts only if the push the other way was
not blocked.  A joint with no clear verdict leaves it to the next secondary joint, and a set
with none (a near-singular choice) gives way to the next primary set of its size: every one of
the C(4, m) sets is available, in the order :func:`partitions` documents.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from ..constants import N_JOINTS
from ..identification.kinematics import Actuation
from .contract import Observation
from .motion import pas_mask

MAX_MOBILITY = 3
"""Largest mobility searched (p = 2 hidden joints; with p > d the chain cannot be explored)."""

JOINT_PREFERENCE = (0, 1, 2, 3)
"""Order in which joints join the primary set and are pushed: arm 1's shoulder and elbow,
then arm 2's.  Growing from arm 1's shoulder gives the paper's own sets when the pushes are
clear: arm 1 for m = 2 (Example 1: arm 1 leads, arm 2 complies) and arm 1 plus arm 2's shoulder
for m = 3 (Example 2)."""

FREE_TRAVEL = 0.7
"""Least fraction of the commanded push a joint must travel to count as yielding."""

SHORTEST_JUDGED = 0.25
"""Least fraction of the commanded push its stiffness is judged over."""

EFFORT_NOISE_FLOOR = 0.05
"""N m: least effort noise assumed (a little above the torque sensors' default 0.02 N m)."""

SIGNIFICANCE = 3.0
"""Standard deviations of the held effort's noise that must fit in the gap between the yield
and block stiffness for one plain push to decide."""

NOISY_SCALE = 2
"""How much larger, and how much longer held, a push is when the effort noise is too large for
the plain push to tell a yield from a block (strong outside pushes)."""

Step = tuple[np.ndarray, np.ndarray]
"""One action of the search: the PAS mask (4,) int8 and the normalized move (4,)."""


def partitions(m: int) -> tuple[tuple[int, ...], ...]:
    """Every primary set of ``m`` joints (all C(4, m)), in the order the search tries them:
    lexicographic in :data:`JOINT_PREFERENCE`, so that sets holding arm 1 come first."""
    if not 1 <= m <= N_JOINTS:
        raise ValueError(f"a primary set has 1 to {N_JOINTS} joints, got {m}")
    return tuple(combinations(JOINT_PREFERENCE, m))


@dataclass
class PushRecord:
    """One push of a secondary joint while a primary set holds."""

    mobility: int  # the mobility assumed: the size of the primary set
    pas: tuple[int, ...]  # the primary set that held
    joint: int  # the secondary joint pushed
    sign: float  # the direction of the push
    travel: float  # rad: how far the pushed joint went
    fraction: float  # travel over the commanded push
    stiffness: float  # N m / rad: held effort rise per radian pushed
    stayed: float  # fraction of the travel still there after the release
    peak_effort: float  # N m: largest primary effort rise during the push
    quiet: bool  # whether the effort noise let this push decide alone
    verdict: str  # "under" (k yields: S loose), "over" (the efforts rose: S fixes it), "unclear"


def _verdict_of_pushes(pushes: list[PushRecord]) -> str:
    """What the pushes of one secondary joint say, in the order made: it yields if a push
    yielded and none was blocked; it is blocked only if it was blocked both ways (an object's
    joint limit blocks one way only)."""
    verdicts = [r.verdict for r in pushes]
    if "under" in verdicts and "over" not in verdicts:
        return "under"
    if len(verdicts) > 1 and all(v == "over" for v in verdicts):
        return "over"
    return "unclear"


def _verdict_of_set(verdicts: list[str]) -> str:
    """What the pushes of one primary set's secondary joints say together: loose if any
    secondary joint yields, determined ("over" for one joint more) if every one is blocked,
    else unclear."""
    if "under" in verdicts:
        return "under"
    if verdicts and all(v == "over" for v in verdicts):
        return "over"
    return "unclear"


@dataclass
class MobilitySearch:
    """A sub-policy: ``act(obs)`` returns actions until :attr:`result` is set.

    ``actuation`` is the robot's (``robot.actuation``): pushes are timed by its top speed and
    control period, and end early above its strain effort."""

    actuation: Actuation
    push_amplitude: float = 0.04  # rad: small against any joint range, large against noise
    push_speed: float = 0.1  # normalized mean speed of a push: slow, so inertia stays small
    settle_steps: int = 3  # steps the partition of a push holds still before it
    hold_steps: int = 4  # steps the push is held (twice as many when the efforts are noisy)
    release_steps: int = 4  # steps after the release before the pushed joint is read
    yield_stiffness: float = 20.0  # N m/rad: below it, the push left no lasting effort
    block_stiffness: float = 40.0  # N m/rad: above it, the chain resisted the push
    stay_fraction: float = 0.6  # released, a yielding joint keeps at least this share
    return_fraction: float = 0.5  # released, a blocked joint keeps less than this share
    effort_cap: float = 3.5  # N m: a push stops once its effort rise passes this
    max_pushes: int = 12  # test moves before the search settles for its best answer
    result: int | None = None
    pas: tuple[int, ...] | None = None  # the primary set that fixed the chain at the result
    records: list[PushRecord] = field(default_factory=list)

    def __post_init__(self) -> None:
        for name in ("push_amplitude", "push_speed", "yield_stiffness", "block_stiffness",
                     "effort_cap"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.yield_stiffness > self.block_stiffness:
            raise ValueError("yield_stiffness must not exceed block_stiffness")
        self._plan = self._search()
        self._started = False
        self._noise: list[float] = []  # N m: effort std of each primary joint in each hold

    def _effort_noise(self, efforts: list[np.ndarray], primary: np.ndarray) -> float:
        """N m: the effort noise, the median of the primary joints' effort std over the holds
        before every push so far (one joint's hold still ringing from the push before is one
        value of many)."""
        spread = np.std(np.asarray(efforts), axis=0, ddof=1)
        self._noise.extend(float(v) for v in spread[primary])
        return max(float(np.median(self._noise)), EFFORT_NOISE_FLOOR)

    @property
    def done(self) -> bool:
        return self.result is not None

    @property
    def push_steps(self) -> int:
        """Steps of one push: its amplitude at ``push_speed`` of the arms' top speed."""
        act = self.actuation
        return max(int(round(self.push_amplitude / (self.push_speed * act.max_speed
                                                    * act.control_period))), 2)

    def act(self, obs: Observation) -> dict[str, np.ndarray] | None:
        """The next action of the search, or None once the mobility is decided."""
        if self.done:
            return None
        try:
            pas, move = self._plan.send(obs) if self._started else next(self._plan)
        except StopIteration:
            return None
        self._started = True
        return {"pas": pas.astype(np.int8), "move": np.asarray(move, dtype=np.float32)}

    # -- the search: a generator that yields actions and receives the observation after each

    def _search(self) -> Generator[Step, Observation, None]:
        obs = yield (pas_mask(JOINT_PREFERENCE[:1]), np.zeros(N_JOINTS))
        self._obs = obs
        size = 1
        chosen: tuple[int, ...] = JOINT_PREFERENCE[:1]
        tried: dict[int, list[tuple[int, ...]]] = {1: [chosen]}
        while True:
            verdict, freed = yield from self._judge(chosen)
            if verdict == "over":
                self._finish(size, chosen)
                return
            if verdict == "under" and size < MAX_MOBILITY:
                size, chosen = size + 1, tuple(sorted((*chosen, freed)))
                tried.setdefault(size, []).append(chosen)
                continue
            # Unclear, or a loose set of the largest size (a near-singular choice): the next
            # set of this size.
            untried = [s for s in partitions(size) if s not in tried[size]]
            if untried and len(self.records) < self.max_pushes:
                chosen = untried[0]
                tried[size].append(chosen)
                continue
            self._finish(size, self._best_set(size))
            return

    def _finish(self, mobility: int, joints: tuple[int, ...]) -> None:
        self.pas = joints
        self.result = mobility

    def _best_set(self, size: int) -> tuple[int, ...]:
        """Of the sets of ``size`` pushed, the one whose pushes were most often blocked."""
        sets = [r.pas for r in self.records if r.mobility == size]
        if not sets:
            return partitions(size)[0]
        return max(dict.fromkeys(sets), key=lambda s: sum(
            r.verdict == "over" for r in self.records if r.pas == s))

    def _judge(self, joints: tuple[int, ...]) -> Generator[Step, Observation, tuple[str, int]]:
        """Push each secondary joint of the primary set ``joints`` until one yields; the set's
        verdict and the joint that yielded (or -1).

        Each joint is pushed both ways unless the first push plainly yields: a block counts
        only when it holds both ways, and when the efforts are noisy (strong outside pushes) a
        yield only when the push the other way was not blocked."""
        verdicts = []
        for k in JOINT_PREFERENCE:
            if k in joints:
                continue
            pushes: list[PushRecord] = []
            for sign in (1.0, -1.0):
                record = yield from self._move(joints, k, sign)
                self.records.append(record)
                pushes.append(record)
                if record.verdict == "under" and record.quiet:
                    break  # a plain yield: no need to push the other way
            verdict = _verdict_of_pushes(pushes)
            if verdict == "under":
                return "under", k
            verdicts.append(verdict)
            if verdict == "unclear" and len(self.records) >= self.max_pushes:
                break
        return _verdict_of_set(verdicts), -1

    def _move(self, joints: tuple[int, ...], k: int,
              sign: float) -> Generator[Step, Observation, PushRecord]:
        """Push secondary joint ``k`` by ``sign`` times the amplitude while ``joints`` hold,
        hold it there, release it, and judge what the chain did."""
        act = self.actuation
        pushing = pas_mask((*joints, k))
        primary = pushing.astype(bool)
        direction = np.zeros(N_JOINTS)
        direction[k] = sign
        still = np.zeros(N_JOINTS)
        efforts = []
        obs = self._obs
        for _ in range(self.settle_steps):
            obs = yield (pushing, still)
            efforts.append(np.asarray(obs["joint_effort"], dtype=float))
        baseline = np.mean(efforts, axis=0)
        noise = self._effort_noise(efforts, primary)
        # Quiet: the held effort's noise (a mean over hold_steps against one over the settle)
        # is a small part of the stiffness gap at the plain amplitude.  Noisy efforts (strong
        # outside pushes): a push twice as large (at twice the speed), held twice as long.
        quiet = (SIGNIFICANCE * noise * np.sqrt(2.0 / self.hold_steps) / self.push_amplitude
                 < self.block_stiffness - self.yield_stiffness)
        scale = 1 if quiet else NOISY_SCALE
        amplitude = self.push_amplitude * scale
        start = np.asarray(obs["joint_pos"], dtype=float)
        # A raised-cosine speed profile: the move starts and ends gently.
        n = self.push_steps
        profile = 1.0 - np.cos(2.0 * np.pi * (np.arange(n) + 0.5) / n)
        profile *= amplitude / (profile.sum() * act.max_speed * act.control_period)
        peak = 0.0
        recent: list[np.ndarray] = []
        for speed in profile:
            obs = yield (pushing, speed * direction)
            effort = np.asarray(obs["joint_effort"], dtype=float)
            recent = [*recent[-2:], effort]
            rise = float(np.abs(np.mean(recent, axis=0) - baseline)[primary].max())
            peak = max(peak, rise)
            if ((rise > self.effort_cap and len(recent) > 1)  # one jolt alone does not count
                    or np.abs(effort)[primary].max() > act.strain_effort):
                break  # the chain resists: stop before it strains
        travel = self._along(obs, start, direction)
        holding = []
        for _ in range(self.hold_steps * scale):
            obs = yield (pushing, still)
            effort = np.asarray(obs["joint_effort"], dtype=float)
            holding.append(effort)
            if np.abs(effort)[primary].max() > act.strain_effort:
                break
        window = holding[1:] if len(holding) > 1 else holding  # the first step still settles
        static = float(np.abs(np.mean(window, axis=0) - baseline)[primary].max())
        pushed = self._along(obs, start, direction)
        # A push cut short at once (a stiff chain) is judged over SHORTEST_JUDGED of it, so
        # that the effort noise over a tiny travel does not pass for stiffness.
        moved = max(abs(pushed), abs(travel), SHORTEST_JUDGED * amplitude)
        stiffness = static / moved
        fraction = abs(travel) / amplitude
        for _ in range(self.release_steps):
            obs = yield (pas_mask(joints), still)
        stayed = self._along(obs, start, direction) / moved
        self._obs = obs
        if (fraction >= FREE_TRAVEL and stayed > self.stay_fraction
                and stiffness < self.yield_stiffness):
            verdict = "under"
        elif stiffness > self.block_stiffness and stayed < self.return_fraction:
            verdict = "over"
        else:
            verdict = "unclear"
        return PushRecord(len(joints), tuple(joints), k, sign, travel, fraction, stiffness,
                          stayed, peak, bool(quiet), verdict)

    @staticmethod
    def _along(obs: Observation, start: np.ndarray, direction: np.ndarray) -> float:
        """rad: how far the joints moved from ``start`` along the unit-peak ``direction``."""
        q = np.asarray(obs["joint_pos"], dtype=float)
        return float(np.dot(q - start, direction) / np.dot(direction, direction))
