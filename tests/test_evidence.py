"""Evidence that a joint is absent, not merely stuck (kinexplore.identification.online.evidence):
the breakaway prior, the loads held at every place a joint could be, and the judge built on them
(LinkageEnv(breakaway_evidence=True))."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.agents.evaluation.harness import play_episode, run_episode
from kinexplore.agents.names import agent_factory
from kinexplore.identification.chain import DEFAULT_CANDIDATES
from kinexplore.identification.online.evidence import (
    STATIC_LOAD_ERROR,
    BreakawayPrior,
    JointLoads,
    _extensions,
)

PRIOR = BreakawayPrior(revolute=(0.03, 0.3), slide=(0.3, 2.5), ratio=(1.2, 2.0),
                       lengths=(0.12, 0.3))
"""Joints anywhere within 0.12-0.3 m of their grasp, slides along any axis."""
FRICTION = "kinexplore/LinkageFriction-v1"


def test_the_stuck_probability_is_the_priors_tail():
    rng = np.random.default_rng(0)
    for revolute, (lo, hi) in ((True, PRIOR.revolute), (False, PRIOR.slide)):
        breakaway = rng.uniform(lo, hi, 200_000) * rng.uniform(*PRIOR.ratio, 200_000)
        for load in np.linspace(0.0, PRIOR.largest(revolute), 9):
            expected = float(np.mean(breakaway > load))
            assert PRIOR.stuck_probability(revolute, float(load)) == pytest.approx(expected,
                                                                                   abs=0.01)
        assert PRIOR.stuck_probability(revolute, 0.0) == 1.0
        assert PRIOR.stuck_probability(revolute, PRIOR.largest(revolute)) == 0.0


def test_bad_priors_are_refused():
    with pytest.raises(ValueError, match="ratio"):
        BreakawayPrior((0.1, 0.2), (1.0, 2.0), (0.5, 2.0), (0.1, 0.3))
    with pytest.raises(ValueError, match="lengths"):
        BreakawayPrior((0.1, 0.2), (1.0, 2.0), (1.0, 2.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="first_grasp"):
        BreakawayPrior((0.1, 0.2), (1.0, 2.0), (1.0, 2.0), (0.1, 0.3), first_grasp=())


def test_each_richer_candidate_knows_which_of_its_joints_must_stick():
    ways = {(DEFAULT_CANDIDATES[s], DEFAULT_CANDIDATES[r]): w
            for s, r, w in _extensions(DEFAULT_CANDIDATES)}
    assert ways[("", "R")] == [((True, 0),)]
    assert ways[("", "P")] == [((False, 0),)]
    assert ways[("R", "RR")] == [((True, 0),), ((True, 1),)]  # either joint may be the stuck one
    assert ways[("R", "RP")] == [((False, 1),)]  # RP's slide sits on arm 2's link
    assert ways[("P", "RP")] == [((True, 0),)]
    assert ways[("", "RR")] == [((True, 0), (True, 1))]
    assert ("R", "P") not in ways and ("RR", "RP") not in ways  # same joint count: the fit


def test_a_pure_moment_loads_every_place_and_no_axis():
    loads = JointLoads(DEFAULT_CANDIDATES, PRIOR)
    loads.add(np.array([0.2, 0.1, 0.3]), np.array([0.0, 0.0, 2.0]), 0.0)
    least = loads.least_loads()
    assert least[:, 0] == pytest.approx(2.0 - STATIC_LOAD_ERROR[1])  # both frames, revolute
    assert np.all(least[:, 1] <= 0.0)  # no force along any axis
    assert loads.stuck_probability(True, 0) == 0.0 and loads.stuck_probability(False, 0) == 1.0


def test_a_force_leaves_its_line_of_action_unloaded():
    loads = JointLoads(DEFAULT_CANDIDATES, PRIOR)
    loads.add(np.array([0.3, 0.0, 0.0]), np.array([0.0, 50.0, 0.0]), 0.0)  # along x = 0.3
    assert loads.stuck_probability(True, 0) == 1.0  # points on that line carry no moment
    loads.add(np.array([0.3, 0.0, 0.0]), np.array([50.0, 0.0, 0.0]), 0.0)  # along y = 0
    assert loads.stuck_probability(True, 0) == 1.0  # (0.3, 0) is on both lines
    assert loads.stuck_probability(False, 0) == 0.0  # 50 N along x and along y: every axis


def test_reweighing_moves_the_simpler_fit_to_its_stuck_rivals():
    loads = JointLoads(DEFAULT_CANDIDATES, PRIOR)
    rigid_fits = np.array([1.0, 0, 0, 0, 0, 0])
    assert loads.reweigh(rigid_fits) == pytest.approx(np.full(6, 1 / 6))  # nothing loaded
    for phi in np.linspace(0, np.pi, 12):  # strong loads in every direction, and moments
        force = 60.0 * np.array([np.cos(phi), np.sin(phi), 0.0])
        loads.add(np.zeros(3), force + np.array([0.0, 0.0, 3.0]), 0.01)
        loads.add(np.zeros(3), force - np.array([0.0, 0.0, 3.0]), 0.01)
    assert loads.reweigh(rigid_fits)[0] == pytest.approx(1.0)


class OneJoint:
    """Drives arm 1's shoulder only, back and forth: the chain moves, but nothing loads a
    hidden joint past the disturbance."""

    def reset(self) -> None:
        self.t = 0

    def found_mobility(self) -> int | None:
        return None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.t = getattr(self, "t", 0) + 1
        sign = 1.0 if (self.t // 25) % 2 == 0 else -1.0
        return {"pas": np.array([1, 0, 0, 0], dtype=np.int8),
                "move": np.array([0.6 * sign, 0, 0, 0], dtype=np.float32)}, None


def one_joint_episode(evidence: bool):
    env = gym.make(FRICTION, structures=("P",), breakaway_evidence=evidence,
                   max_episode_steps=150)
    return play_episode(env, OneJoint(), "one-joint", FRICTION, seed=0)


def test_a_joint_never_loaded_is_never_claimed_absent():
    plain = one_joint_episode(evidence=False)
    assert plain.true_structure == "P"
    assert plain.false_identification and plain.found_structure == ""  # the old judge: rigid
    judged = one_joint_episode(evidence=True)
    assert judged.identified_step is None and not judged.false_identification
    assert judged.steps == 150  # an honest budget run


def test_loads_past_the_largest_breakaway_let_a_rigid_object_be_claimed():
    env_kwargs = {"structures": ("",), "breakaway_evidence": True}
    _, factory = agent_factory("random+shield")
    episode = run_episode(factory, "random+shield", FRICTION, seed=14, env_kwargs=env_kwargs)
    assert episode.true_structure == "" and episode.success


def test_frictionless_environments_take_no_loads():
    env = gym.make("kinexplore/Linkage-v0", breakaway_evidence=True)
    assert env.unwrapped.prior.breakaway() is None
    assert env.unwrapped.identifier._loads is None


@pytest.mark.parametrize("old", ["kinexplore/LinkageFriction-v0", "kinexplore/LinkageHard-v0",
                                 "kinexplore/LinkageFrictionFlat-v0",
                                 "kinexplore/LinkageHardFlat-v0"])
def test_the_v0_tiers_name_their_successor(old):
    new = old.replace("-v0", "-v1")
    with pytest.warns(DeprecationWarning), pytest.raises(gym.error.DeprecatedEnv, match=new):
        gym.make(old)
    assert gym.make(new).unwrapped.identifier._loads is not None  # judged with the evidence


def test_the_evidence_judge_is_the_default_where_joints_may_stick():
    assert gym.make("kinexplore/LinkageFragile-v0").unwrapped.identifier._loads is None
    assert gym.make("kinexplore/LinkageOOD-v0").unwrapped.identifier._loads is None
