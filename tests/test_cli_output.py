"""What the command line writes where: no progress bar in a log (stderr not a terminal)."""

from __future__ import annotations

import subprocess
import sys


def test_no_progress_bar_when_stderr_is_not_a_terminal(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "kinexplore.cli", "evaluate", "--agent",
                           "random", "--env", "kinexplore/Scissors-v0", "--episodes", "3",
                           "--workers", "1"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "\r" not in proc.stderr and "evaluate:" not in proc.stderr  # tqdm's label
    assert proc.stdout.startswith("agent ")  # the table, not a bar's last line
