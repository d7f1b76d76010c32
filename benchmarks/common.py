"""Helpers shared by the benchmark scripts (not installed)."""

from __future__ import annotations

import functools
import json
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"

GLASSES = np.array([0.2, 0.3, 0.2, 0.0, np.pi])
SCISSORS = np.array([0.25, 0.25, 0.0, np.pi])


def glasses_samples(n: int, rng: np.random.Generator, noise: float = 1e-3):
    """Poses of Example 2's glasses moved through random joint values, with noise."""
    from kinexplore.identification import chain_model

    q = rng.uniform(-1.2, 1.2, (n, 2))
    z = chain_model("RR").predict(GLASSES, q)
    return z + rng.normal(0.0, noise, z.shape), q


class CallTimer:
    """Time summed over every call of a patched function (:func:`time_calls`), in ``seconds``."""

    def __init__(self) -> None:
        self.seconds = 0.0


def time_calls(owner: Any, name: str,
               clock: Callable[[], float] = time.process_time) -> CallTimer:
    """Patch ``owner.name`` (a method of a class or of one object) so that the ``clock`` time of
    every call from now on is summed in the returned timer (CPU time by default)."""
    inner = getattr(owner, name)
    timer = CallTimer()

    @functools.wraps(inner)
    def timed(*args: Any, **kwargs: Any) -> Any:
        start = clock()
        try:
            return inner(*args, **kwargs)
        finally:
            timer.seconds += clock() - start

    setattr(owner, name, timed)
    return timer


def time_identifier(env: Any) -> CallTimer:
    """Time the online identifier's updates of ``env`` (a made environment) from now on."""
    return time_calls(env.unwrapped.identifier, "add")


def seed_split(seeds: Any) -> str:
    """Which split episode ``seeds`` (an iterable of ints) belong to: ``"development"`` (every
    seed below :data:`~kinexplore.constants.TEST_SEEDS_FROM`), ``"test"`` (every seed from it)
    or ``"mixed"``."""
    from kinexplore.constants import TEST_SEEDS_FROM

    test = {int(s) >= TEST_SEEDS_FROM for s in seeds}
    if not test:
        raise ValueError("no seeds")
    return "mixed" if len(test) == 2 else "test" if test == {True} else "development"


def machine() -> dict:
    import scipy

    return {"python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "machine": platform.machine(),
            "cpus": __import__("os").cpu_count()}


RECORD_PATHS = (":(exclude)benchmarks/results", ":(exclude)docs/images")
"""What the benchmarks write, left out of the uncommitted-changes check: a script that rewrites
a committed record or figure leaves the code it measures as it was, so the records taken after
it in one run are of the commit still."""


def stamp(*packages: str) -> dict:
    """Where a record comes from: the commit (and whether the tree had changes), the UTC date,
    and :func:`machine` with the versions of ``packages`` added."""
    import subprocess
    from datetime import datetime, timezone
    from importlib.metadata import PackageNotFoundError, version

    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        proc = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True)
        return proc.stdout.strip() if proc.returncode == 0 else "unknown"

    versions = {}
    for name in packages:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return {"commit": git("rev-parse", "HEAD"), "uncommitted_changes": bool(git(
            "status", "--porcelain", "--untracked-files=no", "--", ".", *RECORD_PATHS)),
            "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            **machine(), **versions}


def short_commit() -> str:
    """The commit of :func:`stamp`, short, with ``+changes`` when the tree had changes."""
    record = stamp()
    return record["commit"][:7] + ("+changes" if record["uncommitted_changes"] else "")


def stamp_line(record: dict) -> str:
    """One line of text for a :func:`stamp` (with the seeds' ``split`` where it names one)."""
    dirty = " (with uncommitted changes)" if record["uncommitted_changes"] else ""
    versions = ", ".join(f"{k} {v}" for k, v in record.items()
                         if k not in ("commit", "uncommitted_changes", "date_utc", "machine",
                                      "cpus", "split"))
    split = f"; {record['split']} seeds" if "split" in record else ""
    return (f"commit {record['commit'][:12]}{dirty}, {record['date_utc']}, "
            f"{record['cpus']} CPUs ({record['machine']}); {versions}{split}")


def save(name: str, payload: dict, text: str) -> None:
    """Write the record ``name`` (results/<name>.json and .txt); a payload without its own
    ``stamp`` gets :func:`stamp`'s, and its text the stamp's line."""
    if "stamp" not in payload:
        payload = {"stamp": stamp(), **payload}
        text = stamp_line(payload["stamp"]) + "\n" + text
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(payload, indent=2) + "\n")
    (RESULTS / f"{name}.txt").write_text(text + "\n")
    print(text)
