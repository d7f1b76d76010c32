"""``kinexplore train``: stable-baselines3 training of an exploration policy."""

from __future__ import annotations

import argparse
import sys

from ..agents.records import dump_json
from ..agents.training.train_config import (
    ALGOS,
    AUTO,
    PPO_ROLLOUT,
    VEC_ENVS,
    load_config,
    recipe_names,
)
from .common import Subcommands

LATEST = "latest"
"""What a bare ``--resume`` stands for: the checkpoint of the most steps in ``--out``."""


def add_parser(sub: Subcommands) -> None:
    p = sub.add_parser(
        "train",
        help="train an exploration policy with stable-baselines3 (needs the train extra)",
        description="Train PPO or SAC on a kinexplore environment. Writes DIR/model.zip, "
        "DIR/config.json (the exact configuration), tensorboard logs in DIR/tensorboard, "
        "checkpoints in DIR/checkpoints, the periodic harness evaluations in "
        "DIR/evaluations.jsonl and the best model on them in DIR/best_model.zip. "
        "A non-empty DIR is refused unless --resume continues the run in it or --force "
        "replaces it. Stopped by SIGINT or SIGTERM, a run saves a checkpoint of what it has "
        "trained and exits 130; the same command with --resume continues it. Options given "
        "here override the --config file.",
    )
    p.add_argument("--algo", choices=ALGOS, help="algorithm (default ppo)")
    p.add_argument("--env", metavar="ID",
                   help="environment id: any kinexplore id, the tiers and flat variants too "
                   "(kinexplore list names them; default kinexplore/Scissors-v0)")
    p.add_argument("--timesteps", type=int, metavar="N", help="total environment steps")
    p.add_argument("--seed", type=int, metavar="S", help="seed of the model and environments")
    p.add_argument("--n-envs", type=env_count, metavar="K|auto",
                   help=f"parallel environments (default {AUTO}: one per usable core; more "
                   "than one run in subprocesses unless --vec-env says otherwise; PPO's "
                   f"n_steps, unless the recipe sets it, is {PPO_ROLLOUT} over K)")
    p.add_argument("--vec-env", choices=VEC_ENVS,
                   help=f"DummyVecEnv, SubprocVecEnv, or the native vector env (the envs in "
                   f"one process, their physics batched); default {AUTO}: SubprocVecEnv for "
                   "more than one env")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder")
    p.add_argument("--config", metavar="FILE|NAME",
                   help="JSON training recipe: a file, or the name of a shipped recipe "
                   f"({', '.join(recipe_names())})")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", metavar="PATH", nargs="?", const=LATEST,
                       help="continue from a checkpoint .zip (without PATH: the latest in "
                       "--out, such as the one an interrupted run saves) up to --timesteps in "
                       "total (in a non-empty --out: continue its evaluation log and best "
                       "model)")
    again.add_argument("--force", action="store_true",
                       help="replace the run already in a non-empty --out")
    p.add_argument("--json", action="store_true", help="print the run's summary as JSON")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..agents.optional import require_sb3
    from ..agents.records import UserError

    config = load_config(args.config, {  # every registered id, checked with the config
        "algo": args.algo, "env": args.env, "timesteps": args.timesteps, "seed": args.seed,
        "n_envs": args.n_envs, "vec_env": vec_env_choice(args.n_envs, args.vec_env)})
    require_sb3()
    from ..agents.policies import ModelFileError
    from ..agents.training.train import (
        RunFolderError,
        latest_checkpoint,
        read_evaluations,
        train,
    )

    try:
        resume = latest_checkpoint(args.out) if args.resume == LATEST else args.resume
        # a progress bar only on a terminal: a log file gets no carriage-return updates
        path = train(config, args.out, resume=resume, force=args.force,
                     progress=not args.no_progress and not args.json and sys.stderr.isatty())
    except (RunFolderError, ModelFileError) as err:
        raise UserError(str(err)) from err
    evaluations = read_evaluations(args.out)
    last = evaluations[-1] if evaluations else None
    summary = {"model": str(path), "config": str(path.with_name("config.json")),
               "timesteps": config.timesteps, "last_evaluation": last}
    if args.json:
        print(dump_json(summary))
    else:
        if last:
            print(f"last evaluation at {last['timesteps']} steps: success "
                  f"{last['success_rate']:.0%}, median steps to success "
                  f"{last['median_steps_to_success']:.0f}, damaged {last['damage_rate']:.0%}, "
                  f"false identifications {last['false_identification_rate']:.0%}")
        print(f"wrote {path} and {summary['config']}", file=sys.stderr)
    return 0


def env_count(text: str) -> int | str:
    """``--n-envs``: ``auto`` or a positive whole number."""
    if text == AUTO:
        return AUTO
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected {AUTO} or a positive whole number, got "
                                         f"{text!r}")
    return value


def vec_env_choice(n_envs: int | str | None, vec_env: str | None) -> str | None:
    """The vector env the command line asks for: ``--vec-env`` if given, else ``auto``
    (subprocesses for more than one env) when ``--n-envs`` is ``auto`` or more than one (None
    leaves the recipe's choice)."""
    if vec_env is not None:
        return vec_env
    return AUTO if n_envs == AUTO or (isinstance(n_envs, int) and n_envs > 1) else None
