"""Learned agents: a short training run trains, saves, loads and is scored by the harness."""

from __future__ import annotations

import builtins
import json
import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from conftest import unpickling_closed

pytest.importorskip("stable_baselines3")

from kinexplore import cli  # noqa: E402
from kinexplore.agents.evaluation.harness import evaluate  # noqa: E402
from kinexplore.agents.optional import MissingTrainExtra, require_sb3  # noqa: E402
from kinexplore.agents.policies import box_to_dict, learned_agent_factory  # noqa: E402
from kinexplore.agents.training.train_config import load_config  # noqa: E402
from kinexplore.agents.training.train_env import RewardShaping, make_training_env  # noqa: E402
from kinexplore.agents.weights import WeightsOnlyModel  # noqa: E402
from kinexplore.envs.wrappers import ObservationScaler  # noqa: E402

SCISSORS = "kinexplore/Scissors-v0"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """2048 PPO steps on two environments through the command line (about 15 s)."""
    base = tmp_path_factory.mktemp("train")
    out = base / "run"  # a new folder: train refuses a non-empty one
    config = base / "tiny.json"
    config.write_text(json.dumps({"eval_every": 1024, "eval_episodes": 1,
                                  "checkpoint_every": 1024,
                                  "hyperparameters": {"n_steps": 256, "batch_size": 128,
                                                      "n_epochs": 2}}))
    code = cli.main(["train", "--algo", "ppo", "--env", SCISSORS, "--timesteps", "2048",
                     "--seed", "3", "--n-envs", "2", "--out", str(out), "--config",
                     str(config), "--no-progress"])
    assert code == 0
    return out


@pytest.mark.slow
def test_training_writes_model_config_logs_checkpoints(trained):
    assert (trained / "model.zip").is_file()
    saved = json.loads((trained / "config.json").read_text())
    assert saved["algo"] == "ppo" and saved["timesteps"] == 2048 and saved["n_envs"] == 2
    assert saved["vec_env"] == "subproc"  # more than one env: subprocesses unless told
    assert saved["hyperparameters"]["n_steps"] == 256  # the file's value
    assert saved["hyperparameters"]["gamma"] == 0.99  # the default, recorded too
    assert any((trained / "tensorboard").rglob("events.out.tfevents.*"))
    assert sorted(p.name for p in (trained / "checkpoints").glob("*.zip"))
    evals = [json.loads(line) for line in (trained / "evaluations.jsonl").read_text().splitlines()]
    assert [e["timesteps"] for e in evals] == [0, 1024, 2048]
    assert all(0.0 <= e["success_rate"] <= 1.0 and np.isfinite(e["selection_score"])
               for e in evals)
    assert (trained / "best_model.zip").is_file() and evals[0].get("saved_best")


@pytest.mark.slow
def test_loaded_model_is_scored_by_the_harness(trained):
    factory = learned_agent_factory(trained / "model.zip")
    assert isinstance(factory.model(), WeightsOnlyModel)  # read without unpickling
    episodes, summary = evaluate({"ppo": factory}, [SCISSORS], episodes=1, seed=7,
                                 progress=False)
    (ep,) = episodes
    assert ep.agent == "ppo" and ep.seed == 7 and ep.steps > 0
    assert ep.found_mobility is None or ep.found_mobility == len(ep.found_structure) + 1
    assert summary["rows"][0]["n"] == 1


def test_learned_factory_pickles_and_plays_the_serial_episodes_in_two_workers(trained):
    import pickle

    factory = learned_agent_factory(trained / "model.zip")
    env = gym.make(SCISSORS)
    factory(env.unwrapped.robot, seed=0)  # loads the model
    env.close()
    assert factory._model is not None
    copy = pickle.loads(pickle.dumps(factory))
    assert copy._model is None and copy.path == factory.path  # the model is not shipped
    short = {"max_episode_steps": 20}
    serial, _ = evaluate({"ppo": factory}, [SCISSORS], 2, seed=5, progress=False,
                         env_kwargs=short)
    parallel, _ = evaluate({"ppo": factory}, [SCISSORS], 2, seed=5, progress=False,
                           env_kwargs=short, workers=2)
    for a, b in zip(serial, parallel, strict=True):
        assert {**a.public(), "wall_time": 0} == {**b.public(), "wall_time": 0}
        assert a.error_trace == b.error_trace and a.force_trace == b.force_trace


@pytest.mark.slow
def test_kinexplore_evaluate_accepts_the_model(trained, capsys):
    code = cli.main(["evaluate", "--agent", str(trained / "model.zip"), "--env", SCISSORS,
                     "--episodes", "1", "--json"])
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["episodes"][0]["agent"] == trained.name


@pytest.mark.slow
def test_evaluate_scores_a_model_trained_by_sb3_alone_and_says_what_it_assumed(tmp_path,
                                                                             capsys):
    """A model trained with SB3 directly on make_training_env's defaults, saved with no
    config.json: scored on those defaults, with one line on stderr saying so."""
    sb3 = require_sb3()
    model = sb3.PPO("MlpPolicy", make_training_env(SCISSORS), n_steps=32, batch_size=32,
                    n_epochs=1, seed=0, device="cpu")
    model.learn(32)
    path = tmp_path / "direct" / "model.zip"
    path.parent.mkdir()
    model.save(path)
    code = cli.main(["evaluate", "--agent", str(path), "--env", SCISSORS, "--episodes", "1",
                     "--env-kwargs", json.dumps({"max_episode_steps": 10}), "--json",
                     "--no-progress"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    (line,) = captured.err.strip().splitlines()
    assert str(path) in line and "assumed make_training_env's defaults" in line
    (episode,) = json.loads(captured.out)["episodes"]
    assert episode["agent"] == "direct" and episode["steps"] == 10


@pytest.mark.slow
def test_resume_continues_from_a_checkpoint(trained, tmp_path):
    (checkpoint,) = [p for p in (trained / "checkpoints").glob("*.zip") if "1024" in p.name]
    with unpickling_closed():  # the checkpoint is read weights-only
        code = cli.main(["train", "--env", SCISSORS, "--timesteps", "1536", "--n-envs", "2",
                         "--out", str(tmp_path), "--resume", str(checkpoint), "--no-progress",
                         "--config", str(trained.parent / "tiny.json")])
    assert code == 0
    from stable_baselines3 import PPO

    assert PPO.load(str(tmp_path / "model.zip")).num_timesteps >= 1536


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_subprocess_envs_start_with_one_blas_and_torch_thread(monkeypatch):
    from kinexplore.agents.evaluation.parallel import BLAS_THREAD_VARIABLES
    from kinexplore.agents.training.train import make_vec_env

    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    venv = make_vec_env(load_config(None, {"env": SCISSORS, "n_envs": 2}))
    try:
        assert type(venv).__name__ == "SubprocVecEnv"
        for process in venv.processes:
            environ = Path(f"/proc/{process.pid}/environ").read_bytes().split(b"\0")
            for name in BLAS_THREAD_VARIABLES:  # OMP_NUM_THREADS sets torch's threads too
                assert f"{name}=1".encode() in environ
    finally:
        venv.close()
    assert not set(BLAS_THREAD_VARIABLES) & set(os.environ)  # this process keeps its own


def test_sb3_check_env_on_the_training_env():
    from stable_baselines3.common.env_checker import check_env

    env = make_training_env(SCISSORS, shaping=RewardShaping(information_weight=1.0))
    check_env(env, warn=True)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and np.all(np.abs(obs) <= 1.0)
    _, reward, _, _, info = env.step(env.action_space.sample())
    assert reward == pytest.approx(sum(info["reward_terms"].values()))


def test_wider_excursions_carry_more_information():
    """The predicted worst std falls with the spread of the hidden joint, from the prior."""
    from kinexplore.envs.linkage import scissors
    from kinexplore.identification import chain_model
    from kinexplore.identification.scoring import PRIOR_STD, pose_information, worst_std

    truth, model = scissors(), chain_model("R")
    noise = (1e-4, 2e-4)

    def std_of(half_range):
        q = np.linspace(0.3 - half_range, 0.3 + half_range, 200)[:, None]
        return worst_std("R", pose_information("R", truth.x, model.predict(truth.x, q), noise))

    assert std_of(1.2) < 0.5 * std_of(0.3) < std_of(0.3) < PRIOR_STD
    assert worst_std("R", np.zeros((4, 4))) == pytest.approx(PRIOR_STD)


def test_predicted_covariance_matches_the_spread_of_repeated_fits():
    """The bound the information reward and bench_design_bound.py rest on: refitting the same
    design under fresh noise scatters each constant by about the predicted std."""
    from kinexplore.envs.linkage import scissors
    from kinexplore.identification import chain_model, identify
    from kinexplore.identification.scoring import ANGLE_LEVER as ANGLE_SCALE
    from kinexplore.identification.scoring import pose_information, predicted_covariance
    from kinexplore.identification.se2 import wrap_angle

    truth, model = scissors(), chain_model("R")
    noise = (1e-4, 2e-4)
    q = np.linspace(-0.9, 1.5, 200)[:, None]
    z = model.predict(truth.x, q)
    cov = predicted_covariance("R", pose_information("R", truth.x, z, noise))
    rng = np.random.default_rng(3)
    scale = np.where(model.angle_params, ANGLE_SCALE, 1.0)
    fits = []
    for _ in range(60):
        noisy = z + rng.normal(0.0, 1.0, z.shape) * np.array([noise[0], noise[0], noise[1]])
        error = identify(noisy, "R", warn=False).x - truth.x
        fits.append(np.where(model.angle_params, wrap_angle(error), error) * scale)
    spread = np.std(np.array(fits), axis=0)
    predicted = np.sqrt(np.diag(cov))
    assert np.all(spread > 0.7 * predicted) and np.all(spread < 1.4 * predicted)


def test_information_reward_pays_the_observed_uncertainty_and_leaves_the_observation_alone():
    from kinexplore.agents.training.train_env import START_RATIO

    kwargs = {"terminate_on_identified": False}
    plain = make_training_env(SCISSORS, kwargs)  # the settings agents are evaluated with
    paid = make_training_env(SCISSORS, kwargs, shaping=RewardShaping(information_weight=5.0))
    action = np.array([1, 1, -1, -1, 0.0, 0.6, 0.0, 0.0], np.float32)  # arm 1 holds the chain
    obs_a, _ = plain.reset(seed=2)
    obs_b, _ = paid.reset(seed=2)
    gains = []
    for _ in range(80):
        obs_a, *_ = plain.step(action)
        obs_b, reward, _, _, info = paid.step(action)
        np.testing.assert_array_equal(obs_a, obs_b)  # the reward term changes nothing seen
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        gains.append(info["reward_terms"]["information"])
    assert gains[0] == 0.0  # no belief yet: the prior's ratio, unchanged
    posterior = paid.unwrapped.identifier.posterior
    from kinexplore.identification.scoring import worst_std_ratio

    final = worst_std_ratio(posterior.structure, posterior.std_array())
    assert sum(gains) == pytest.approx(5.0 * np.log(START_RATIO / final))  # it telescopes
    assert final < 1.0


def test_load_penalty_is_silent_below_its_start_and_steep_towards_damage():
    from gymnasium import spaces

    from kinexplore.agents.training.train_env import LoadPenalty

    class Loaded(gym.Env):
        observation_space = action_space = spaces.Box(-1.0, 1.0, (1,))
        damage_force, damage_torque = 150.0, 30.0

        def reset(self, *, seed=None, options=None):
            return np.zeros(1, np.float32), {}

        def step(self, action):  # the action is the torque load
            info = {"interaction_force": 0.0, "interaction_torque": 30.0 * float(action[0]),
                    "reward_terms": {}}
            return np.zeros(1, np.float32), 0.0, False, False, info

    env = LoadPenalty(Loaded(), weight=2.0, start=0.5)
    env.reset()
    penalty = [env.step(np.array([load]))[1] for load in (0.3, 0.5, 0.75, 1.0)]
    assert penalty[:2] == [0.0, 0.0]
    assert penalty[2] == pytest.approx(-0.5) and penalty[3] == pytest.approx(-2.0)



def test_excursion_reward_pays_the_growth_of_the_swept_range_across_the_wrap():
    from gymnasium import spaces

    from kinexplore.agents.training.train_env import ExcursionReward

    class AngleRobot:  # the relative angle is the first joint, as a revolute object's is
        def relative_pose(self, joint_pos):
            return np.array([0.0, 0.0, joint_pos[0]])

    class Swinging(gym.Env):
        observation_space = action_space = spaces.Box(-4.0, 4.0, (1,))
        robot = AngleRobot()

        def reset(self, *, seed=None, options=None):
            return {"joint_pos": np.array([3.0])}, {}

        def step(self, action):  # the action is the next joint angle
            obs = {"joint_pos": np.array([float(action[0])])}
            return obs, -0.01, False, False, {"reward_terms": {"time": -0.01}}

    env = ExcursionReward(Swinging(), weight=2.0)
    env.reset()
    path = [3.1, -3.0, 2.9, 2.6, 3.0]  # up over the wrap, down below the start, further, inside
    paid = []
    for angle in path:
        _, reward, _, _, info = env.step(np.array([angle]))
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        paid.append(info["reward_terms"]["excursion"])
    swept = 2 * np.pi - 6.0  # 3.0 to -3.0 the short way, from the reset's angle
    np.testing.assert_allclose(paid, 2.0 * np.array([0.1, swept - 0.1, 0.1, 0.3, 0.0]),
                               atol=1e-12)
    assert env.excursion() == pytest.approx(swept + 0.4)
    env.reset()
    assert env.excursion() == 0.0


def test_excursion_reward_on_scissors_follows_the_observed_relative_angle():
    from kinexplore.agents.training.train_env import ExcursionReward

    env = make_training_env(SCISSORS, {"terminate_on_identified": False},
                            shaping=RewardShaping(excursion_weight=3.0))
    wrapper = env
    while not isinstance(wrapper, ExcursionReward):
        wrapper = wrapper.env
    robot = env.unwrapped.robot
    action = np.array([1, 1, -1, -1, 0.0, 0.6, 0.0, 0.0], np.float32)  # arm 1 swings the joint
    env.reset(seed=2)
    phi = [robot.relative_pose(env.unwrapped._last_obs["joint_pos"])[2]]
    total = 0.0
    for _ in range(60):
        *_, info = env.step(action)
        phi.append(robot.relative_pose(env.unwrapped._last_obs["joint_pos"])[2])
        total += info["reward_terms"]["excursion"]
    phi = np.unwrap(phi)
    assert np.ptp(phi) > 0.2  # the joint did swing
    assert wrapper.excursion() == pytest.approx(np.ptp(phi))
    assert total == pytest.approx(3.0 * np.ptp(phi))


def test_the_agent_sees_what_the_training_env_sees():
    """Flatten + scale of the raw Dict observation equals the wrapped env's observation."""
    env = make_training_env(SCISSORS)
    scaler = ObservationScaler(env.unwrapped.observation_space)
    env.reset(seed=1)
    for _ in range(30):
        obs, *_ = env.step(env.action_space.sample())
        raw = env.unwrapped._last_obs
        np.testing.assert_array_equal(scaler(raw), obs)


def test_box_action_maps_like_the_wrapper():
    action = box_to_dict(np.array([0.5, -0.1, 0.0, 1.0, 0.2, -0.3, 1.0, -1.0]))
    assert action["pas"].tolist() == [1, 0, 0, 1]
    np.testing.assert_allclose(action["move"], [0.2, -0.3, 1.0, -1.0])


def test_missing_train_extra_names_it(monkeypatch, capsys, tmp_path):
    real_import = builtins.__import__

    def no_sb3(name, *args, **kwargs):
        if name.split(".")[0] in ("stable_baselines3", "torch"):
            raise ImportError(f"No module named {name!r}", name=name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_sb3)
    with pytest.raises(MissingTrainExtra, match=r'pip install "kinexplore\[train\]"'):
        require_sb3()
    assert cli.main(["train", "--timesteps", "10", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert 'kinexplore[train]' in err and len(err.strip().splitlines()) == 1


def test_bad_config_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"learning_rate": 1.0}))
    assert cli.main(["train", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "unknown config keys: learning_rate" in capsys.readouterr().err
    with pytest.raises(ValueError, match="algo must be one of"):
        load_config(None, {"algo": "dqn"})


def test_train_refuses_an_unknown_id_in_one_line_naming_the_tiers(tmp_path, capsys):
    assert cli.main(["train", "--env", "kinexplore/Linkage-v9", "--out",
                     str(tmp_path / "o")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "unknown environment 'kinexplore/Linkage-v9'" in line
    assert "kinexplore/LinkageHard-v1" in line and "kinexplore/LinkageFragileFlat-v0" in line


def test_train_takes_a_flat_tier_and_scores_on_what_it_flattens(tmp_path):
    """A few PPO steps on a tier's flat variant: trained and evaluated by the harness on the
    tier itself, the id recorded as given."""
    config = tmp_path / "tiny.json"
    config.write_text(json.dumps({
        "eval_every": 64, "eval_episodes": 1, "env_kwargs": {"max_episode_steps": 8},
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}}))
    out = tmp_path / "run"
    assert cli.main(["train", "--env", "kinexplore/LinkageFragileFlat-v0", "--timesteps", "64",
                     "--n-envs", "1", "--out", str(out), "--config", str(config),
                     "--no-progress"]) == 0
    assert json.loads((out / "config.json").read_text())["env"] == \
        "kinexplore/LinkageFragileFlat-v0"
    evaluations = [json.loads(line) for line in (out / "evaluations.jsonl").open()]
    assert [e["timesteps"] for e in evaluations] == [0, 64]


@pytest.mark.slow
def test_sac_trains_saves_and_loads(tmp_path):
    config = tmp_path / "sac.json"
    config.write_text(json.dumps({"eval_episodes": 0, "hyperparameters": {
        "learning_starts": 100, "batch_size": 64, "buffer_size": 1000}}))
    out = tmp_path / "run"
    assert cli.main(["train", "--algo", "sac", "--timesteps", "300", "--n-envs", "1", "--out",
                     str(out), "--config", str(config), "--no-progress"]) == 0
    saved = json.loads((out / "config.json").read_text())
    saved.pop("algo")  # the loader then tries PPO, then SAC
    (out / "config.json").write_text(json.dumps(saved))
    factory = learned_agent_factory(out / "model.zip")
    episodes, _ = evaluate({"sac": factory}, [SCISSORS], episodes=1, seed=0, progress=False)
    assert episodes[0].steps > 0


def test_every_shipped_recipe_loads_and_builds_its_training_env():
    from pathlib import Path

    from kinexplore.agents.training.train_env import ExcursionReward

    configs = sorted((Path(__file__).resolve().parent.parent / "agents" / "training"
                      / "configs").glob("*.json"))
    assert configs
    for path in configs:
        config = load_config(path, {})  # unknown keys or bad values are errors
        if config.excursion_weight:
            env = make_training_env(config.env, config.env_kwargs, shaping=config.shaping())
            wrapper = env
            while not isinstance(wrapper, ExcursionReward):
                wrapper = wrapper.env
            assert wrapper.weight == config.excursion_weight
            env.close()
