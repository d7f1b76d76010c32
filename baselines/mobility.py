"""The paper's mobility search (section 3.2), which the paper itself never simulated.

Start from the conservative assumption p = 0 (mobility m0 = 2r - d = 1), pick a primary
actuator set of m joints and test it:

1. *hold*: the PAS holds still for ``hold_steps``; the secondary (zero-torque) joints are
   watched.  Too few primary joints leave the chain loose, and the small disturbances every
   real object feels make it drift: a large displacement of a secondary joint means
   under-constrained.
2. *probe*: the PAS makes a small back-and-forth displacement (``probe_amplitude``) in both
   directions.  Too many primary joints fight the closure: the joints barely move while their
   efforts climb (over-constrained).  A chain that follows in at least one direction is not
   over-constrained (one blocked direction is a joint limit of the object).

A PAS that drifts is retried with the next choice (a poor choice may be nearly singular and
let the chain sway although it is determined); when every choice of size m drifts, p grows by
one.  A PAS that is blocked is not trusted alone either (it may be singular, or meet an object
limit both ways): every choice of that size is tested and the majority verdict decides.
A loose test stops as soon as the drift is plain, so the chain never wanders far.  The
probe also returns to where it started: a determined chain's secondary joints come back with
it, a loose chain's do not (non-repeatable displacements count as under-constrained).  The
first m whose PAS holds and follows the probe is the mobility; if the probe says
over-constrained, the mobility is m - 1.
Efforts above the back-off level end a probe early, so the search never forces the chain.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..constants import N_JOINTS
from ..identification.kinematics import Actuation
from .motion import PAS_CHOICES, pas_mask

PROBE_PATTERN = np.array([1.0, -0.6, -0.8, 0.4])
"""Relative speeds of the probed joints: generic on purpose.  A symmetric pattern such as
(+1, -1, +1, -1) moves two identical arms' hands alike, which every object allows."""

MAX_MOBILITY = 3
"""Largest mobility searched (p = 2 hidden joints; with p > d the chain cannot be explored)."""


@dataclass
class TestRecord:
    mobility: int
    pas: tuple[int, ...]
    drift: float  # rad: largest secondary-joint excursion during the hold
    travel: float  # fraction of the commanded probe displacement achieved (best direction)
    peak_effort: float  # N m
    verdict: str  # "under", "over" or "consistent"


def _level_verdict(verdicts: list[str]) -> str:
    """What the tests of one PAS size say together.

    Without an "over" the first consistent set decides.  One blocked set can be a singular
    choice or meet an object limit both ways, so once a set says "over" every choice of the
    size is tested and the most frequent verdict wins (ties: consistent, then over).
    """
    if "over" not in verdicts:
        return "consistent" if "consistent" in verdicts else "under"
    counts = {v: verdicts.count(v) for v in ("consistent", "over", "under")}
    return max(counts, key=lambda v: counts[v])  # dicts keep order: ties go to the first


@dataclass
class MobilitySearch:
    """A sub-policy: ``act(obs)`` returns actions until :attr:`result` is set.

    ``actuation`` is the robot's (``robot.actuation``): probes are timed by its speed and
    control period and end early above its strain effort."""

    actuation: Actuation
    settle_steps: int = 10
    hold_steps: int = 30
    drift_threshold: float = 0.01  # rad
    probe_amplitude: float = 0.06  # rad
    probe_speed: float = 0.25  # normalized
    return_steps: int = 25
    return_tolerance: float = 0.002  # rad
    travel_threshold: float = 0.4  # fraction of the commanded displacement
    choices_per_mobility: int = 3
    result: int | None = None
    pas: tuple[int, ...] | None = None  # the primary set that held the chain at the result
    records: list[TestRecord] = field(default_factory=list)

    def _least_loose(self, m: int) -> tuple[int, ...]:
        """Of the sets of size m tried, the one that drifted least."""
        tried = [r for r in self.records if r.mobility == m]
        return min(tried, key=lambda r: r.drift).pas if tried else PAS_CHOICES[m][0]

    def __post_init__(self) -> None:
        self._plan = self._tests()
        self._action: tuple[np.ndarray, np.ndarray] | None = None
        self._feedback = None

    @property
    def done(self) -> bool:
        return self.result is not None

    def act(self, obs: dict) -> dict[str, np.ndarray] | None:
        """The next action of the search, or None once the mobility is decided."""
        if self.done:
            return None
        try:
            pas, move = self._plan.send(obs) if self._action is not None else next(self._plan)
        except StopIteration:
            return None
        self._action = (pas, move)
        return {"pas": pas.copy(), "move": np.asarray(move, dtype=np.float32)}

    # A generator that yields actions and receives the observation that followed each.
    def _tests(self):
        obs = yield (pas_mask((0,)), np.zeros(N_JOINTS))  # first action: hold the shoulder
        for m in range(1, MAX_MOBILITY + 2):
            verdicts = []
            for joints in PAS_CHOICES[m][: self.choices_per_mobility]:
                record = yield from self._test(m, joints, obs)
                obs = self._last_obs
                self.records.append(record)
                verdicts.append(record.verdict)
                if record.verdict == "consistent" and "over" not in verdicts:
                    break  # one PAS that holds the chain and follows the probe is enough
            verdict = _level_verdict(verdicts)
            if verdict == "consistent" and m <= MAX_MOBILITY:
                self.result = m
                self.pas = next(r.pas for r in reversed(self.records)
                                if r.mobility == m and r.verdict == "consistent")
                return
            if verdict == "over" or m == MAX_MOBILITY + 1:
                # m = 4 (every joint primary) only serves to confirm that 3 was not too small.
                self.result = max(min(m - 1, MAX_MOBILITY), 1)
                self.pas = self._least_loose(self.result)
                return

    def _test(self, m: int, joints: tuple[int, ...], obs: dict):
        pas = pas_mask(joints)
        primary = pas.astype(bool)
        still = np.zeros(N_JOINTS)
        for _ in range(self.settle_steps):
            obs = yield (pas, still)
        start = np.asarray(obs["joint_pos"], dtype=float)
        low, high = start.copy(), start.copy()
        drift = 0.0
        for _ in range(self.hold_steps):
            obs = yield (pas, still)
            q = np.asarray(obs["joint_pos"], dtype=float)
            low, high = np.minimum(low, q), np.maximum(high, q)
            drift = float(np.max((high - low)[~primary])) if np.any(~primary) else 0.0
            if drift > self.drift_threshold:  # loose: no need to let it wander further
                self._last_obs = obs
                return TestRecord(m, joints, drift, float("nan"), 0.0, "under")
        # Probe: +A, back through 0 to -A, back to 0 (both directions, a joint limit blocks one).
        act = self.actuation
        steps = max(int(round(self.probe_amplitude / (self.probe_speed * act.max_speed
                                                      * act.control_period))), 1)
        signs = PROBE_PATTERN
        base = np.asarray(obs["joint_pos"], dtype=float)
        best_plus = best_minus = 0.0
        peak = 0.0
        for direction, count in ((1.0, steps), (-1.0, 2 * steps), (1.0, steps)):
            for _ in range(count):
                move = np.where(primary, direction * self.probe_speed * signs, 0.0)
                obs = yield (pas, move)
                effort = float(np.abs(np.asarray(obs["joint_effort"], dtype=float))[primary].max())
                peak = max(peak, effort)
                shift = ((np.asarray(obs["joint_pos"], dtype=float) - base)[primary]
                         / signs[primary])  # in units of the commanded displacement
                best_plus = max(best_plus, float(np.min(shift)))
                best_minus = max(best_minus, float(np.min(-shift)))
                if effort > act.strain_effort:  # back off: this direction strains the chain
                    break
        travel = max(best_plus, best_minus) / self.probe_amplitude
        # Bring the primary joints back to where the probe started (closed loop), then compare:
        # a determined chain's secondary joints are back too; a loose one's free motion has been
        # stirred by the probe and ends elsewhere.
        for _ in range(self.return_steps):
            q = np.asarray(obs["joint_pos"], dtype=float)
            error = np.where(primary, base - q, 0.0)
            if np.max(np.abs(error)) < self.return_tolerance:
                break
            step = act.max_speed * act.control_period
            obs = yield (pas, np.clip(error / step, -self.probe_speed, self.probe_speed))
        for _ in range(self.settle_steps // 2):
            obs = yield (pas, still)
        end = np.asarray(obs["joint_pos"], dtype=float)
        returned = float(np.max(np.abs(end - base)[~primary])) if np.any(~primary) else 0.0
        drift = max(drift, returned)
        if drift > self.drift_threshold:
            verdict = "under"
        elif travel < self.travel_threshold:
            verdict = "over"
        else:
            verdict = "consistent"
        self._last_obs = obs
        return TestRecord(m, joints, drift, travel, peak, verdict)
