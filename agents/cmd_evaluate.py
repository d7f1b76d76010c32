"""``kinexplore evaluate``: every agent on every environment, seeded; table, CSV, JSON, plots."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from .cli_common import CliError, dump_json, parse_json_object, writable_folder

DEFAULT_EPISODES = 2
ENV_KWARGS_EXAMPLE = '{"damage_force": 100.0}'


def add_parser(sub) -> None:
    from ..baselines.agents import SCRIPTED_AGENTS
    from ..envs.registration import ENV_IDS

    p = sub.add_parser(
        "evaluate",
        help="score agents on seeded episodes (the main job)",
        description="Score scripted agents (by name) and trained policies (a model.zip path) on "
        "the same seeded episodes of every environment: mobility and structure found, "
        "parameter errors, steps to reach 1 mm / 0.5 deg, peak interaction force, damage.",
    )
    p.add_argument("--agent", action="append", metavar="NAME|PATH",
                   help="a scripted agent name or a trained model .zip (repeatable; default: "
                   f"every scripted agent); scripted agents: {', '.join(SCRIPTED_AGENTS)}")
    p.add_argument("--env", action="append", metavar="ID",
                   help=f"environment id (repeatable; default: all of {', '.join(ENV_IDS)})")
    p.add_argument("--env-kwargs", metavar="JSON",
                   help=f"keyword arguments of gym.make as a JSON object, e.g. "
                   f"'{ENV_KWARGS_EXAMPLE}'")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES,
                   help=f"episodes per agent and environment (default {DEFAULT_EPISODES})")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    p.add_argument("--out", metavar="DIR", help="write episodes.csv, results.json and plots here")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    from .parallel import add_execution_arguments

    add_execution_arguments(p, "episodes")
    p.set_defaults(func=run)


def resolve_agents(names: list[str] | None) -> dict[str, object]:
    from ..baselines.agents import SCRIPTED_AGENTS

    if not names:
        return dict(SCRIPTED_AGENTS)
    out = {}
    for name in names:
        if name in SCRIPTED_AGENTS:
            out[name] = SCRIPTED_AGENTS[name]
        elif name.endswith(".zip") or Path(name).suffix == ".zip":
            from .policies import ModelFileError, learned_agent_factory

            try:
                factory = learned_agent_factory(name)
            except ModelFileError as err:
                raise CliError(str(err)) from err
            out[Path(name).stem if Path(name).stem != "model" else str(Path(name).parent.name)
                or "model"] = factory
        else:
            raise CliError(f"unknown agent {name!r}; expected one of "
                           f"{', '.join(SCRIPTED_AGENTS)} or a path to a model .zip")
    return out


def resolve_envs(ids: list[str] | None) -> list[str]:
    from ..envs.registration import ENV_IDS

    if not ids:
        return list(ENV_IDS)
    for env_id in ids:
        if env_id not in ENV_IDS:
            raise CliError(f"unknown environment {env_id!r}; expected one of {', '.join(ENV_IDS)}")
    return list(ids)


def parse_env_kwargs(text: str | None, env_ids: list[str]) -> dict | None:
    """``--env-kwargs`` as a dict, checked by making each environment once with it, so that a
    bad keyword is reported before any episode runs."""
    if text is None:
        return None
    import gymnasium as gym

    kwargs = parse_json_object(text, "--env-kwargs", ENV_KWARGS_EXAMPLE)
    for env_id in env_ids:
        try:
            gym.make(env_id, **kwargs).close()
        except (TypeError, ValueError) as err:
            raise CliError(f"--env-kwargs rejected by {env_id}: {err}") from err
    return kwargs


def run(args) -> int:
    if args.episodes < 1:
        raise CliError(f"--episodes must be at least 1, got {args.episodes}")
    if args.seed < 0:
        raise CliError(f"--seed must be non-negative, got {args.seed}")
    from .parallel import check_execution

    check_execution(args.workers, args.backend, args.address)
    out_dir = writable_folder(args.out) if args.out else None
    env_ids = resolve_envs(args.env)
    env_kwargs = parse_env_kwargs(args.env_kwargs, env_ids)
    agents = resolve_agents(args.agent)
    from .harness import evaluate, format_table

    episodes, summary = evaluate(agents, env_ids, args.episodes, args.seed,
                                 progress=not args.no_progress and not args.json,
                                 env_kwargs=env_kwargs, workers=args.workers,
                                 backend=args.backend, address=args.address)
    payload = {"episodes": [e.public() for e in episodes], "summary": summary}
    # the results reach stdout first: a folder that fails while being written loses nothing
    print(dump_json(payload) if args.json else format_table(summary), flush=True)
    if out_dir is not None:
        try:
            write_outputs(out_dir, episodes, payload)
        except OSError as err:
            raise CliError(f"--out {out_dir}: writing the results failed "
                           f"({err.strerror or err}); they are printed above") from err
        if not args.json:
            print(f"\nwrote {out_dir}/episodes.csv, results.json, errors.png, forces.png",
                  file=sys.stderr)
    return 0


CSV_FIELDS = ("env", "agent", "seed", "true_structure", "found_structure", "true_mobility",
              "found_mobility", "worst_length_error", "worst_angle_error", "steps",
              "steps_to_tolerance", "peak_force", "peak_torque", "peak_drift", "damaged",
              "physics_failure",
              "wall_time")


def write_outputs(out_dir: Path, episodes, payload: dict) -> None:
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


def plot(out_dir: Path, episodes) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .harness import error_mm

    envs = sorted({e.env for e in episodes})
    agents = sorted({e.agent for e in episodes})
    colours = {a: plt.cm.tab10(i % 10) for i, a in enumerate(agents)}
    first_seed = min(e.seed for e in episodes)

    def figure(name: str, height: float, ylabel: str, draw) -> None:
        """One panel per environment; ``draw(ax, episode, style)`` plots one episode."""
        fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), height), squeeze=False)
        for ax, env in zip(axes[0], envs, strict=True):
            for e in (e for e in episodes if e.env == env):
                draw(ax, e, {"color": colours[e.agent],
                             "label": e.agent if e.seed == first_seed else None})
            ax.set_title(env.split("/")[-1])
            ax.set_xlabel("step")
            ax.set_ylabel(ylabel)
        axes[0][0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)

    def errors(ax, e, style) -> None:
        # a wrong structure plots at WRONG_STRUCTURE_MM so that it shows
        err = [error_mm(length, angle) for _, length, angle in e.trace]
        ax.semilogy([t for t, _, _ in e.trace], err, alpha=0.7, **style)
        ax.axhline(1.0, color="k", lw=0.8, ls="--")

    figure("errors.png", 4.0, "worst error (mm, 0.5 deg as 1 mm)", errors)
    figure("forces.png", 3.5, "interaction force (N)",
           lambda ax, e, style: ax.plot(e.force_trace, alpha=0.6, lw=0.8, **style))
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.5), squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        for e in (e for e in episodes if e.env == env):
            ax.plot(e.force_trace, color=colours[e.agent], alpha=0.6, lw=0.8,
                    label=e.agent if e.seed == min(x.seed for x in episodes) else None)
        ax.set_title(env.split("/")[-1])
        ax.set_xlabel("step")
        ax.set_ylabel("interaction force (N)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "forces.png", dpi=110)
    plt.close(fig)
