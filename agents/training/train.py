"""Train an exploration policy with stable-baselines3: vectorized training environments,
tensorboard logs, checkpoints, periodic harness evaluation, resuming; the final model and its
exact configuration are saved side by side.

A run stopped by an interruption (SIGINT, or SIGTERM made one by the command line) saves a
checkpoint of what it has trained, raises :class:`TrainingInterrupted` naming it, and the run
resumes from it (``resume=latest_checkpoint(out)``, the command line's bare ``--resume``) with
SB3's own timestep counter continued.
"""

from __future__ import annotations

import functools
import json
import math
import platform
import re
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ...envs.wrappers import ObservationScaler
from ..evaluation.parallel import ignore_interrupts, single_threaded_children
from ..optional import require_sb3
from ..policies import check_model_file
from ..records import dump_json, writable_folder
from ..weights import resume_objects
from .observation import dict_space_of, rebuild_dict_space
from .train_config import RECORD_KEYS, ConfigError, TrainConfig
from .train_env import make_training_env

if TYPE_CHECKING:  # stable-baselines3 is the optional train extra, imported when training runs
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv

MODEL_NAME = "model.zip"
BEST_MODEL_NAME = "best_model.zip"
CONFIG_NAME = "config.json"
EVAL_LOG = "evaluations.jsonl"
SUPERSEDED_EVAL_LOG = "evaluations_superseded.jsonl"
CHECKPOINT_PREFIX = "checkpoint"
CHECKPOINT_DIR = "checkpoints"
TENSORBOARD_DIR = "tensorboard"
RUN_OUTPUTS = (MODEL_NAME, BEST_MODEL_NAME, CONFIG_NAME, EVAL_LOG, SUPERSEDED_EVAL_LOG,
               CHECKPOINT_DIR, TENSORBOARD_DIR)
"""Everything :func:`train` writes into its folder (what ``force`` replaces)."""


class RunFolderError(ValueError):
    """The output folder of a training run cannot be used as asked."""


class TrainingInterrupted(KeyboardInterrupt):
    """A run was interrupted; the message names the checkpoint saved and how to resume."""

    def __init__(self, message: str, checkpoint: Path) -> None:
        super().__init__(message)
        self.checkpoint = checkpoint


CHECKPOINT_STEPS = re.compile(rf"{CHECKPOINT_PREFIX}_(\d+)_steps\.zip")
"""The name SB3's ``CheckpointCallback`` gives a checkpoint, with its step count."""


def checkpoint_path(out: Path, timesteps: int) -> Path:
    """The checkpoint of ``timesteps`` in the run folder ``out``, named as SB3 names them."""
    return out / CHECKPOINT_DIR / f"{CHECKPOINT_PREFIX}_{timesteps}_steps.zip"


def latest_checkpoint(out: str | Path) -> Path:
    """The checkpoint of the most steps in the run folder ``out``; RunFolderError if none."""
    found = [(int(m.group(1)), path) for path in (Path(out) / CHECKPOINT_DIR).glob("*.zip")
             if (m := CHECKPOINT_STEPS.fullmatch(path.name))]
    if not found:
        raise RunFolderError(f"no checkpoint in {Path(out) / CHECKPOINT_DIR} to resume from")
    return max(found)[1]


def prepare_run_folder(out: str | Path, resume: bool = False, force: bool = False) -> Path:
    """Make ``out`` ready for a run without losing an earlier one.

    A missing or empty folder is used as it is.  A non-empty folder is refused unless
    ``resume`` (continue the run in it) or ``force`` (remove the earlier run's outputs,
    :data:`RUN_OUTPUTS`, and start afresh; other files are left alone) is given.
    """
    out = Path(out)
    if resume and force:
        raise RunFolderError("resume and force exclude each other: force would remove the "
                             "run that resume continues")
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"--out {out} is an existing file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not resume:
        if not force:
            raise RunFolderError(f"--out {out} is not empty; choose a new folder, continue "
                                 "the run in it with --resume CHECKPOINT, or replace it with "
                                 "--force")
        for name in RUN_OUTPUTS:
            target = out / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    return out


def continue_log(out: Path, timesteps: int) -> float:
    """Prepare ``out``'s evaluation log for a run resumed at ``timesteps``; return the best
    ``selection_score`` that ``best_model.zip`` already holds (inf if there is none).

    Records after ``timesteps`` belong to the stretch the resumed run trains again: they move
    to :data:`SUPERSEDED_EVAL_LOG`, so that the log stays one run in step order and nothing
    is lost.  The best so far counts them too, since ``best_model.zip`` may come from them.
    """
    records = read_evaluations(out)
    kept = [r for r in records if r["timesteps"] <= timesteps]
    later = [r for r in records if r["timesteps"] > timesteps]
    if later:
        with open(out / SUPERSEDED_EVAL_LOG, "a") as f:
            f.writelines(json.dumps(r) + "\n" for r in later)
        (out / EVAL_LOG).write_text("".join(json.dumps(r) + "\n" for r in kept))
    if not (out / BEST_MODEL_NAME).is_file():
        return math.inf
    saved = [r["selection_score"] for r in records if r.get("saved_best")]
    return min(saved, default=math.inf)


def run_record(config: TrainConfig) -> dict[str, Any]:
    """The saved configuration: every setting, the observation layout and the versions."""
    import gymnasium
    import stable_baselines3
    import torch

    probe = make_training_env(config.dict_env, config.env_kwargs)
    try:
        observation = dict_space_of(probe)
    finally:
        probe.close()
    record = dict(zip(RECORD_KEYS, (
        observation, "flatten, then bounds to [-1, 1]",
        {"python": platform.python_version(), "torch": torch.__version__,
         "stable_baselines3": stable_baselines3.__version__,
         "gymnasium": gymnasium.__version__}), strict=True))
    return {**config.to_json(), **record}


def make_vec_env(config: TrainConfig) -> VecEnv:
    """The training envs of ``config`` (:meth:`~TrainConfig.resolved`): ``n_envs`` training
    envs in a DummyVecEnv or a SubprocVecEnv, or the native vector env behind SB3's API
    (``vec_env="native"``), each env seeded ``seed + i`` and its episodes recorded by SB3's
    monitor.  Each subprocess starts with one BLAS and one torch thread."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    config = config.resolved()
    if config.vec_env == "native":
        from .vec_env import NativeVecEnv

        native = NativeVecEnv.from_id(config.dict_env, config.env_count(), config.env_kwargs,
                                      shaping=config.shaping())
        native.seed(config.seed)
        return VecMonitor(native)
    make = functools.partial(make_training_env, config.dict_env, config.env_kwargs,
                             shaping=config.shaping())
    if config.vec_env != "subproc":
        return sb3_make_vec_env(make, n_envs=config.env_count(), seed=config.seed,
                                vec_env_cls=DummyVecEnv)
    # each worker ignores SIGINT (a Ctrl-C reaches the process group): this process stops the
    # run, saves it and closes the workers
    make = functools.partial(_make_ignoring_interrupts, make)
    with single_threaded_children():  # the workers' numpy and torch: one thread each
        return sb3_make_vec_env(make, n_envs=config.env_count(), seed=config.seed,
                                vec_env_cls=SubprocVecEnv)


def _make_ignoring_interrupts(make: functools.partial) -> Any:
    """``make()`` in a SubprocVecEnv worker, which first stops listening to SIGINT."""
    ignore_interrupts()
    return make()


def build_model(config: TrainConfig, venv: VecEnv, tb_dir: Path,
                resume: str | Path | None) -> BaseAlgorithm:
    sb3 = require_sb3()
    algo = getattr(sb3, config.algo.upper())
    if resume is None:
        return algo("MlpPolicy", venv, seed=config.seed, tensorboard_log=str(tb_dir),
                    device="cpu", verbose=0, **config.algo_kwargs())
    resume = check_model_file(resume)
    model = algo.load(str(resume), env=venv, device="cpu", tensorboard_log=str(tb_dir),
                      custom_objects=resume_objects(resume, algo, venv.observation_space,
                                                    venv.action_space, config.algo_kwargs()))
    buffer = replay_buffer_of(resume)
    if buffer is not None and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(str(buffer))
    return model


def replay_buffer_path(checkpoint: Path) -> Path | None:
    """Where SB3's ``CheckpointCallback`` puts the replay buffer of ``checkpoint_N_steps.zip``:
    ``checkpoint_replay_buffer_N_steps.pkl`` beside it (None for another name)."""
    stem = checkpoint.stem
    if not stem.startswith(f"{CHECKPOINT_PREFIX}_"):
        return None
    return checkpoint.with_name(
        f"{CHECKPOINT_PREFIX}_replay_buffer_{stem[len(CHECKPOINT_PREFIX) + 1:]}.pkl")


def replay_buffer_of(checkpoint: Path) -> Path | None:
    """The replay buffer saved beside ``checkpoint`` (:func:`replay_buffer_path`), if any."""
    candidate = replay_buffer_path(checkpoint)
    return candidate if candidate is not None and candidate.is_file() else None


def train(config: TrainConfig, out: str | Path, resume: str | Path | None = None,
          progress: bool = True, verbose: int = 0, force: bool = False) -> Path:
    """Train, checkpoint and evaluate as ``config`` says; return the final model's path.

    ``out`` must be new or empty, unless the run resumes from the checkpoint ``resume`` (its
    evaluation log and best model are continued, see :func:`continue_log`) or ``force``
    replaces the run in it (:func:`prepare_run_folder`).  Interrupted (KeyboardInterrupt), it
    saves a checkpoint (:func:`save_checkpoint`) and raises :class:`TrainingInterrupted`.
    The run uses ``config.resolved()``, which its saved ``config.json`` records.
    """
    require_sb3()
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from .eval_callback import HarnessEvalCallback

    config = config.resolved()
    torch.set_num_threads(config.torch_threads)
    if resume is not None:
        check_model_file(resume)
    out = writable_folder(prepare_run_folder(out, resume=resume is not None, force=force))
    record = run_record(config)
    venv = make_vec_env(config)
    try:
        model = build_model(config, venv, out / TENSORBOARD_DIR, resume)
        done = int(model.num_timesteps)
        if done >= config.timesteps:
            raise ConfigError(f"the checkpoint has {done} steps already; --timesteps "
                           f"{config.timesteps} leaves nothing to train")
        (out / CONFIG_NAME).write_text(dump_json(record) + "\n")
        best = continue_log(out, done) if resume is not None else math.inf
        scaler = ObservationScaler(rebuild_dict_space(record["observation"]))
        callbacks = CallbackList([
            CheckpointCallback(max(1, config.checkpoint_every // config.env_count()),
                               str(out / CHECKPOINT_DIR), name_prefix=CHECKPOINT_PREFIX,
                               save_replay_buffer=config.algo == "sac"),
            HarnessEvalCallback(config.dict_env, scaler, config.eval_every, config.eval_episodes,
                                config.eval_seed, config.env_kwargs, out / EVAL_LOG,
                                out / BEST_MODEL_NAME, verbose, shield=config.shield, best=best),
        ])
        try:
            model.learn(total_timesteps=config.timesteps - done, callback=callbacks,
                        progress_bar=progress, reset_num_timesteps=resume is None,
                        tb_log_name=config.algo)
        except KeyboardInterrupt as err:
            steps = int(model.num_timesteps)
            checkpoint = save_checkpoint(model, checkpoint_path(out, steps),
                                         config.algo == "sac")
            raise TrainingInterrupted(
                f"{str(err) or 'stopped by SIGINT'} at {steps} of {config.timesteps} steps; "
                f"saved {checkpoint}: the same command with --resume continues from it",
                checkpoint) from None
        path = out / MODEL_NAME
        model.save(str(path))
    finally:
        venv.close()
    return path


def save_checkpoint(model: BaseAlgorithm, path: Path, replay_buffer: bool) -> Path:
    """Save ``model`` at ``path`` as SB3's ``CheckpointCallback`` does: its step counter is
    the steps collected (a resumed run continues it; the steps of a rollout cut short are not
    trained on), and an off-policy algorithm's replay buffer goes beside it
    (:func:`replay_buffer_path`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(path))
    buffer = replay_buffer_path(path)
    if replay_buffer and buffer is not None and hasattr(model, "save_replay_buffer"):
        model.save_replay_buffer(str(buffer))  # an OffPolicyAlgorithm's
    return path


def read_evaluations(out: str | Path) -> list[dict[str, Any]]:
    """The periodic evaluation records of a run, in order."""
    path = Path(out) / EVAL_LOG
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
