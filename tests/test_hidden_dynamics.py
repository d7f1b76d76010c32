"""The hidden dynamics act as documented: stiction, sliding friction, stops and fragility."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import kinexplore.envs  # noqa: F401  (registers the ids)
from kinexplore.envs.dynamics import Friction, HiddenDynamics
from kinexplore.envs.linkage_env import LinkageEnv
from kinexplore.envs.registration import TIER_IDS
from kinexplore.envs.world import World, slip

STILL = {"force": 0.0, "torque": 0.0}  # no disturbance: the physics depends on the actions only
FRICTION = {"revolute": (0.2, 0.2), "slide": (1.0, 1.0), "stiction": (1.5, 1.5)}
"""Fixed ranges, so that each joint's friction is known: 0.2 N m or 1 N, stiction 1.5 times."""


def _free_object(structure: str, dynamics: dict, seed: int = 0) -> tuple[LinkageEnv, World]:
    """An env's world with the arms taken away: the object's links alone, joined by its
    hidden joints, so that a load applied across a joint is carried by that joint alone."""
    linkage = "scissors" if structure == "R" else "random"
    env = LinkageEnv(linkage, structures=(structure,), dynamics=dynamics, disturbance=STILL)
    env.reset(seed=seed)
    world = env._sim()
    arms = set(world.bodies[:4])
    world.space.remove(*[c for c in world.space.constraints if c.a in arms or c.b in arms])
    world.space.remove(*arms)
    return env, world


def _load_joint(world: World, load: float, substeps: int) -> float:
    """Apply ``load`` across hidden joint 0 for ``substeps`` (a couple in N m for a revolute
    joint, opposite forces in N along a slide's axis); the joint's change."""
    a, b = world.object_bodies[:2]
    info = world._joint_info[0]
    q0 = world.object_joints()[0]
    dt = world.config.dt
    for _ in range(substeps):
        if hasattr(info, "axis"):
            c, s = math.cos(a.angle), math.sin(a.angle)
            ux, uy = info.axis
            axis = (c * ux - s * uy, s * ux + c * uy)
            point = b.local_to_world(info.anchor)  # on the axis: one line, no couple
            a.apply_force_at_world_point((-load * axis[0], -load * axis[1]), point)
            b.apply_force_at_world_point((load * axis[0], load * axis[1]), point)
        else:
            a.torque, b.torque = load, -load
        world.space.step(dt)
        slip(world.clutches, dt)
    return float(world.object_joints()[0] - q0)


@pytest.mark.parametrize("structure", ["R", "P"])
def test_a_stuck_joint_needs_its_stiction_to_move(structure):
    env, world = _free_object(structure, {"friction": FRICTION})
    stiction = env.dynamics.stiction[0]
    assert stiction == pytest.approx(1.5 * env.dynamics.friction[0])
    assert abs(_load_joint(world, 0.97 * stiction, 200)) < 1e-6  # holds
    assert abs(_load_joint(world, 1.03 * stiction, 50)) > 1e-3  # breaks loose


@pytest.mark.parametrize("structure", ["R", "P"])
def test_a_slipping_joint_slides_against_its_lower_friction_then_sticks(structure):
    env, world = _free_object(structure, {"friction": FRICTION})
    friction, stiction = env.dynamics.friction[0], env.dynamics.stiction[0]
    _load_joint(world, 1.05 * stiction, 20)
    # between friction and stiction: a stuck joint would hold, a slipping one keeps going
    first = _load_joint(world, 0.5 * (friction + stiction), 10)
    second = _load_joint(world, 0.5 * (friction + stiction), 10)
    assert abs(first) > 1e-3 and abs(second) > 1e-3  # still sliding (a stuck one: < 1e-6)
    _load_joint(world, 0.5 * friction, 200)  # below the friction: it comes to rest
    assert abs(_load_joint(world, 0.9 * stiction, 100)) < 1e-6  # and sticks again


def test_frictionless_joints_move_under_a_small_load():
    _, world = _free_object("R", {})
    assert not world.clutches
    assert abs(_load_joint(world, 0.01, 50)) > 1e-3


@pytest.mark.parametrize("structure", ["R", "P"])
def test_a_stop_holds(structure):
    half = 0.3 if structure == "R" else 0.02  # rad, m
    stops = {"revolute": (half, half)} if structure == "R" else {"slide": (2 * half, 2 * half)}
    env, world = _free_object(structure, {"stops": stops})
    lo, hi = env.linkage.joint_limits[0]
    assert hi - lo == pytest.approx(2 * half)
    assert env.linkage.nominal[0] == pytest.approx(0.5 * (lo + hi))
    load = 1.0 if structure == "R" else 5.0  # N m, N
    _load_joint(world, load, 500)
    q = world.object_joints()[0]
    assert abs(q - hi) < 2e-3 or abs(q - lo) < 2e-3, (q, lo, hi)
    assert lo - 2e-3 < q < hi + 2e-3


def _over_constrained(env: LinkageEnv, steps: int) -> list[dict]:
    """Drive every arm joint against the closure (loads rise step by step)."""
    move = np.array([1.0, -1.0, 1.0, 1.0], np.float32)
    infos = []
    for _ in range(steps):
        *_, term, _, info = env.step({"pas": np.ones(4, np.int8), "move": move})
        infos.append(info)
        if term:
            break
    return infos


def test_a_fragile_object_breaks_at_its_own_threshold_on_the_substep():
    strong = LinkageEnv("scissors", terminate_on_identified=False, damage_force=1e9,
                        damage_torque=1e9, disturbance=STILL)
    strong.reset(seed=2)
    peaks = [i["interaction_force"] for i in _over_constrained(strong, 60)]  # 16-21 N
    thresholds = []
    for seed in (2, 3):
        env = LinkageEnv("scissors", terminate_on_identified=False, disturbance=STILL,
                         dynamics={"fragility": {"force": (15.0, 20.0), "torque": (1e6, 1e6)}})
        env.reset(seed=seed)
        if seed == 3:  # another object: another threshold
            assert env.damage_force not in thresholds
            continue
        own = env.dynamics.damage_force
        thresholds.append(own)
        assert 15.0 <= own <= 20.0 and env.damage_force == own
        infos = _over_constrained(env, 60)
        # the object breaks at the first step whose load crosses its own threshold
        first = next(k for k, peak in enumerate(peaks) if peak > own)
        assert len(infos) == first + 1 and infos[-1]["damaged"]
        assert not any(i["damaged"] for i in infos[:-1])
        world = env._sim()
        assert world.damaged_substep is not None  # the step stopped at the crossing substep
        assert world.substep_load()[0] > own >= max(i["interaction_force"] for i in infos[:-1])


REWARD_SUM_TOLERANCE = 1e-7
"""Of the 60 rewards' sum (about 9): the reward reads the identifier's least-squares belief,
whose last bits follow the CPU's BLAS kernels (the same code and pins gave sums 1.6e-9 apart on
two machines), while any change to the belief or the reward moves the sum by 1e-4 or more."""


def test_defaults_change_no_episode():
    """The joints recorded before the hidden dynamics existed (60 steps of sampled actions),
    and the rewards, which read the identifier's belief, since its std includes model error."""
    recorded = {
        ("kinexplore/Scissors-v0", 3): ([0.06647096574306488, -1.7269859313964844,
                                         -0.14544862508773804, 1.8003000020980835],
                                        9.338647484029826),
        ("kinexplore/Glasses-v0", 0): ([0.3192925751209259, -1.9829224348068237,
                                        -0.33873632550239563, 2.043041706085205],
                                       9.294474492837315),
        ("kinexplore/Linkage-v0", 3): ([-0.1596791297197342, -1.7539995908737183,
                                        0.06329840421676636, 1.759023904800415],
                                       9.08693461193258),
    }
    for (env_id, seed), (joint_pos, total) in recorded.items():
        env = gym.make(env_id)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        rewards = []
        for _ in range(60):
            obs, reward, term, trunc, _ = env.step(env.action_space.sample())
            rewards.append(reward)
            assert not (term or trunc)
        np.testing.assert_allclose(obs["joint_pos"], joint_pos, rtol=0, atol=1e-9)
        assert sum(rewards) == pytest.approx(total, abs=REWARD_SUM_TOLERANCE)
        assert not env.unwrapped.world.clutches


def test_dynamics_config_is_validated():
    assert HiddenDynamics(friction=True).friction == Friction()
    parsed = HiddenDynamics(**{"friction": {"revolute": [0.1, 0.2]}})
    assert parsed.friction is not None and parsed.friction.revolute == (0.1, 0.2)
    with pytest.raises(TypeError, match="unknown field"):
        LinkageEnv("random", dynamics={"frictions": True})
    with pytest.raises(TypeError, match="unknown field"):
        LinkageEnv("random", dynamics={"friction": {"revolut": (0.1, 0.2)}})
    with pytest.raises(ValueError, match="friction.stiction"):
        HiddenDynamics(friction={"stiction": (0.5, 2.0)})  # stiction below the friction
    with pytest.raises(ValueError, match="fragility.force"):
        HiddenDynamics(fragility={"force": (100.0, 50.0)})
    with pytest.raises(ValueError, match="stops.revolute"):
        HiddenDynamics(stops={"revolute": (0.1,)})


def test_the_truth_is_never_observed():
    """Two objects that differ only in their hidden dynamics give the same first observation
    (the observation is the sensors and the belief; the dynamics act through motion only)."""
    a = LinkageEnv("scissors", dynamics={"fragility": {"force": (50.0, 50.0)}})
    b = LinkageEnv("scissors", dynamics={"fragility": {"force": (140.0, 140.0)}})
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    assert a.dynamics != b.dynamics
    assert all(np.array_equal(oa[k], ob[k]) for k in oa)


@pytest.mark.parametrize("env_id", TIER_IDS)
def test_tiers_draw_their_distributions(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    spec = env.unwrapped.dynamics_spec
    drawn = env.unwrapped.dynamics
    for seed in range(1, 4):
        env.reset(seed=seed)
        truth = env.unwrapped.dynamics
        if spec.fragility is not None:
            assert spec.fragility.force[0] <= truth.damage_force <= spec.fragility.force[1]
            assert truth.damage_force != drawn.damage_force
        if spec.friction is not None and env.unwrapped.linkage.p:
            assert all(s >= f > 0 for f, s in zip(truth.friction, truth.stiction, strict=True))
        if spec.friction is None:
            assert not truth.has_friction


@pytest.mark.parametrize("env_id", TIER_IDS)
def test_tiers_run_in_the_native_vector_env(env_id):
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                        batch_physics=True)
    venv.reset(seed=0)
    venv.action_space.seed(0)
    for _ in range(5):
        obs, *_ = venv.step(venv.action_space.sample())
    assert venv.observation_space.contains(obs)
    venv.close()


def test_batched_physics_keeps_the_friction_of_each_object():
    """Worlds with clutches stepped in one shared Space follow their own envs exactly."""
    kwargs = {"linkage": "random", "dynamics": {"friction": True, "fragility": True},
              "max_episode_steps": None}
    venv = gym.make_vec("kinexplore/Linkage-v0", num_envs=3,
                        vectorization_mode="vector_entry_point", batch_physics=True, **kwargs)
    singles = [gym.make("kinexplore/Linkage-v0", **kwargs).unwrapped for _ in range(3)]
    venv.reset(seed=10)
    for i, env in enumerate(singles):
        env.reset(seed=10 + i)
    assert any(env.world.clutches for env in singles)
    rng = np.random.default_rng(0)
    live = [True] * 3
    for _ in range(15):
        pas = rng.integers(0, 2, (3, 4)).astype(np.int8)
        move = rng.uniform(-1, 1, (3, 4)).astype(np.float32)
        obs, _, terminated, truncated, _ = venv.step({"pas": pas, "move": move})
        for i, env in enumerate(singles):
            if live[i]:  # until its episode ends (then the vector env resets it)
                single, *_ = env.step({"pas": pas[i], "move": move[i]})
                assert np.array_equal(single["joint_pos"], obs["joint_pos"][i])
                live[i] = not (terminated[i] or truncated[i])
    assert any(live)
    venv.close()
