"""Train an exploration policy with stable-baselines3: vectorized training environments,
tensorboard logs, checkpoints, periodic harness evaluation, resuming; the final model and its
exact configuration are saved side by side."""

from __future__ import annotations

import functools
import json
import platform
from pathlib import Path
from typing import Any

from .cli_common import dump_json
from .observation import ObservationScaler, dict_space_of, rebuild_dict_space
from .optional import require_sb3
from .train_config import ConfigError, TrainConfig
from .train_env import make_training_env

MODEL_NAME = "model.zip"
BEST_MODEL_NAME = "best_model.zip"
CONFIG_NAME = "config.json"
EVAL_LOG = "evaluations.jsonl"
CHECKPOINT_PREFIX = "checkpoint"


def run_record(config: TrainConfig) -> dict[str, Any]:
    """The saved configuration: every setting, the observation layout and the versions."""
    import gymnasium
    import stable_baselines3
    import torch

    probe = make_training_env(config.env, config.env_kwargs)
    try:
        observation = dict_space_of(probe)
    finally:
        probe.close()
    return {**config.to_json(), "observation": observation,
            "observation_scaling": "flatten, then bounds to [-1, 1]",
            "versions": {"python": platform.python_version(), "torch": torch.__version__,
                         "stable_baselines3": stable_baselines3.__version__,
                         "gymnasium": gymnasium.__version__}}


def make_vec_env(config: TrainConfig):
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    make = functools.partial(make_training_env, config.env, config.env_kwargs,
                             config.log_error_weight, config.information_weight,
                             config.load_penalty_weight, config.load_penalty_start,
                             config.excursion_weight, config.shield)
    cls = SubprocVecEnv if config.vec_env == "subproc" else DummyVecEnv
    return sb3_make_vec_env(make, n_envs=config.n_envs, seed=config.seed, vec_env_cls=cls)


def build_model(config: TrainConfig, venv, tb_dir: Path, resume: str | Path | None):
    sb3 = require_sb3()
    algo = getattr(sb3, config.algo.upper())
    if resume is None:
        return algo("MlpPolicy", venv, seed=config.seed, tensorboard_log=str(tb_dir),
                    device="cpu", verbose=0, **config.algo_kwargs())
    resume = Path(resume)
    if not resume.is_file():
        raise ConfigError(f"no such checkpoint: {resume}")
    model = algo.load(str(resume), env=venv, device="cpu", tensorboard_log=str(tb_dir))
    buffer = replay_buffer_of(resume)
    if buffer is not None and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(str(buffer))
    return model


def replay_buffer_of(checkpoint: Path) -> Path | None:
    """``checkpoint_replay_buffer_N_steps.pkl`` beside ``checkpoint_N_steps.zip``, if any."""
    stem = checkpoint.stem
    if not stem.startswith(f"{CHECKPOINT_PREFIX}_"):
        return None
    candidate = checkpoint.with_name(
        f"{CHECKPOINT_PREFIX}_replay_buffer_{stem[len(CHECKPOINT_PREFIX) + 1:]}.pkl")
    return candidate if candidate.is_file() else None


def train(config: TrainConfig, out: str | Path, resume: str | Path | None = None,
          progress: bool = True, verbose: int = 0) -> Path:
    """Train, checkpoint and evaluate as ``config`` says; return the final model's path."""
    require_sb3()
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from .eval_callback import HarnessEvalCallback

    torch.set_num_threads(config.torch_threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = run_record(config)
    (out / CONFIG_NAME).write_text(dump_json(record) + "\n")
    venv = make_vec_env(config)
    try:
        model = build_model(config, venv, out / "tensorboard", resume)
        done = int(model.num_timesteps)
        if done >= config.timesteps:
            raise ConfigError(f"the checkpoint has {done} steps already; --timesteps "
                           f"{config.timesteps} leaves nothing to train")
        scaler = ObservationScaler(rebuild_dict_space(record["observation"]))
        callbacks = CallbackList([
            CheckpointCallback(max(1, config.checkpoint_every // config.n_envs),
                               str(out / "checkpoints"), name_prefix=CHECKPOINT_PREFIX,
                               save_replay_buffer=config.algo == "sac"),
            HarnessEvalCallback(config.env, scaler, config.eval_every, config.eval_episodes,
                                config.eval_seed, config.identification,
                                config.eval_env_kwargs, out / EVAL_LOG, out / BEST_MODEL_NAME,
                                verbose, shield=config.shield),
        ])
        model.learn(total_timesteps=config.timesteps - done, callback=callbacks,
                    progress_bar=progress, reset_num_timesteps=resume is None,
                    tb_log_name=config.algo)
        path = out / MODEL_NAME
        model.save(str(path))
    finally:
        venv.close()
    return path


def read_evaluations(out: str | Path) -> list[dict[str, Any]]:
    """The periodic evaluation records of a run, in order."""
    path = Path(out) / EVAL_LOG
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
