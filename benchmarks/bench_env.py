"""Steps per second of kinexplore ids (random actions) against gym-pusht's PushT-v0 in the same
run, with the bounds that say what work on each part of a step could reach.

For each id the CPU time of a step is split into the online identifier's updates
(``OnlineIdentifier.add``, and the share of its rare events in it: first fits, restarts, checks
before a claim, relinearizations; see ``identifier_clocks.py``), the world's step
(``World.step``: the Python servo loop around pymunk's substeps) and pymunk's own substeps
inside it (``Space.step``).  Three bounds follow:

* *no identifier*: the rate with the identifier's time taken out;
* *per sample free*: the rate with only the identifier's per-sample path taken out (its rare
  events kept): what a compiled or batched filter pass alone could reach;
* *floor*: the rate with the identifier's time taken out and the world's step cut to pymunk's
  own substeps, that is with only the observation, measurement, reward, health checks,
  wrappers and action sampling left in Python.  No work on the identifier and the servo loop
  alone can make a step faster than this.

The machine may be shared, so PushT and every id are measured in turns (PushT, then each id,
repeated), each figure is the best of its turns, and the ratios to PushT are given both in CPU
time (which other processes' load disturbs least) and in wall time; the load average at the
start and the end is recorded.

A second, profiled pass of each turn splits the step into its parts (:data:`PARTS`): the
identifier's per-sample path and its rare events, the measurement, the reward, the
observation, the info, the action's parsing and push, the health check, the world's Python
around pymunk, pymunk itself, the resets, and the rest (Gymnasium's wrappers, the step's glue
and the benchmark's action sampling).

``--before DIR`` measures an earlier checkout in the same run: DIR holds that checkout as a
folder named ``kinexplore`` (``git worktree add DIR/kinexplore <commit>``), and every turn
measures it beside this one, each in its own process, so that the record holds the speed-up of
this commit over that one on the same machine at the same load.

PushT runs in its own virtual environment (gym-pusht needs pymunk < 7); pass its Python with
``--pusht-python`` (create it with ``benchmarks/make_pusht_venv.sh``).  Writes a JSON record to
``--out`` (stamped with the commit) and prints a table.  Usage::

    python benchmarks/bench_env.py --pusht-python ../venv-pusht/bin/python \
        --before ../before --out benchmarks/results/env_speed.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import pymunk
from common import stamp, stamp_line, time_calls
from identifier_clocks import rare_event_clock

import kinexplore.envs  # noqa: F401
from kinexplore.envs import ENV_IDS
from kinexplore.envs.world import World

PUSHT = "gym_pusht/PushT-v0"


PARTS = (("measure", "_measure"), ("reward", "_rewards"), ("observation", "_observe"),
         ("info", "_info"), ("command", "command"), ("health check", "physics_failure"),
         ("reset", "reset"))
"""(name, LinkageEnv method) of the step's parts the profile clocks besides the identifier and
the world; none of them calls another."""


def env_rates(env_id: str, steps: int, seed: int, profile: bool = False) -> dict[str, float]:
    """Wall and CPU steps per second of the environment under random actions, and its CPU
    time split into the identifier (and its rare events), the world's step and pymunk's
    substeps (s); with ``profile``, also every part of :data:`PARTS` (s, keys ``part:NAME``)."""
    from kinexplore.envs.linkage_env import LinkageEnv

    env = gym.make(env_id)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    identifier = time_calls(env.unwrapped.identifier, "add")
    world, space = World.step, pymunk.Space.step
    world_timer, space_timer = time_calls(World, "step"), time_calls(pymunk.Space, "step")
    saved = {method: getattr(LinkageEnv, method) for _, method in PARTS} if profile else {}
    parts = {name: time_calls(LinkageEnv, method) for name, method in PARTS} if profile else {}
    try:
        with rare_event_clock() as rare:
            start, cpu = time.perf_counter(), time.process_time()
            for _ in range(steps):
                _, _, term, trunc, _ = env.step(env.action_space.sample())
                if term or trunc:
                    env.reset()
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    finally:
        World.step, pymunk.Space.step = world, space  # type: ignore[method-assign]
        for method, inner in saved.items():
            setattr(LinkageEnv, method, inner)
        env.close()
    return {"wall": steps / wall, "cpu": steps / cpu, "cpu_s": cpu,
            "identifier_s": identifier.seconds, "rare_events_s": rare.seconds,
            "world_s": world_timer.seconds,
            "pymunk_s": space_timer.seconds,
            **{f"part:{name}": timer.seconds for name, timer in parts.items()}}


def profile_ms(r: dict[str, float], steps: int) -> dict[str, float]:
    """A profiled turn's parts in ms per step, the rest being what no part clocks."""
    ms = {"identifier per sample": r["identifier_s"] - r["rare_events_s"],
          "identifier rare events": r["rare_events_s"],
          **{name: r[f"part:{name}"] for name, _ in PARTS},
          "world Python": r["world_s"] - r["pymunk_s"], "pymunk": r["pymunk_s"]}
    ms["rest (wrappers, glue, action sampling)"] = r["cpu_s"] - sum(ms.values())
    return {k: 1e3 * v / steps for k, v in ms.items()}


def rates_in_process(env_id: str, steps: int, seed: int, path: str | None,
                     profile: bool) -> dict[str, float]:
    """:func:`env_rates` in a fresh process, importing kinexplore from ``path`` if given."""
    env = dict(os.environ)
    if path is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(Path(path).resolve()),
                                             env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    argv = [sys.executable, __file__, "--worker", env_id, "--steps", str(steps), "--seed",
            str(seed), *(["--profile"] if profile else [])]
    out = subprocess.run(argv, capture_output=True, text=True, check=True, env=env,
                         cwd=Path(__file__).parent)
    return json.loads(out.stdout.strip().splitlines()[-1])


def pusht_rates(python: str, steps: int, seed: int) -> dict[str, float]:
    script = Path(__file__).with_name("bench_pusht.py")
    out = subprocess.run([python, str(script), "--steps", str(steps), "--seed", str(seed)],
                         capture_output=True, text=True, check=True)
    line = json.loads(out.stdout.strip().splitlines()[-1])
    return {"wall": line["steps_per_s"], "cpu": line["cpu_steps_per_s"]}


def best(runs: list[dict[str, float]]) -> dict[str, float]:
    """The turn of the fewest CPU seconds per step, with its wall rate the best of all turns."""
    chosen = dict(max(runs, key=lambda r: r["cpu"]))
    chosen["wall"] = max(r["wall"] for r in runs)
    return chosen


def profile_table(record: dict, ids: list[str]) -> list[str]:
    """The profile of each id (ms per step), beside the earlier checkout's if measured."""
    before = record.get("before", {}).get("envs", {})
    lines = [""]
    for env_id in ids:
        now = record["envs"][env_id]
        was = before.get(env_id)
        title = f"profile of {env_id} (CPU ms per step)"
        if was:
            title += (f": this commit {1e3 / now['cpu_steps_per_s']:.3f} ms, "
                      f"{record['before']['commit'][:7]} {1e3 / was['cpu_steps_per_s']:.3f} ms, "
                      f"{now['speedup_over_before_cpu']:.2f}x the steps per second")
        lines.append(title)
        for part, ms in now["profile_ms_per_step"].items():
            old = f"{was['profile_ms_per_step'][part]:8.3f}" if was else ""
            lines.append(f"  {part:40s} {ms:8.3f} {old}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", action="append", metavar="ID",
                        help=f"an id to measure (repeatable; default all of {', '.join(ENV_IDS)})")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many turns")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None)
    parser.add_argument("--before", metavar="DIR",
                        help="a folder holding an earlier checkout as 'kinexplore', measured "
                             "in the same turns")
    parser.add_argument("--pusht-python", dest="pusht_python", required=False)
    parser.add_argument("--worker", metavar="ID", help=argparse.SUPPRESS)
    parser.add_argument("--profile", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:  # one measurement, printed as JSON (see rates_in_process)
        print(json.dumps(env_rates(args.worker, args.steps, args.seed, args.profile)))
        return
    if not args.pusht_python:
        parser.error("--pusht-python is required")
    ids = args.env or list(ENV_IDS)
    load_start = os.getloadavg()
    versions = {"after": None, **({"before": args.before} if args.before else {})}
    turns: dict[str, list[dict[str, float]]] = {PUSHT: []}
    profiles: dict[str, list[dict[str, float]]] = {}
    for _ in range(args.repeats):
        turns[PUSHT].append(pusht_rates(args.pusht_python, args.steps, args.seed))
        for env_id in ids:
            for version, path in versions.items():
                key = f"{version}:{env_id}"
                turns.setdefault(key, []).append(
                    rates_in_process(env_id, args.steps, args.seed, path, profile=False))
                profiles.setdefault(key, []).append(
                    rates_in_process(env_id, args.steps, args.seed, path, profile=True))
    pusht = best(turns[PUSHT])
    source = stamp("gymnasium", "pymunk")
    record: dict = {**source, "steps": args.steps,
                    "repeats": args.repeats, "seed": args.seed,
                    "load_average_start_end": [load_start[0], os.getloadavg()[0]],
                    "pusht_steps_per_s": pusht, "envs": {}}
    if args.before:
        record["before"] = {"commit": subprocess.run(
            ["git", "-C", str(Path(args.before) / "kinexplore"), "rev-parse", "HEAD"],
            capture_output=True, text=True).stdout.strip() or "unknown", "envs": {}}
    head = (f"{'env':26s} {'steps/s':>8} {'CPU steps/s':>11} {'vs PushT (CPU)':>14} "
            f"{'(wall)':>7} {'identifier':>10} {'world':>6} {'pymunk':>6} "
            f"{'rare':>5} {'per sample free':>15} {'no identifier':>13} {'floor':>6}")
    lines = [head]
    for env_id in ids:
        r = best(turns[f"after:{env_id}"])
        steps = args.steps
        no_identifier = steps / (r["cpu_s"] - r["identifier_s"])
        per_sample_free = steps / (r["cpu_s"] - r["identifier_s"] + r["rare_events_s"])
        floor = steps / (r["cpu_s"] - r["identifier_s"] - r["world_s"] + r["pymunk_s"])
        row = {"steps_per_s": r["wall"], "cpu_steps_per_s": r["cpu"],
               "vs_pusht_cpu": r["cpu"] / pusht["cpu"], "vs_pusht_wall": r["wall"] / pusht["wall"],
               "ms_per_step": {k[:-2]: 1e3 * r[k] / steps
                               for k in ("cpu_s", "identifier_s", "rare_events_s", "world_s",
                                         "pymunk_s")},
               "per_sample_free_vs_pusht_cpu": per_sample_free / pusht["cpu"],
               "per_sample_free_speedup": per_sample_free / r["cpu"],
               "no_identifier_vs_pusht_cpu": no_identifier / pusht["cpu"],
               "floor_vs_pusht_cpu": floor / pusht["cpu"]}
        fastest = max(profiles[f"after:{env_id}"], key=lambda p: p["cpu"])
        row["profile_ms_per_step"] = profile_ms(fastest, steps)
        if args.before:
            was = best(turns[f"before:{env_id}"])
            record["before"]["envs"][env_id] = {
                "cpu_steps_per_s": was["cpu"], "vs_pusht_cpu": was["cpu"] / pusht["cpu"],
                "profile_ms_per_step": profile_ms(max(profiles[f"before:{env_id}"],
                                                      key=lambda p: p["cpu"]), steps)}
            row["speedup_over_before_cpu"] = r["cpu"] / was["cpu"]
        record["envs"][env_id] = row
        share = {k: r[k] / r["cpu_s"]
                 for k in ("identifier_s", "rare_events_s", "world_s", "pymunk_s")}
        lines.append(f"{env_id:26s} {r['wall']:8.0f} {r['cpu']:11.0f} "
                     f"{row['vs_pusht_cpu']:13.2f}x {row['vs_pusht_wall']:6.2f}x "
                     f"{share['identifier_s']:10.0%} {share['world_s']:6.0%} "
                     f"{share['pymunk_s']:6.0%} {share['rare_events_s']:5.0%} "
                     f"{row['per_sample_free_vs_pusht_cpu']:14.2f}x "
                     f"{row['no_identifier_vs_pusht_cpu']:12.2f}x "
                     f"{row['floor_vs_pusht_cpu']:5.2f}x")
    lines.append(f"{PUSHT + ' (state)':26s} {pusht['wall']:8.0f} {pusht['cpu']:11.0f}")
    lines += profile_table(record, ids)
    lines += [
        f"(random actions, {args.steps} steps per turn, best of {args.repeats} turns taken in "
        "turn with PushT; identifier, world, pymunk: shares of a step's CPU time in "
        "OnlineIdentifier.add, World.step and pymunk's Space.step inside it; rare: the "
        "identifier's rare events; per sample free: CPU rate with the identifier's time but its "
        "rare events taken out; no identifier: with all of it taken out; floor: also the "
        "world's step cut to pymunk's substeps; all against PushT's CPU rate)",
        f"load average (1 min) at the start and end: {record['load_average_start_end'][0]:.2f}, "
        f"{record['load_average_start_end'][1]:.2f} on {os.cpu_count()} CPUs",
        stamp_line(source)]
    print("\n".join(lines))
    if args.out:
        record["table"] = lines
        Path(args.out).write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
