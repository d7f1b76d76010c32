"""Scripted agents: the mobility search, the paper's pipeline, and what agents may see."""

from __future__ import annotations

import gc
import json

import gymnasium as gym
import numpy as np
import pytest

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.agents.evaluation.harness import make_agent, play_episode
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.cli import main
from kinexplore.identification import DualArmRobot

SEARCH_ONLY = {"terminate_on_identified": False}
"""The mobility search is judged on its own: the episode does not end at an identification."""


def play(agent_name: str, env_id: str, seed: int, **env_kwargs):
    env = gym.make(env_id, **env_kwargs)
    try:
        agent = make_agent(SCRIPTED_AGENTS[agent_name], env, seed)
        return agent, play_episode(env, agent, agent_name, env_id, seed)
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "mobility"), [("kinexplore/Scissors-v0", 2),
                                                  ("kinexplore/Glasses-v0", 3)])
def test_mobility_search_on_the_presets(env_id, mobility):
    for seed in (0, 1):
        agent, ep = play("mobility-search", env_id, seed, **SEARCH_ONLY)
        assert agent.found_mobility() == mobility == ep.true_mobility


@pytest.mark.slow
def test_mobility_search_on_random_linkages():
    right = 0
    seeds = range(200, 206)
    for seed in seeds:
        agent, ep = play("mobility-search", "kinexplore/Linkage-v0", seed, **SEARCH_ONLY)
        right += agent.found_mobility() == ep.true_mobility
        assert not ep.damaged
    assert right == len(seeds)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["kinexplore/Scissors-v0", "kinexplore/Glasses-v0"])
def test_paper_pipeline_identifies_the_examples(env_id):
    _, ep = play("paper-pipeline", env_id, 3)
    assert ep.success and ep.identified_step is not None and ep.identified_step == ep.steps
    assert ep.found_structure == ep.true_structure and not ep.false_identification
    assert ep.worst_length_error <= 1e-3 and ep.worst_angle_error <= np.radians(0.5)
    assert not ep.damaged


def test_agents_are_built_from_the_public_model_only():
    env = gym.make("kinexplore/Scissors-v0")
    for cls in SCRIPTED_AGENTS.values():
        with pytest.raises(TypeError, match="public robot model"):
            cls(env, seed=0)
        with pytest.raises(TypeError, match="public robot model"):
            cls(env.unwrapped, seed=0)
    env.close()


def _reachable(root, depth: int = 6):
    """Every object reachable from ``root`` through references, a few levels deep."""
    seen, frontier = {id(root): root}, [root]
    for _ in range(depth):
        nxt = []
        for obj in frontier:
            for ref in gc.get_referents(obj):
                if isinstance(ref, type) or id(ref) in seen:
                    continue
                seen[id(ref)] = ref
                nxt.append(ref)
        frontier = nxt
    return seen.values()


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SCRIPTED_AGENTS))
def test_no_agent_can_reach_the_hidden_truth(name):
    """After a whole episode nothing reachable from the agent is the linkage, the world, the
    simulator or the environment: only the public robot model and observations got in."""
    from kinexplore.envs.linkage import Linkage
    from kinexplore.envs.linkage_env import LinkageEnv
    from kinexplore.envs.world import World

    agent, _ = play(name, "kinexplore/Scissors-v0", 0)
    forbidden = (Linkage, World, LinkageEnv, gym.Env, gym.Wrapper)
    leaked = [type(o).__name__ for o in _reachable(agent) if isinstance(o, forbidden)]
    assert not leaked
    assert isinstance(agent.robot, DualArmRobot)


def test_predict_accepts_a_batch_of_one_like_sb3():
    env = gym.make("kinexplore/Glasses-v0")
    obs, _ = env.reset(seed=0)
    agent = SCRIPTED_AGENTS["paper-pipeline"](env.unwrapped.robot, seed=0)
    batched = {k: np.asarray(v)[None] for k, v in obs.items()}
    action, state = agent.predict(batched, state=None, episode_start=np.array([True]))
    assert action["pas"].shape == (1, 4) and action["move"].shape == (1, 4)
    assert state is None
    single, _ = agent.predict(obs)
    assert env.action_space.contains(single)
    with pytest.raises(ValueError, match="one environment at a time"):
        agent.predict({k: np.repeat(v, 2, axis=0) for k, v in batched.items()})
    env.close()


@pytest.mark.slow
def test_evaluate_json_schema(capsys, tmp_path):
    code = main(["evaluate", "--agent", "paper-pipeline", "--agent", "random", "--env",
                 "kinexplore/Scissors-v0", "--episodes", "1", "--json", "--out",
                 str(tmp_path / "out")])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    keys = {"env", "agent", "seed", "true_structure", "found_structure", "param_errors",
            "steps", "identified_step", "success", "false_identification", "damaged",
            "steps_to_tolerance", "peak_force", "budget"}
    assert len(out["episodes"]) == 2
    for e in out["episodes"]:
        assert keys <= set(e)
        assert e["true_structure"] == "R"
        assert isinstance(e["param_errors"], dict)
        assert isinstance(e["success"], bool) and isinstance(e["false_identification"], bool)
        assert e["identified_step"] is None or 1 <= e["identified_step"] <= e["steps"]
    rows = out["summary"]["rows"]
    assert {r["agent"] for r in rows} == {"paper-pipeline", "random"}
    for r in rows:
        for key in ("success_ci", "median_steps_ci", "damage_ci", "false_identification_ci"):
            lo, hi = r[key]
            assert lo <= hi
        assert r["success_ci"][0] <= r["success_rate"] <= r["success_ci"][1]
        assert {"agent", "env", "n", "median_steps_to_success", "damage_rate",
                "false_identification_rate", "median_peak_force_n"} <= set(r)
    assert out["summary"]["paired"] == []  # one seed cannot separate two agents
    for name in ("episodes.csv", "results.json", "success.png", "errors.png", "forces.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0


@pytest.mark.parametrize("args", [["--agent", "nope"], ["--env", "kinexplore/Nope-v0"],
                                  ["--episodes", "0"], ["--agent", "missing/model.zip"],
                                  ["--seed", "-1"]])
def test_evaluate_bad_arguments(args, capsys):
    assert main(["evaluate", *args]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0]


def test_exploration_brakes_when_a_compliant_joint_swings():
    from kinexplore.baselines.motion import MAX_SECONDARY_RATE, govern

    action = {"pas": np.array([1, 1, 0, 0], np.int8),
              "move": np.array([0.5, -0.5, 0.0, 0.0], np.float32)}
    calm = {"joint_vel": np.array([0.4, 0.4, 0.5 * MAX_SECONDARY_RATE, 0.0])}
    assert govern(action, calm) is action
    swinging = {"joint_vel": np.array([0.0, 0.0, 0.0, -2 * MAX_SECONDARY_RATE])}
    braked = govern(action, swinging)
    assert braked["pas"].tolist() == [1, 1, 1, 1] and not braked["move"].any()
