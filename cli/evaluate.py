"""``kinexplore evaluate``: every agent on every environment, seeded; table, CSV, JSON, plots."""

from __future__ import annotations

import argparse
import csv
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..agents.evaluation.episode_log import EPISODES_LOG, EpisodeLog, run_header
from ..agents.names import SHIELD_SUFFIX, resolve_agents
from ..agents.records import UserError, dump_json, writable_folder
from ..agents.weights import ALLOW_PICKLE_OPTION, UnsafePickleWarning
from ..constants import RECORD_EPISODES, TEST_SEEDS_FROM
from .common import Interrupted, Subcommands, parse_json_object

if TYPE_CHECKING:  # the harness loads Gymnasium: imported when a command runs
    from ..agents.evaluation.episode import Episode

DEFAULT_EPISODES = 20
"""Episodes per agent and environment of a plain ``kinexplore evaluate``: the fewest whose
paired comparisons are reported (``MIN_PAIRED_SEEDS`` of the summary)."""
DEFAULT_AGENTS = ("paper-pipeline", "info-seeking", "random")
"""The agents of a plain ``kinexplore evaluate``: the paper's procedure, the strongest scripted
explorer and random exploration, the reference of the paired comparisons; with the default
episodes they play in under half a minute on 2 cores (26 s on a fresh clone,
benchmarks/results/evaluate_defaults.txt)."""
PARALLEL_FROM = 20
"""Fewest episodes that ``kinexplore evaluate`` plays in one process per CPU by default: a
worker process starts in about 2 s of CPU (its imports), about what 10 episodes of a scripted
agent take (0.2 s each on average: 36 in 9.4 s CPU with the start-up), so fewer run quicker
in this process."""
ENV_KWARGS_EXAMPLE = '{"damage_force": 100.0}'


def add_parser(sub: Subcommands) -> None:
    from ..agents.evaluation.privileged import ORACLE_NAME
    from ..agents.pretrained import PRETRAINED
    from ..baselines.agents import SCRIPTED_AGENTS
    from ..envs.registration import ENV_IDS, TIER_IDS

    p = sub.add_parser(
        "evaluate",
        help="score agents on seeded episodes (the main job)",
        description="Score scripted agents and shipped policies (by name) and trained policies "
        "(a model.zip path) on "
        "the same seeded episodes of every environment: an episode ends at a confident "
        "identification, which is a success when it is right and within 1 mm / 0.5 deg with "
        "nothing damaged; success rates, median steps to success, damage and false "
        "identifications with 95 % intervals, per-seed comparisons with random exploration "
        "(from 20 seeds), and the success-against-budget figure.",
        epilog=reproduce_epilog(),
    )
    p.add_argument("--agent", action="append", metavar="NAME|PATH",
                   help="a scripted agent or shipped policy by name, a trained model .zip or "
                   "an entry point module:callable (these two play in their own process), "
                   f"each with the suffix {SHIELD_SUFFIX} to score it behind the safety shield "
                   f"(repeatable; default: {', '.join(DEFAULT_AGENTS)}); scripted agents: "
                   f"{', '.join(SCRIPTED_AGENTS)}; shipped policies (the train extra): "
                   f"{', '.join(PRETRAINED)}; the privileged {ORACLE_NAME} (the measured limit; "
                   "only by name)")
    p.add_argument(ALLOW_PICKLE_OPTION, action="store_true",
                   help="unpickle the model .zip files given (stable-baselines3's own load), "
                   "which runs any code a file holds: only for files you trust; by default a "
                   "model is read weights-only and one that would run code is refused")
    p.add_argument("--all-agents", action="store_true",
                   help="every scripted agent (instead of the default three)")
    p.add_argument("--env", action="append", metavar="ID",
                   help=f"environment id (repeatable; default: all of {', '.join(ENV_IDS)}; "
                   f"the tiers: {', '.join(TIER_IDS)}; kinexplore list names them all, with "
                   "the flat variants, which agents play as these ids)")
    p.add_argument("--env-kwargs", metavar="JSON",
                   help=f"keyword arguments of gym.make as a JSON object, e.g. "
                   f"'{ENV_KWARGS_EXAMPLE}'")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES,
                   help=f"episodes per agent and environment (default {DEFAULT_EPISODES})")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    p.add_argument("--out", metavar="DIR",
                   help=f"write episodes.csv, results.json and plots here, and each episode "
                   f"as it finishes to {EPISODES_LOG}: an interrupted run (SIGINT or "
                   "SIGTERM: exit 130) writes what it finished, and the same command again "
                   "plays only the rest")
    p.add_argument("--video", metavar="DIR",
                   help="record every episode as an mp4 here (needs the render extra)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    from ..agents.evaluation.parallel import add_execution_arguments

    add_execution_arguments(p, "episodes", every_cpu=True)
    p.set_defaults(func=run)


README_AGENTS = ("oracle", "ppo-linkage", "random+shield")
"""The agents of the README's results table: the limit, the best agent on ``Linkage-v0``, and
random exploration behind the shield."""


def reproduce_epilog() -> str:
    """The command that plays again the episodes of a row of the README's results table (the
    records of ``benchmarks/bench_limit.py``: the test split, :data:`RECORD_EPISODES` seeds)."""
    agents = " ".join(f"--agent {a}" for a in README_AGENTS)
    return (f"The README's results table, Linkage-v0's row (long: {RECORD_EPISODES} episodes of "
            f"each agent on the test split): kinexplore evaluate --env kinexplore/Linkage-v0 "
            f"--seed {TEST_SEEDS_FROM} --episodes {RECORD_EPISODES} {agents}. Every id and "
            "agent name, the flat ids too: kinexplore list.")


def default_workers(args: argparse.Namespace, jobs: int) -> int:
    """``--workers`` as given; by default one per CPU for :data:`PARALLEL_FROM` episodes or
    more on the local backend, else 1."""
    from ..agents.evaluation.parallel import cpu_count

    if args.workers is not None:
        return int(args.workers)
    return cpu_count() if args.backend == "local" and jobs >= PARALLEL_FROM else 1


def resolve_envs(ids: list[str] | None) -> list[str]:
    """The ids asked for (the default: the three base environments, not the tiers)."""
    from ..envs.registration import ENV_IDS, TIER_IDS

    if not ids:
        return list(ENV_IDS)
    known = ENV_IDS + TIER_IDS
    for env_id in ids:
        if env_id not in known:
            raise UserError(f"unknown environment {env_id!r}; expected one of {', '.join(known)}")
    return list(ids)


def parse_env_kwargs(text: str | None, env_ids: list[str]) -> dict | None:
    """``--env-kwargs`` as a dict, checked by making each environment once with it, so that a
    bad keyword is reported before any episode runs."""
    if text is None:
        return None
    import gymnasium as gym

    kwargs = parse_json_object(text, "--env-kwargs", ENV_KWARGS_EXAMPLE)
    if kwargs.get("flat"):
        raise UserError("--env-kwargs: agents play the environments' own Dict spaces; flat "
                        "is for generic RL code (a learned model's flat view is rebuilt)")
    for env_id in env_ids:
        try:
            gym.make(env_id, **kwargs).close()
        except (TypeError, ValueError) as err:
            raise UserError(f"--env-kwargs rejected by {env_id}: {err}") from err
    return kwargs


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {args.episodes}")
    if args.seed < 0:
        raise UserError(f"--seed must be non-negative, got {args.seed}")
    from ..agents.evaluation.parallel import check_execution

    if args.agent and args.all_agents:
        raise UserError("--all-agents plays every scripted agent: give it or --agent, not both")
    check_execution(1 if args.workers is None else args.workers, args.backend, args.address)
    out_dir = writable_folder(args.out) if args.out else None
    env_ids = resolve_envs(args.env)
    env_kwargs = parse_env_kwargs(args.env_kwargs, env_ids)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnsafePickleWarning)
        agents = resolve_agents(args.agent or (None if args.all_agents
                                               else list(DEFAULT_AGENTS)),
                                allow_pickle=args.allow_pickle)
    for warning in caught:  # the opt-in's warning as one line, any other as Python shows it
        if issubclass(warning.category, UnsafePickleWarning):
            print(f"warning: {warning.message}", file=sys.stderr)
        else:
            warnings.showwarning(warning.message, warning.category, warning.filename,
                                 warning.lineno)
    workers = default_workers(args, len(agents) * len(env_ids) * args.episodes)
    if args.video:
        from gymnasium.error import DependencyNotInstalled

        from ..envs.video import check_video_dependencies

        try:
            check_video_dependencies()
        except DependencyNotInstalled as err:
            raise UserError(f"--video: {err}") from None
        writable_folder(args.video, "--video")
    from ..agents.evaluation.harness import evaluate

    for factory in agents.values():
        assumed = getattr(factory, "assumed", None)  # a model without a training record
        if assumed:
            print(assumed, file=sys.stderr)
    log = open_log(out_dir, env_kwargs) if out_dir is not None else None
    seeds = range(args.seed, args.seed + args.episodes)
    finished = [e for e in (log.finished if log is not None else [])
                if e.agent in agents and e.env in env_ids and e.seed in seeds]
    if log is not None and finished:
        print(f"resuming from {log.path}: {len(finished)} episodes played already",
              file=sys.stderr)
    played: list[Episode] = []

    def keep(episode: Episode) -> None:
        played.append(episode)
        if log is not None:
            try:
                log.append(episode)
            except OSError as err:
                raise UserError(f"--out {out_dir}: writing {log.path.name} failed "
                                f"({err.strerror or err})") from err

    total = len(agents) * len(env_ids) * args.episodes
    try:
        episodes, _ = evaluate(agents, env_ids, args.episodes, args.seed,
                               progress=not args.no_progress and not args.json,
                               env_kwargs=env_kwargs, video_dir=args.video,
                               workers=workers, backend=args.backend, address=args.address,
                               finished=finished, on_episode=keep)
    except KeyboardInterrupt as err:
        kept = in_play_order([*finished, *played], env_ids, list(agents))
        if kept:
            report(args, out_dir, kept, partial=True)
        where = (f"; partial results in {out_dir}, and the same command again plays the rest"
                 if out_dir is not None else " (with --out DIR they would be kept)")
        raise Interrupted(f"{str(err) or 'stopped by SIGINT'} after {len(kept)} of {total} "
                          f"episodes{where}") from None
    finally:
        if log is not None:
            log.close()
    report(args, out_dir, episodes, partial=False)
    return 0


def open_log(out_dir: Path, env_kwargs: dict | None) -> EpisodeLog:
    """The episode log of ``out_dir`` for a run with ``env_kwargs`` (with the episodes an
    interrupted run of the same settings finished there)."""
    return EpisodeLog(out_dir, run_header(env_kwargs, None))


def in_play_order(episodes: list[Episode], env_ids: list[str],
                  agents: list[str]) -> list[Episode]:
    """``episodes`` in the harness's order: by environment, then agent, then seed."""
    return sorted(episodes, key=lambda e: (env_ids.index(e.env), agents.index(e.agent),
                                           e.seed))


def report(args: argparse.Namespace, out_dir: Path | None, episodes: list[Episode],
           partial: bool) -> None:
    """Print the results (table or JSON) and write them into ``out_dir``; ``partial``: of an
    interrupted run (the JSON says so)."""
    from ..agents.evaluation.summary import format_table, summarize

    summary = summarize(episodes)
    payload = {"episodes": [e.public() for e in episodes], "summary": summary,
               "partial": partial}
    # the results reach stdout first: a folder that fails while being written loses nothing
    print(dump_json(payload) if args.json else format_table(summary), flush=True)
    if out_dir is not None:
        try:
            write_outputs(out_dir, episodes, payload)
        except OSError as err:
            raise UserError(f"--out {out_dir}: writing the results failed "
                           f"({err.strerror or err}); they are printed above") from err
        if not args.json and not partial:  # a partial run says so in its one line
            print(f"\nwrote {out_dir}/episodes.csv, results.json, success.png, errors.png, "
                  "forces.png", file=sys.stderr)


CSV_FIELDS = ("env", "agent", "seed", "true_structure", "found_structure",
              "structure_probability", "true_mobility", "found_mobility", "identified_step",
              "success", "false_identification", "damaged", "worst_length_error",
              "worst_angle_error", "steps", "budget", "steps_to_tolerance", "peak_force",
              "peak_torque", "peak_drift", "physics_failure", "wall_time", "privileged")


def write_outputs(out_dir: Path, episodes: list[Episode], payload: dict[str, Any]) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "episodes.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(CSV_FIELDS + ("param_errors",))
        for e in episodes:
            d = e.public()
            writer.writerow([d[k] for k in CSV_FIELDS] + [
                ";".join(f"{k}={v:.6g}" for k, v in d["param_errors"].items())])
    (out_dir / "results.json").write_text(dump_json(payload) + "\n")
    plot(out_dir, episodes)


def plot(out_dir: Path, episodes: list[Episode]) -> None:
    """success.png (the headline figure), errors.png and forces.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..agents.evaluation.summary import plot_success

    plot_success(episodes, out_dir / "success.png")
    envs = sorted({e.env for e in episodes})
    agents = sorted({e.agent for e in episodes})
    colours = {a: plt.cm.tab10(i % 10) for i, a in enumerate(agents)}
    first_seed = min(e.seed for e in episodes)

    def figure(name: str, ylabel: str, trace: Callable[[Episode], list[float]],
               log: bool) -> None:
        fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.6), squeeze=False)
        for ax, env in zip(axes[0], envs, strict=True):
            for e in (e for e in episodes if e.env == env):
                values = trace(e)
                (ax.semilogy if log else ax.plot)(
                    range(1, len(values) + 1), values, color=colours[e.agent], alpha=0.6,
                    lw=0.8, label=e.agent if e.seed == first_seed else None)
            ax.set_title(env.split("/")[-1])
            ax.set_xlabel("step")
            ax.set_ylabel(ylabel)
        axes[0][0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)

    # the posterior's error in mm (angles at 0.5 deg per mm; a wrong structure plots at 250)
    figure("errors.png", "identifier's error (mm, 0.5 deg as 1 mm)",
           lambda e: [1e3 * x for x in e.error_trace], log=True)
    figure("forces.png", "peak interaction force (N)", lambda e: e.force_trace, log=False)
