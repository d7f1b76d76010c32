"""The whole ``kinexplore identify`` command against scipy's sparse TRF solve, 50,000 RR samples.

Run: python benchmarks/bench_identify_cli.py [--samples 50000] [--repeats 5]

* the command: ``python -m kinexplore.cli identify DATA.csv --structure RR --json`` in a
  subprocess, wall time (process start, imports, CSV reading, fit, output);
* its start-up alone: ``python -m kinexplore.cli identify --help`` the same way, and the
  modules the command imports (it must load neither Gymnasium nor pymunk);
* the same command in a process that imports Gymnasium first, as ``import kinexplore`` did
  before the environments were registered on Gymnasium's import: what that costs;
* scipy: ``least_squares(method="trf", jac_sparsity=..., x_scale="jac")`` on the same residuals
  and the same blind starting point (the baseline of ``bench_method2_scaling.py``, imported
  from it), solve time only, in a process of its own that reads the same CSV: once with
  numpy's BLAS threads as they come and once with one, the quicker of the two counting
  (OpenBLAS's idle threads contend with the solve on a loaded 2-core machine);
* the floors under any command written with numpy: the interpreter alone (``python -c pass``),
  the interpreter importing numpy (as it comes, and with one BLAS thread, as ``identify``
  starts it), and that plus numpy's CSV parser reading the same file.  scipy's solve time over
  the quicker numpy import, and over that import and the parse, is the most any numpy command
  could gain on it, whatever its solver: below the goal, no numpy command can meet it.

The processes run with their byte code cached, as an installed package has it (in a
temporary ``PYTHONPYCACHEPREFIX``, filled by one round that is not timed); the command is also
timed in the environment the script was started in, which compiles kinexplore's source at each
start where ``PYTHONDONTWRITEBYTECODE`` is set.  They are timed in ``--repeats`` rounds, each
running every one of them once (so a change of the machine's load falls on all alike), best of
the rounds; all in one run; goal: >= 10x.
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
BLAS_THREADS = "OPENBLAS_NUM_THREADS"
"""The variable that sets how many threads numpy's OpenBLAS starts when numpy is imported."""
WATCHED = ("gymnasium", "pymunk", "scipy", "matplotlib", "torch")
"""Packages whose import would show in the command's start-up."""


def imported(argv: list[str]) -> list[str]:
    """The packages of ``WATCHED`` that the process ``argv`` imports."""
    proc = subprocess.run([sys.executable, "-X", "importtime", *argv], capture_output=True,
                          text=True, check=True)
    names = {line.rsplit("|", 1)[1].strip().split(".")[0]
             for line in proc.stderr.splitlines() if line.startswith("import time:")}
    return [name for name in WATCHED if name in names]


def scipy_solve(path: Path, env: dict[str, str]) -> float:
    """scipy's solve time on the poses in ``path``, in a process of its own with ``env``."""
    proc = subprocess.run([sys.executable, __file__, "--scipy-solve", str(path)], check=True,
                          capture_output=True, text=True, env=env)
    return float(proc.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=SAMPLES)
    parser.add_argument("--repeats", type=int, default=5, help="rounds of the processes (best of)")
    parser.add_argument("--scipy-solve", metavar="CSV", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.scipy_solve:
        print(scipy_trf(np.loadtxt(args.scipy_solve, delimiter=",", skiprows=1))[1])
        return
    if args.samples < 10 or args.repeats < 1:
        parser.error("--samples must be at least 10 and --repeats positive")
    z, _ = glasses_samples(args.samples, np.random.default_rng(0))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rr.csv"
        np.savetxt(path, z, delimiter=",", header="x,y,phi", comments="")
        cached = {k: v for k, v in os.environ.items()
                  if k not in ("PYTHONDONTWRITEBYTECODE", BLAS_THREADS)}
        cached["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "pycache")
        serial = {**cached, BLAS_THREADS: "1"}
        cli = [sys.executable, "-m", "kinexplore.cli", "identify"]
        command = [*cli, str(path), "--structure", "RR", "--json"]
        processes: dict[str, tuple[list[str], dict[str, str] | None]] = {
            "command": (command, cached),
            "startup": ([*cli, "--help"], cached),
            "with_gymnasium": ([sys.executable, "-c", "import sys, runpy, gymnasium; "
                                f"sys.argv[1:] = {command[3:]!r}; runpy.run_module("
                                "'kinexplore.cli', run_name='__main__')"], cached),
            "command_inherited_env": (command, None),
            "python": ([sys.executable, "-c", "pass"], cached),
            "numpy": ([sys.executable, "-c", "import numpy"], cached),
            "numpy_serial": ([sys.executable, "-c", "import numpy"], serial),
            "numpy_csv": ([sys.executable, "-c", "import sys, numpy; numpy.loadtxt(sys.argv[1], "
                           "delimiter=',', skiprows=1)", str(path)], serial),
        }
        solves = {"scipy": cached, "scipy_serial": serial}
        for argv, env in processes.values():  # fills the byte-code cache
            timed(argv, env)
        load = os.getloadavg()[0]
        best = dict.fromkeys([*processes, *solves], float("inf"))
        for _ in range(args.repeats):
            for name, (argv, env) in processes.items():
                best[name] = min(best[name], timed(argv, env))
            for name, env in solves.items():
                best[name] = min(best[name], scipy_solve(path, env))
        loaded = imported(command[1:])
    t_cmd = best["command"]
    t_scipy = min(best["scipy"], best["scipy_serial"])
    t_numpy = min(best["numpy"], best["numpy_serial"])
    bound, bound_csv = t_scipy / t_numpy, t_scipy / best["numpy_csv"]
    record = {"stamp": stamp("gymnasium", "pymunk"), "load_average_1min_at_start": load,
              "samples": args.samples, "repeats": args.repeats, "command_s": t_cmd,
              "command_startup_s": best["startup"],
              "command_with_gymnasium_s": best["with_gymnasium"],
              "command_inherited_env_s": best["command_inherited_env"],
              "inherited_PYTHONDONTWRITEBYTECODE": os.environ.get("PYTHONDONTWRITEBYTECODE"),
              "python_alone_s": best["python"], "python_import_numpy_s": best["numpy"],
              "python_import_numpy_one_blas_thread_s": best["numpy_serial"],
              "python_import_numpy_read_csv_s": best["numpy_csv"],
              "scipy_trf_solve_s": t_scipy, "scipy_trf_solve_default_blas_s": best["scipy"],
              "scipy_trf_solve_one_blas_thread_s": best["scipy_serial"],
              "speedup": t_scipy / t_cmd, "speedup_bound_numpy_import": bound,
              "speedup_bound_numpy_import_read_csv": bound_csv, "goal": GOAL,
              "goal_within_the_floors": bound_csv >= GOAL, "command_imports": loaded}

    def row(what: str, seconds: float, note: str = "") -> str:
        return f"  {what:<46} {seconds:7.3f} s{note}"

    verdict = "rule out" if bound_csv < GOAL else "do not rule out"
    text = "\n".join([
        f"`kinexplore identify` ({args.samples:,} RR samples, --structure RR --json) vs scipy "
        f"least_squares TRF + jac_sparsity, one run",
        stamp_line(record["stamp"]),
        f"load average (1 min) at start: {load:.2f}",
        f"byte code cached, best of {args.repeats} rounds (each round runs each once):",
        row("whole command", t_cmd,
            f" (start-up alone, `identify --help`: {best['startup']:.3f} s)"),
        row("the same with Gymnasium imported first", best["with_gymnasium"]),
        row("the same in the inherited environment", best["command_inherited_env"],
            f" (PYTHONDONTWRITEBYTECODE={os.environ.get('PYTHONDONTWRITEBYTECODE', 'unset')})"),
        row("`python -c pass`", best["python"]),
        row("`python -c 'import numpy'`", best["numpy"]),
        row("the same, one BLAS thread", best["numpy_serial"]),
        row("the same + numpy.loadtxt of the CSV", best["numpy_csv"]),
        row("scipy TRF solve alone", best["scipy"], " (numpy's BLAS threads as they come)"),
        row("the same, one BLAS thread", best["scipy_serial"]),
        f"  speed-up over the quicker scipy solve {t_scipy / t_cmd:.1f}x (goal {GOAL:.0f}x)",
        f"  the most any numpy command could reach, scipy's solve over the quicker `import "
        f"numpy`: {bound:.1f}x; over that import and parsing the CSV with numpy: "
        f"{bound_csv:.1f}x (these floors {verdict} {GOAL:.0f}x)",
        f"  of {', '.join(WATCHED)} the command imports: {', '.join(loaded) or 'none'}",
    ])
    save("identify_cli", record, text)


if __name__ == "__main__":
    main()
