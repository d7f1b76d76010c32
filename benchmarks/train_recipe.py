"""A training recipe end to end: train (unless the model exists), then score the learned
policy against the random, paper-pipeline and info-seeking agents on the same seeded episodes
through the one harness; write the learning curve, the evaluation figure and the numbers.

The learned policy is scored twice: with the scripted agents' own estimator ("ppo", the default
of ``kinexplore evaluate``: it then differs from the scripted agents only in how it explores)
and from the environment's published belief ("ppo-belief").  Each agent's record also gives the
arc its episodes swept (the range of the grasps' relative angle in what it observed): how widely
it swings the object's joint.  Usage::

    python benchmarks/train_recipe.py --config agents/configs/scissors_ppo.json \
        --run runs/scissors_ppo --episodes 20
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from kinexplore.agents.harness import evaluate, format_table
from kinexplore.agents.policies import learned_agent_factory
from kinexplore.agents.scores import episode_scores, final_error_mm
from kinexplore.agents.shield import shielded_factory
from kinexplore.agents.train import MODEL_NAME, read_evaluations, train
from kinexplore.agents.train_config import load_config
from kinexplore.agents.train_env import SweptAngle, relative_angle
from kinexplore.baselines.agents import SCRIPTED_AGENTS

RESULTS = Path(__file__).resolve().parent / "results"
BASELINES = ("random", "paper-pipeline", "info-seeking")

MARGIN_RATIO = 0.7
MARGIN_SHARE = 0.75
"""Issue 5's "clear margin" over random, fixed before the information-reward recipe was
scored: ppo's median final error at most ``MARGIN_RATIO`` times random's, ppo better on at
least ``MARGIN_SHARE`` of the seeds (15 of 20), and no more damaged episodes than random."""


def clear_margin(episodes, per_agent: dict) -> tuple[bool, str]:
    """Does ppo beat random by the pre-stated margin?  (verdict, one line saying why)"""
    versus = paired(episodes, "ppo", "random")
    ratio = per_agent["ppo"]["median_final_error_mm"] / per_agent["random"]["median_final_error_mm"]
    need = int(np.ceil(MARGIN_SHARE * versus["seeds"]))
    checks = [ratio <= MARGIN_RATIO, versus["a_better"] >= need,
              per_agent["ppo"]["damaged"] <= per_agent["random"]["damaged"]]
    verdict = all(checks)
    return verdict, (
        f"clear margin over random {'MET' if verdict else 'NOT MET'}: median ratio "
        f"{ratio:.2f} (need <= {MARGIN_RATIO}), better on {versus['a_better']}/"
        f"{versus['seeds']} seeds (need >= {need}), damaged {per_agent['ppo']['damaged']:.0%} "
        f"(random {per_agent['random']['damaged']:.0%})")


class ArcRecorder:
    """An agent as it is, plus the arc (rad) the grasps' relative angle sweeps in what it
    observes: how widely it swings the object's joint.  Everything else is the agent's own
    (so the harness finds ``report`` exactly where the agent has one)."""

    def __init__(self, agent, robot, arcs: list) -> None:
        self._agent, self._robot, self._arcs = agent, robot, arcs
        self._swept = None

    def __getattr__(self, name):
        return getattr(self._agent, name)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        phi = relative_angle(self._robot, observation)
        if self._swept is None:
            self._swept = SweptAngle(phi)
            self._arcs.append(self._swept)
        else:
            self._swept.add(phi)
        return self._agent.predict(observation, state=state, episode_start=episode_start,
                                   deterministic=deterministic)


def recording(factory, arcs: list):
    def make(robot, seed=None):
        return ArcRecorder(factory(robot, seed=seed), robot, arcs)
    return make


SHIELDED_RANDOM = "random-shielded"
"""For a shielded recipe, the random agent behind the same shield: what the shield alone does."""


def baselines(shielded: bool) -> tuple[str, ...]:
    return (*BASELINES, SHIELDED_RANDOM) if shielded else BASELINES


def score_all(model: Path, env_id: str, episodes: int, seed: int, shielded: bool = False):
    """The episodes, their summary and the arc each episode swept (in episode order)."""
    agents = {"ppo": learned_agent_factory(model, "own"),
              "ppo-belief": learned_agent_factory(model, "belief"),
              **{name: SCRIPTED_AGENTS[name] for name in BASELINES}}
    if shielded:
        agents[SHIELDED_RANDOM] = shielded_factory(SCRIPTED_AGENTS["random"])
    arcs: list[SweptAngle] = []
    agents = {name: recording(factory, arcs) for name, factory in agents.items()}
    results, summary = evaluate(agents, [env_id], episodes, seed, progress=True)
    return results, summary, [a.range for a in arcs]


def paired(episodes, a: str, b: str) -> dict:
    """Per-seed comparison of agent a against agent b on final error."""
    ea = {e.seed: final_error_mm(e) for e in episodes if e.agent == a}
    eb = {e.seed: final_error_mm(e) for e in episodes if e.agent == b}
    seeds = sorted(set(ea) & set(eb))
    ratio = np.array([ea[s] / eb[s] for s in seeds])
    return {"seeds": len(seeds), "a_better": int(np.sum(ratio < 1.0)),
            "median_ratio": float(np.median(ratio)),
            "geometric_mean_ratio": float(np.exp(np.mean(np.log(ratio))))}


def arc_by_structure(episodes, arc_of: dict, agent: str) -> list[str]:
    """Two lines: the arcs an agent swept on the seeds it got the structure right and wrong."""
    right = {True: [], False: []}
    for e in episodes:
        if e.agent == agent:
            right[e.found_structure == e.true_structure].append(arc_of[(agent, e.seed)])
    return [f"{agent} arc on the {len(arcs)} seeds with the structure {word}: "
            + (", ".join(f"{a:.2f}" for a in sorted(arcs)) if arcs else "none")
            for word, arcs in (("right", right[True]), ("wrong", right[False]))]


def tensorboard_rewards(run: Path) -> list[tuple[int, float]]:
    try:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    except ImportError:
        return []
    points = []
    for folder in sorted((run / "tensorboard").glob("*")):
        acc = EventAccumulator(str(folder))
        acc.Reload()
        if "rollout/ep_rew_mean" in acc.Tags().get("scalars", []):
            points += [(s.step, s.value) for s in acc.Scalars("rollout/ep_rew_mean")]
    return sorted(points)


def plot_learning(run: Path, name: str, baselines: dict[str, float], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    evals = read_evaluations(run)
    rewards = tensorboard_rewards(run)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    if rewards:
        ax1.plot(*zip(*rewards, strict=True), color="C0")
    ax1.set_xlabel("environment steps")
    ax1.set_ylabel("mean training episode return")
    ax1.set_title(f"{name}: training return")
    if evals:
        t = [e["timesteps"] for e in evals]
        ax2.semilogy(t, [e["median_final_error_mm"] for e in evals], "o-", label="ppo (median)")
        ax2.semilogy(t, [e["mean_final_error_mm"] for e in evals], "x:", label="ppo (mean)")
    for i, (agent, value) in enumerate(baselines.items()):
        ax2.axhline(value, color=f"C{i + 2}", ls="--", lw=1, label=f"{agent} (median, final)")
    ax2.set_xlabel("environment steps")
    ax2.set_ylabel("final worst error, mm (0.5 deg = 1 mm)")
    ax2.set_title("harness evaluation during training (eval seeds)")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def plot_evaluation(episodes, name: str, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents = list(dict.fromkeys(e.agent for e in episodes))
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(15, 4.2))
    for i, agent in enumerate(agents):
        eps = [e for e in episodes if e.agent == agent]
        err = [final_error_mm(e) for e in eps]
        x = i + np.linspace(-0.2, 0.2, len(err))
        ax1.semilogy(x, err, "o", color=f"C{i}", alpha=0.7)
        ax1.semilogy([i - 0.3, i + 0.3], [np.median(err)] * 2, "k-", lw=2)
        dmg = [j for j, e in enumerate(eps) if e.damaged]
        ax1.semilogy(x[dmg], np.array(err)[dmg], "x", color="k", ms=9)
        ax3.bar(i, np.mean([e.damaged for e in eps]), color=f"C{i}")
    ax1.set_xticks(range(len(agents)), agents, rotation=20)
    ax1.set_ylabel("final worst error, mm (0.5 deg = 1 mm; x = damaged)")
    ax1.set_title(f"{name}: final error per episode (bar = median)")
    seeds = sorted({e.seed for e in episodes})
    by = {(e.agent, e.seed): final_error_mm(e) for e in episodes}
    for other in (a for a in agents if a != "ppo"):
        ax2.loglog([by[(other, s)] for s in seeds], [by[("ppo", s)] for s in seeds], "o",
                   color=f"C{agents.index(other)}", alpha=0.7, label=other)
    lim = ax2.get_xlim()
    ax2.loglog(lim, lim, "k--", lw=0.8)
    ax2.set_xlabel("other agent's final error, mm (same seed)")
    ax2.set_ylabel("ppo's final error, mm")
    ax2.set_title("per seed: below the diagonal, ppo wins")
    ax2.legend(fontsize=7)
    ax3.set_xticks(range(len(agents)), agents, rotation=20)
    ax3.set_ylabel("share of episodes damaged")
    ax3.set_title("damage (episode ends early)")
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, required=True)
    parser.add_argument("--run", type=Path, required=True, help="training output folder")
    parser.add_argument("--model", type=Path, help="model to score (default RUN/model.zip)")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tag", help="suffix of the result files (for a second model)")
    parser.add_argument("--train-seed", type=int,
                        help="train with this seed instead of the config's (results tagged "
                             "train_seedN unless --tag is given): the spread over training seeds")
    args = parser.parse_args()
    config = load_config(args.config, {"seed": args.train_seed})
    tag = args.tag or (None if args.train_seed is None else f"train_seed{args.train_seed}")
    name = args.config.stem + (f"_{tag}" if tag else "")
    model = args.model or args.run / MODEL_NAME
    if not model.is_file():
        train(config, args.run)
    episodes, summary, arcs = score_all(model, config.env, args.episodes, args.seed,
                                        config.shield)
    others = baselines(config.shield)
    arc_of = {(e.agent, e.seed): arc for e, arc in zip(episodes, arcs, strict=True)}
    per_agent = {a: {**episode_scores([e for e in episodes if e.agent == a]),
                     "median_arc_rad": float(np.median([arc_of[(a, e.seed)] for e in episodes
                                                        if e.agent == a]))}
                 for a in dict.fromkeys(e.agent for e in episodes)}
    comparisons = {f"ppo vs {b}": paired(episodes, "ppo", b)
                   for b in ("ppo-belief", *others)}
    # The scripted agents against random too: how far the floor can be beaten at all.
    comparisons.update({f"{b} vs random": paired(episodes, b, "random")
                        for b in others if b != "random"})
    margin, margin_line = clear_margin(episodes, per_agent)
    lines = [format_table(summary), "",
             f"{'agent':<15} {'median mm':>10} {'mean mm':>10} {'struct':>7} {'damaged':>8} "
             f"{'arc rad':>8}"]
    lines += [f"{a:<15} {s['median_final_error_mm']:10.4f} {s['mean_final_error_mm']:10.4f} "
              f"{s['structure_right']:7.0%} {s['damaged']:8.0%} {s['median_arc_rad']:8.2f}"
              for a, s in per_agent.items()]
    lines.append("arc rad: median over episodes of the range the grasps' relative angle swept")
    lines += arc_by_structure(episodes, arc_of, "ppo")
    lines += [""] + [f"{k}: {k.split(' vs ')[0]} better on {v['a_better']}/{v['seeds']} seeds, "
                     f"median error ratio {v['median_ratio']:.2f}, geometric mean "
                     f"{v['geometric_mean_ratio']:.2f}"
                     for k, v in comparisons.items()]
    lines += ["", margin_line]
    lines.append(f"(model {model.name} of {config.timesteps} planned steps, training seed "
                 f"{config.seed}; {args.episodes} "
                 f"seeds from {args.seed}; default env settings, as kinexplore evaluate)")
    text = "\n".join(lines)
    print(text)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"recipe_{name}.txt").write_text(text + "\n")
    payload = {"config": config.to_json(), "model": model.name, "per_agent": per_agent,
               "comparisons": comparisons, "clear_margin": margin, "summary": summary,
               "episodes": [{**e.public(), "final_error_mm": final_error_mm(e),
                             "arc_rad": arc_of[(e.agent, e.seed)]} for e in episodes],
               "evaluations_during_training": read_evaluations(args.run)}
    (RESULTS / f"recipe_{name}.json").write_text(json.dumps(payload, indent=2) + "\n")
    plot_learning(args.run, name, {a: per_agent[a]["median_final_error_mm"] for a in others},
                  RESULTS / f"recipe_{name}_learning.png")
    plot_evaluation(episodes, name, RESULTS / f"recipe_{name}_eval.png")


if __name__ == "__main__":
    main()
