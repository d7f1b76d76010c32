"""The measurement: forces on every substep, the online identifier, identification as the end of
an episode, the success accounting and the leak checks."""

from __future__ import annotations

import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import kinexplore.envs  # noqa: F401  (registers the ids)
from kinexplore.agents.evaluation.harness import _Record
from kinexplore.envs.linkage_env import LinkageEnv
from kinexplore.identification import chain_model, identify
from kinexplore.identification.online import OnlineIdentifier
from kinexplore.identification.scoring import ANGLE_TOLERANCE, POSITION_TOLERANCE, is_confident

ROOT = Path(__file__).resolve().parents[1]


class SubstepProbe:
    """Wraps a world's ``space.step`` to record the load of every substep it solves."""

    def __init__(self, world) -> None:
        self.world = world
        self.loads: list[tuple[float, float]] = []
        self._step = world.space.step
        world.space.step = self

    def __call__(self, dt: float) -> None:
        self._step(dt)
        self.loads.append(self.world.substep_load())


def _sticky_random(env: LinkageEnv, seed: int, steps: int):
    """2-4 joints driven hard for 10-30 steps at a time; yields (info, loads of the step)."""
    rng = np.random.default_rng(seed)
    probe = SubstepProbe(env.world)
    left, pas, move = 0, None, None
    for _ in range(steps):
        if left <= 0:
            pas = np.zeros(4, np.int8)
            pas[rng.choice(4, int(rng.integers(2, 5)), replace=False)] = 1
            move = rng.uniform(-1, 1, 4).astype(np.float32)
            left = int(rng.integers(10, 31))
        left -= 1
        probe.loads.clear()
        _, _, term, trunc, info = env.step({"pas": pas, "move": move})
        yield info, list(probe.loads), term or trunc


@pytest.mark.parametrize("linkage", ["scissors", "glasses", "random"])
def test_info_peaks_cover_every_substep(linkage):
    env = LinkageEnv(linkage, terminate_on_identified=False, damage_force=1e9,
                     damage_torque=1e9)
    env.reset(seed=3)
    substeps = env.world_config.substeps
    for info, loads, done in _sticky_random(env, 3, 120):
        assert len(loads) == substeps
        assert info["interaction_force"] >= max(f for f, _ in loads) - 1e-9
        assert info["interaction_torque"] >= max(t for _, t in loads) - 1e-9
        assert info["interaction_force"] == pytest.approx(max(f for f, _ in loads))
        if done:
            break


def test_the_grasps_carry_measured_wrenches():
    """A rigid bar has no hidden joint: every force it carries is a grasp's."""
    env = LinkageEnv(kinexplore.envs.Linkage("", {"a0": 0.3, "theta0": 0.2, "theta1": 3.0}),
                     terminate_on_identified=False, damage_force=1e9, damage_torque=1e9)
    env.reset(seed=0)
    peaks = [info["interaction_force"] for info, _, _ in _sticky_random(env, 0, 40)]
    assert max(peaks) > 1.0  # N: driving a rigid object with 2-4 servos loads the grasps


def test_damage_is_flagged_at_the_substep_of_the_crossing():
    limit = 40.0  # N
    env = LinkageEnv("glasses", terminate_on_identified=False, damage_force=limit,
                     damage_torque=1e9)
    env.reset(seed=1)
    for info, loads, done in _sticky_random(env, 1, 300):
        crossed = [k for k, (f, _) in enumerate(loads) if f > limit]
        if crossed:
            assert info["damaged"] and done
            assert env.world.damaged_substep == crossed[0] == len(loads) - 1
            assert info["reward_terms"]["damage"] < 0
            break
        assert not info["damaged"]
    else:
        pytest.fail("the sticky random drive never crossed 40 N")


def _smooth(env, pas, steps, amplitude=0.6):
    period = env.unwrapped.world_config.control_period
    for i in range(steps):
        move = amplitude * np.sin(2 * np.pi * i * period / np.array([4.0, 5.0, 6.0, 7.0])
                                  + np.arange(4))
        obs, reward, term, trunc, info = env.step(
            {"pas": np.array(pas, np.int8), "move": (move * pas).astype(np.float32)})
        yield i + 1, obs, info, term, trunc


def test_a_confident_identification_ends_the_episode():
    env = gym.make("kinexplore/Scissors-v0")
    env.reset(seed=0)
    end = None
    for step, _, info, term, trunc in _smooth(env, [1, 1, 0, 0], 500):
        posterior = env.unwrapped.identifier.posterior
        assert info["identified"] == posterior.confident
        if term or trunc:
            end = (step, term, trunc, info)
            break
    assert end is not None
    step, term, trunc, info = end
    assert term and not trunc and info["identified"] and not info["damaged"]
    assert is_confident(posterior.probability, posterior.structure, posterior.std_array())
    assert info["reward_terms"]["identification"] > 0  # right: the success bonus
    env.close()
    # without termination the episode goes on past the identification
    env = gym.make("kinexplore/Scissors-v0", terminate_on_identified=False)
    env.reset(seed=0)
    ends = [term for s, _, _, term, _ in _smooth(env, [1, 1, 0, 0], step + 20)]
    assert not any(ends)
    env.close()


def test_the_belief_changes_at_every_step_while_the_chain_moves():
    env = gym.make("kinexplore/Glasses-v0", terminate_on_identified=False)
    env.reset(seed=2)
    last = None
    changed = moved = 0
    for step, obs, _, _, _ in _smooth(env, [1, 1, 1, 0], 150):
        belief = np.concatenate([obs["structure_probs"], obs["estimate"], obs["std"]])
        if step > 20:
            moved += 1
            changed += last is not None and not np.array_equal(belief, last)
        last = belief
    assert changed == moved
    env.close()


def _chain(structure, seed, n=300, noise=1e-4):
    rng = np.random.default_rng(seed)
    model = chain_model(structure)
    x = np.where(model.angle_params, rng.uniform(-np.pi, np.pi, model.n_params),
                 rng.uniform(0.1, 0.3, model.n_params))
    x = model.canonical(x)[0]
    t = np.linspace(0.0, 1.0, n)
    q = np.zeros((n, model.p))
    for j in range(model.p):
        span = 1.0 if model.angle_joints[j] else 0.1  # rad or m
        q[:, j] = span * np.sin(2 * np.pi * t * (1 + 0.7 * j) + rng.uniform(0, 6))
    return x, model.predict(x, q) + rng.normal(0.0, noise, (n, 3))


@pytest.mark.parametrize("structure", ["", "R", "P", "RR", "RP", "PR"])
def test_the_online_estimate_matches_the_batch_fit(structure):
    x, z = _chain(structure, seed=7)
    ident = OnlineIdentifier(("", "R", "P", "RR", "RP", "PR"), (1e-4, 1e-4))
    joints = np.arange(len(z))[:, None] * np.full(4, 0.01)  # the arms move at every sample
    for zi, qi in zip(z, joints, strict=True):
        ident.add(zi, qi)
    posterior = ident.posterior
    assert posterior.structure == structure and posterior.probability > 0.99
    if not structure:
        return
    batch = identify(z, structure, x0=x, noise=(1e-4, 1e-4), warn=False)
    model = chain_model(structure)
    diff = model.parameter_errors(posterior.x(), batch.x)
    assert np.all(diff <= 0.1 * np.where(model.angle_params, ANGLE_TOLERANCE,
                                         POSITION_TOLERANCE))
    np.testing.assert_allclose(posterior.std_array(), batch.std, rtol=0.2)


def test_the_observation_length_does_not_depend_on_the_hidden_object():
    sizes = set()
    for linkage in ("scissors", "glasses", "random"):
        env = LinkageEnv(linkage)
        for seed in range(5):
            obs, _ = env.reset(seed=seed)
            sizes.add(obs["structure_probs"].shape)
        sizes.add(env.observation_space["structure_probs"].shape)
    assert sizes == {(6,)}


def test_no_agent_or_wrapper_reads_the_estimate_error():
    """``info["estimate_error"]`` is the truth's verdict: only the harness may read it."""
    allowed = {ROOT / "agents" / "evaluation" / "harness.py", ROOT / "envs" / "linkage_env.py"}
    pattern = re.compile(r"""["']estimate_error["']""")
    readers = [p.relative_to(ROOT).as_posix()
               for folder in ("agents", "baselines", "cli", "envs", "identification")
               for p in (ROOT / folder).rglob("*.py")
               if p not in allowed and pattern.search(p.read_text())]
    assert readers == []


def test_dataclass_arguments_accept_dicts():
    env = gym.make("kinexplore/Scissors-v0", disturbance={"force": 0.0, "torque": 0.0},
                   world={"substeps": 5, "dt": 0.008}, physics={"max_speed": 1.0})
    u = env.unwrapped
    assert u.disturbance.force == 0.0 and u.world_config.substeps == 5
    assert u.physics.max_speed == 1.0
    with pytest.raises(TypeError, match="unknown field"):
        gym.make("kinexplore/Scissors-v0", noise={"bogus": 1.0})


def test_the_record_judges_identifications():
    def info(identified=False, damaged=False, error=0.25):
        return {"interaction_force": 1.0, "interaction_torque": 0.1, "closure_drift": 0.0,
                "damaged": damaged, "physics_failure": "", "identified": identified,
                "estimate_error": error}

    record = _Record()
    for i in info(), info(error=5e-4), info(identified=True, error=4e-4):
        record.add(i)
    assert record.identified_step == 3 and record.first_within == 2
    assert not record.damaged_before_identification
    damaged_first = _Record()
    for i in info(damaged=True), info(identified=True):
        damaged_first.add(i)
    assert damaged_first.damaged_before_identification and damaged_first.identified_step == 2


@pytest.mark.parametrize(("recording", "truth"), [
    ("pr_chain_rr_trap.npz", "PR"),  # paper-pipeline, Linkage-v0 seed 1018
    ("rr_chain_pr_trap.npz", "RR"),  # info-seeking, Linkage-v0 seed 1080
    ("rp_chain_rr_mimic.npz", "RP"),  # info-seeking, Linkage-v0 seed 5
])
def test_a_stuck_true_structure_blocks_a_false_claim(recording, truth):
    """Relative poses recorded from episodes where the true structure's fit sat in a local
    minimum while a wrong one led: the PR chain's PR fit, with RR (one constant more flexible)
    leading; the RR chain's RR fit, which led with a poor fit until a restart of the others
    handed the lead to PR; the RP chain's RP fit diverged while RR mimicked the slide with
    links 18 m long.  Before a claim, and whenever the leader fits poorly or leaves a constant
    undetermined, every rival that fits worse is restarted, so no wrong structure is claimed
    and the true one leads by the end of the recording."""
    data = np.load(ROOT / "tests" / "data" / recording)
    ident = OnlineIdentifier(tuple(str(c) for c in data["candidates"]), tuple(data["noise"]))
    for z, joints, cov in zip(data["z"], data["joints"], data["covariance"], strict=True):
        ident.add(z, joints, cov)
        posterior = ident.posterior
        assert not (posterior.confident and posterior.structure != truth), posterior
    assert ident.posterior.structure == truth
