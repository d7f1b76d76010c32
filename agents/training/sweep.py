"""Training sweeps: every config x training seed trained, scored on held-out seeds, aggregated.

A sweep file is a JSON object::

    {"configs": {"base": "linkage_ppo.json", "wide": {"timesteps": 50000, ...}},
     "train_seeds": [0, 1, 2], "episodes": 20, "eval_seed": 10000, "eval_env_kwargs": {}}

``configs`` maps a name to a training recipe: a JSON object with the keys of ``kinexplore train
--config`` files, or the path of such a file (relative to the sweep file, else a recipe shipped
in ``agents/training/configs``); a recipe's own ``seed`` is replaced by each training seed.  Every
other key is optional (defaults below).  Each run trains with the
recipe and its training seed into ``OUT/NAME/seed_S``
(:func:`~kinexplore.agents.training.train.train`), then plays ``episodes`` harness episodes from
``eval_seed`` on and writes ``score.json`` there.  A recipe's ``n_envs`` ``"auto"`` is the
run's share of the cores (:func:`run_cores`): the machine's over the local workers at once.
A run whose ``score.json`` exists is not run again, so an interrupted sweep (stopped, or its
process killed) resumes where it stopped: a run whose model is a whole, readable model file is
only scored, and one interrupted while training or while saving its model is trained again from
the start.  On Ray, a run whose worker process dies is run again there and then
(:data:`~kinexplore.agents.evaluation.parallel.RAY_TASK_RETRIES`).

The aggregate of a config is the interquartile mean (IQM, the 25 % trimmed mean, as rliable
defines it) of every run's per-episode steps to success (a failed episode -- no confident and
right identification, or damage -- counting as the step budget), with a stratified bootstrap
confidence interval (training runs resampled with replacement within each held-out episode
seed, as in rliable's ``get_interval_estimates``), and each run's success rate.  Scoring uses
the recipe's own ``env_kwargs`` (the policy is scored on what it trained on), with
``eval_env_kwargs`` on top (for example a shorter episode).
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import trim_mean

from ..records import UserError, dump_json
from .train_config import config_from_values, read_config_file

DEFAULT_TRAIN_SEEDS = (0, 1, 2)
DEFAULT_EPISODES = 20
EVAL_SEED = 10_000
"""First held-out episode seed: training resets its environments from the run's seed on and the
periodic evaluation during training plays from ``eval_seed`` (1000 by default), far below."""
SCORE_NAME = "score.json"
SWEEP_NAME = "sweep.json"
BOOTSTRAP_REPS = 2000
"""Bootstrap resamples of the confidence intervals: with 3 runs x 20 episodes the ends of the 95 %
interval then move by about 1.5 % of its width from one bootstrap seed to another (0.3 % with
rliable's default of 50,000, at 25 times the cost)."""
CONFIDENCE = 0.95
IQM_CUT = 0.25
"""Share trimmed at each end for the interquartile mean."""
SWEEP_KEYS = ("configs", "train_seeds", "episodes", "eval_seed", "eval_env_kwargs")


@dataclass
class Sweep:
    """A parsed sweep file: recipes by name (their JSON keys) and the scoring settings."""

    configs: dict[str, dict[str, Any]]
    train_seeds: tuple[int, ...] = DEFAULT_TRAIN_SEEDS
    episodes: int = DEFAULT_EPISODES
    eval_seed: int = EVAL_SEED
    eval_env_kwargs: dict[str, Any] | None = None


def read_sweep(path: str | Path, train_seeds: list[int] | None = None) -> Sweep:
    """Read and check a sweep file (``train_seeds``, if given, replaces the file's)."""
    path = Path(path)
    values = read_config_file(path)
    unknown = sorted(set(values) - set(SWEEP_KEYS))
    if unknown:
        raise UserError(f"{path}: unknown sweep keys: {', '.join(unknown)} (expected "
                       f"{', '.join(SWEEP_KEYS)})")
    configs = values.get("configs")
    if not isinstance(configs, dict) or not configs:
        raise UserError(f"{path}: 'configs' must map at least one name to a recipe")
    recipes = {}
    for name, recipe in configs.items():
        if not name or "/" in name or name.startswith("."):
            raise UserError(f"{path}: config name {name!r} cannot name a folder")
        if isinstance(recipe, str):
            recipe = read_config_file(_find_recipe(path.parent, recipe))
        if not isinstance(recipe, dict):
            raise UserError(f"{path}: config {name!r} must be a JSON object or a file name")
        config_from_values(recipe, {})  # every key and value checked now, not in a worker
        recipes[name] = recipe
    seeds = train_seeds if train_seeds is not None else values.get("train_seeds",
                                                                    DEFAULT_TRAIN_SEEDS)
    sweep = Sweep(recipes, tuple(seeds), values.get("episodes", DEFAULT_EPISODES),
                  values.get("eval_seed", EVAL_SEED), values.get("eval_env_kwargs"))
    if not sweep.train_seeds or not all(_whole(s) and s >= 0 for s in sweep.train_seeds):
        raise UserError("train seeds must be non-negative whole numbers")
    if len(set(sweep.train_seeds)) != len(sweep.train_seeds):
        raise UserError("train seeds must differ")
    if not _whole(sweep.episodes) or sweep.episodes < 1:
        raise UserError("episodes must be a positive whole number")
    if not _whole(sweep.eval_seed) or sweep.eval_seed < 0:
        raise UserError("eval_seed must be a non-negative whole number")
    if sweep.eval_env_kwargs is not None and not isinstance(sweep.eval_env_kwargs, dict):
        raise UserError("eval_env_kwargs must be a JSON object")
    return sweep


def _whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _find_recipe(folder: Path, name: str) -> Path | str:
    """A recipe file named in a sweep file: beside it, else as ``kinexplore train --config``
    finds it (a path from the working folder or a shipped recipe's name)."""
    beside = folder / name
    return beside if beside.is_file() else name


def run_sweep(sweep: Sweep, out: str | Path, *, workers: int = 1, backend: str = "local",
              address: str | None = None, progress: bool = True) -> dict[str, Any]:
    """Train and score every config x training seed not done yet in ``out``; aggregate all."""
    from ..evaluation.parallel import run_jobs

    out = Path(out)
    runs: dict[tuple[str, int], dict[str, Any]] = {}
    todo = []
    for name, recipe in sweep.configs.items():
        for seed in sweep.train_seeds:
            folder = out / name / f"seed_{seed}"
            job = (name, recipe, seed, str(folder), sweep.episodes, sweep.eval_seed,
                   sweep.eval_env_kwargs)
            done = read_score(folder)
            if done is None:
                todo.append(job)
                continue
            if done["setup"] != run_setup(job):
                raise UserError(f"{folder} holds a run of other settings; choose another --out "
                               "or remove it")
            runs[(name, seed)] = done
    at_once = min(workers, max(1, len(todo)))
    score_run = functools.partial(train_and_score, cores=run_cores(at_once, backend))
    for job, score in zip(todo, run_jobs(score_run, todo, workers=workers,
                                         backend=backend, address=address, progress=progress,
                                         desc="sweep", describe=lambda j: f"{j[0]} seed {j[2]}"),
                          strict=True):
        runs[(job[0], job[2])] = score
    result = {"train_seeds": list(sweep.train_seeds), "episodes": sweep.episodes,
              "eval_seed": sweep.eval_seed, "runs_done_before": len(runs) - len(todo),
              "configs": {name: aggregate([runs[(name, s)] for s in sweep.train_seeds])
                          for name in sweep.configs}}
    out.mkdir(parents=True, exist_ok=True)
    _write_atomically(out / SWEEP_NAME, dump_json(result) + "\n")
    return result


def run_setup(job: tuple) -> dict[str, Any]:
    """What a run's results depend on: recorded in its score and checked on resuming."""
    name, recipe, seed, _, episodes, eval_seed, eval_env_kwargs = job
    return {"config": name, "recipe": recipe, "train_seed": seed, "episodes": episodes,
            "eval_seed": eval_seed, "eval_env_kwargs": eval_env_kwargs}


def read_score(folder: Path) -> dict[str, Any] | None:
    """A finished run's score, or None if the run has not finished."""
    path = Path(folder) / SCORE_NAME
    return json.loads(path.read_text()) if path.is_file() else None


def run_cores(workers: int, backend: str) -> int:
    """The cores each run of a sweep trains on, its ``n_envs`` ``"auto"``: the machine's
    shared among the local runs at once, a task's CPUs on Ray."""
    from ..evaluation.parallel import RAY_TASK_CPUS, cpu_count

    return RAY_TASK_CPUS if backend == "ray" else max(1, cpu_count() // workers)


def train_and_score(job: tuple, cores: int | None = None) -> dict[str, Any]:
    """One sweep run (a job of :func:`run_sweep`): train unless the model exists, play the
    held-out episodes, write and return the score (``cores``: what ``n_envs`` ``"auto"``
    stands for, by default every core)."""
    from ..evaluation.harness import evaluate
    from ..policies import ModelFileError, check_model_file, learned_agent_factory
    from .train import MODEL_NAME, train

    name, recipe, seed, folder, episodes, eval_seed, eval_env_kwargs = job
    folder = Path(folder)
    config = config_from_values(recipe, {"seed": seed}).resolved(cores)
    model = folder / MODEL_NAME
    try:
        check_model_file(model)
    except ModelFileError:  # not trained, or interrupted while training or saving: start over
        train(config, folder, progress=False, force=True)
    played, _ = evaluate({name: learned_agent_factory(model)}, [config.dict_env], episodes,
                         eval_seed, progress=False,
                         env_kwargs={**config.env_kwargs, **(eval_env_kwargs or {})})
    score = {"setup": run_setup(job), "steps_to_success": [e.steps_to_success for e in played],
             "success": [bool(e.success) for e in played],
             "damaged": [bool(e.damaged) for e in played],
             "episodes": [e.public() for e in played]}
    _write_atomically(folder / SCORE_NAME, dump_json(score) + "\n")
    return score


def _write_atomically(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all (an interrupted write leaves no half file)."""
    partial = path.with_name(path.name + ".partial")
    partial.write_text(text)
    os.replace(partial, path)


def aggregate(runs: list[dict[str, Any]], seed: int = 0) -> dict[str, Any]:
    """IQM of the runs' per-episode steps to success with its bootstrap CI, each run's success
    rate and the damage rate.  ``seed`` seeds the bootstrap (the intervals are reproducible)."""
    steps = np.array([run["steps_to_success"] for run in runs], dtype=float)  # runs x episodes
    low, high = iqm_interval(steps, np.random.default_rng(seed))
    return {"runs": len(runs), "iqm_steps_to_success": iqm(steps),
            "iqm_ci": [low, high], "confidence": CONFIDENCE,
            "run_success_rate": [float(np.mean(run["success"])) for run in runs],
            "damaged": float(np.mean([run["damaged"] for run in runs]))}


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of every score (rliable's ``aggregate_iqm``)."""
    return float(trim_mean(np.asarray(scores, dtype=float), IQM_CUT, axis=None))


def iqm_interval(scores: np.ndarray, rng: np.random.Generator,
                 reps: int = BOOTSTRAP_REPS) -> tuple[float, float]:
    """Percentile interval of the IQM under the stratified bootstrap: for every episode seed
    (column) the runs (rows) are drawn with replacement."""
    scores = np.asarray(scores, dtype=float)
    runs, tasks = scores.shape
    rows = rng.integers(0, runs, size=(reps, runs, tasks))
    resampled = scores[rows, np.arange(tasks)]  # reps x runs x tasks
    stats = trim_mean(resampled.reshape(reps, -1), IQM_CUT, axis=1)
    tail = (1.0 - CONFIDENCE) / 2.0
    return float(np.quantile(stats, tail)), float(np.quantile(stats, 1.0 - tail))


def format_sweep(result: dict[str, Any]) -> str:
    """The aggregate table."""
    head = (f"{'config':<24} {'runs':>4} {'IQM steps':>9} {'95% CI':>19} {'damaged':>8}  "
            f"run success rates")
    lines = [head, "-" * len(head)]
    for name, row in result["configs"].items():
        low, high = row["iqm_ci"]
        medians = ", ".join(f"{m:.0%}" for m in row["run_success_rate"])
        lines.append(f"{name:<24} {row['runs']:>4} {row['iqm_steps_to_success']:9.3g} "
                     f"{f'[{low:.3g}, {high:.3g}]':>19} {row['damaged']:8.0%}  {medians}")
    lines.append(f"IQM: interquartile mean of every run's steps to success (a failure counts "
                 f"as the budget) on {result['episodes']} "
                 f"held-out episodes (seeds {result['eval_seed']} on), training seeds "
                 f"{', '.join(map(str, result['train_seeds']))}; CI: stratified bootstrap over "
                 f"the runs.")
    return "\n".join(lines)
