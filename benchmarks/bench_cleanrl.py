"""CleanRL's continuous-action PPO on a flat kinexplore id, with nothing changed in it but an
``import kinexplore`` and the id.

Run: python benchmarks/bench_cleanrl.py PATH/ppo_continuous_action.py [--env-id ID]
     [--total-timesteps 4096] [--peer Pendulum-v1] [--source TEXT]

CleanRL's script is not part of this repository: pass the path of its Gymnasium 1.x version of
``cleanrl/ppo_continuous_action.py`` (the one that builds ``gym.vector.SyncVectorEnv`` with
``autoreset_mode=gym.vector.AutoresetMode.SAME_STEP``; it needs ``tyro`` and ``tensorboard``),
and say where it came from with ``--source``.  The script runs unchanged in a process of its own,
in a fresh temporary folder (it writes ``runs/`` there):

    python -c "import kinexplore; import runpy; runpy.run_path(PATH, run_name='__main__')" \\
        --env-id kinexplore/LinkageFlat-v0 --total-timesteps 4096

so the two changes are the import (the ``-c`` line) and the id (``--env-id``); the step count is
the script's own flag.  The peer is the same script on a Gymnasium environment (``--peer``,
Pendulum-v1 by default, run without the import) for the same steps in the same run: its
steps per second are what kinexplore's are a ratio of.  The record (stdout tail, the SPS the
script prints, wall time, the script's SHA-256, the commit) goes to
``benchmarks/results/cleanrl/``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import RESULTS, stamp, stamp_line

OUT = RESULTS / "cleanrl"
RUNNER = "import runpy, sys; runpy.run_path(sys.argv.pop(1), run_name='__main__')"
"""Runs the script given as the first argument as ``__main__``, its flags after it."""
IMPORT = "import kinexplore; "
"""The one line added in front of the script (the other change is ``--env-id``)."""
SPS = re.compile(r"^SPS: (\d+)$", re.MULTILINE)
"""The line CleanRL's PPO prints after every iteration."""
TAIL_LINES = 30


def scrub(text: str, script: Path, folder: str) -> str:
    """``text`` without this machine's paths (the script's folder, the run's folder, the
    Python installation), which the record must not hold."""
    for path, name in ((str(script.parent), "SCRIPT_DIR"), (folder, "RUN_DIR"),
                       (sys.prefix, "PYTHON_PREFIX"), (sys.base_prefix, "PYTHON_PREFIX")):
        text = text.replace(path, name)
    return text


def run(script: Path, env_id: str, steps: int, with_import: bool) -> dict:
    """One run of the script in a fresh folder: command, exit code, wall time, SPS, tail."""
    cmd = [sys.executable, "-c", (IMPORT if with_import else "") + RUNNER, str(script),
           "--env-id", env_id, "--total-timesteps", str(steps)]
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - start
        out = scrub(proc.stdout + proc.stderr, script, folder)
    sps = [int(s) for s in SPS.findall(proc.stdout)]
    command = ["python", *cmd[1:3], f"SCRIPT_DIR/{script.name}", *cmd[4:]]
    return {"env_id": env_id, "command": command, "returncode": proc.returncode,
            "wall_s": round(wall, 2), "sps": sps, "final_sps": sps[-1] if sps else None,
            "tail": out.splitlines()[-TAIL_LINES:]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("script", type=Path, help="CleanRL's ppo_continuous_action.py "
                        "(Gymnasium 1.x version)")
    parser.add_argument("--env-id", default="kinexplore/LinkageFlat-v0")
    parser.add_argument("--total-timesteps", type=int, default=4096)
    parser.add_argument("--peer", default="Pendulum-v1",
                        help="a Gymnasium environment the same script runs on for comparison")
    parser.add_argument("--source", default="", help="where the script came from (recorded)")
    args = parser.parse_args()
    script = args.script.resolve()
    if not script.is_file():
        parser.error(f"no such file: {script}")
    ours = run(script, args.env_id, args.total_timesteps, with_import=True)
    peer = run(script, args.peer, args.total_timesteps, with_import=False)
    ratio = (ours["final_sps"] / peer["final_sps"]
             if ours["final_sps"] and peer["final_sps"] else None)
    record = {"stamp": stamp("gymnasium", "torch", "tyro"), "script": script.name,
              "script_sha256": hashlib.sha256(script.read_bytes()).hexdigest(),
              "source": args.source, "total_timesteps": args.total_timesteps,
              "kinexplore": ours, "peer": peer, "sps_ratio_to_peer": ratio}
    OUT.mkdir(parents=True, exist_ok=True)
    name = args.env_id.split("/")[-1]
    (OUT / f"ppo_continuous_action_{name}.json").write_text(json.dumps(record, indent=2) + "\n")
    source = args.source or "source not given"
    lines = [f"CleanRL {script.name} (sha256 {record['script_sha256'][:12]}; {source})",
             f"{stamp_line(record['stamp'])}", ""]
    for r in (ours, peer):
        lines.append(f"{r['env_id']}: exit {r['returncode']}, {args.total_timesteps} steps in "
                     f"{r['wall_s']:.1f} s wall, SPS per iteration {r['sps']}")
    if ratio is not None:
        lines.append(f"kinexplore's final SPS / {args.peer}'s: {ratio:.3f}")
    lines += ["", f"stdout/stderr tail of the {args.env_id} run:", *ours["tail"]]
    text = "\n".join(lines)
    (OUT / f"ppo_continuous_action_{name}.txt").write_text(text + "\n")
    print(text)
    return 0 if ours["returncode"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
