"""The whole ``kinexplore identify`` command against scipy's sparse TRF solve, 50,000 RR samples.

Run: python benchmarks/bench_identify_cli.py [--samples 50000] [--repeats 5]

* the command: ``python -m kinexplore.agents.cli identify DATA.csv --structure RR --json`` in a
  subprocess, wall time (process start, imports, CSV reading, fit, output);
* its start-up alone: ``python -m kinexplore.agents.cli identify --help`` the same way, and the
  modules the command imports (it must load neither Gymnasium nor pymunk);
* the same command in a process that imports Gymnasium first, as ``import kinexplore`` did
  before the environments were registered on Gymnasium's import: what that costs;
* scipy: ``least_squares(method="trf", jac_sparsity=..., x_scale="jac")`` on the same residuals
  and the same blind starting point, in this process (the baseline of
  ``bench_method2_scaling.py``, imported from it), solve time only.

Best of ``--repeats`` for the command and of 3 for scipy, all in one run; goal: >= 10x.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_method2_scaling import scipy_trf, timed  # noqa: E402
from common import glasses_samples, save, stamp, stamp_line  # noqa: E402

SAMPLES = 50_000
GOAL = 10.0
"""Speed-up of the whole command over scipy's solve that issue 14 asks for."""
SCIPY_REPEATS = 3
WATCHED = ("gymnasium", "pymunk", "scipy", "matplotlib", "torch")
"""Packages whose import would show in the command's start-up."""


def imported(argv: list[str]) -> list[str]:
    """The packages of ``WATCHED`` that the process ``argv`` imports."""
    proc = subprocess.run([sys.executable, "-X", "importtime", *argv], capture_output=True,
                          text=True, check=True)
    names = {line.rsplit("|", 1)[1].strip().split(".")[0]
             for line in proc.stderr.splitlines() if line.startswith("import time:")}
    return [name for name in WATCHED if name in names]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=SAMPLES)
    parser.add_argument("--repeats", type=int, default=5, help="runs of the command (best of)")
    args = parser.parse_args()
    if args.samples < 10 or args.repeats < 1:
        parser.error("--samples must be at least 10 and --repeats positive")
    z, _ = glasses_samples(args.samples, np.random.default_rng(0))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rr.csv"
        np.savetxt(path, z, delimiter=",", header="x,y,phi", comments="")
        cli = [sys.executable, "-m", "kinexplore.agents.cli", "identify"]
        command = [*cli, str(path), "--structure", "RR", "--json"]
        load = os.getloadavg()[0]
        t_cmd = min(timed(command) for _ in range(args.repeats))
        t_start = min(timed([*cli, "--help"]) for _ in range(args.repeats))
        with_gym = [sys.executable, "-c", "import sys, runpy, gymnasium; sys.argv[1:] = "
                    f"{command[3:]!r}; runpy.run_module('kinexplore.agents.cli', "
                    "run_name='__main__')"]
        t_gym = min(timed(with_gym) for _ in range(args.repeats))
        loaded = imported(command[1:])
    t_scipy = min(scipy_trf(z)[1] for _ in range(SCIPY_REPEATS))
    record = {"stamp": stamp("gymnasium", "pymunk"), "load_average_1min_at_start": load,
              "samples": args.samples, "command_s": t_cmd, "command_startup_s": t_start,
              "command_with_gymnasium_s": t_gym,
              "scipy_trf_solve_s": t_scipy, "speedup": t_scipy / t_cmd, "goal": GOAL,
              "command_imports": loaded}
    text = "\n".join([
        f"`kinexplore identify` ({args.samples:,} RR samples, --structure RR --json) vs scipy "
        f"least_squares TRF + jac_sparsity, one run",
        stamp_line(record["stamp"]),
        f"load average (1 min) at start: {load:.2f}",
        f"  {'whole command, best of ' + str(args.repeats):<42} {t_cmd:7.3f} s "
        f"(start-up alone, `identify --help`: {t_start:.3f} s)",
        f"  {'the same with Gymnasium imported first':<42} {t_gym:7.3f} s",
        f"  {'scipy TRF solve alone, best of ' + str(SCIPY_REPEATS):<42} {t_scipy:7.3f} s",
        f"  speed-up {t_scipy / t_cmd:.1f}x (goal {GOAL:.0f}x)",
        f"  of {', '.join(WATCHED)} the command imports: {', '.join(loaded) or 'none'}",
    ])
    save("identify_cli", record, text)


if __name__ == "__main__":
    main()
