"""Start-up: the commands that need no environment load neither Gymnasium nor the physics, and
the environments are still registered for every user of Gymnasium."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from kinexplore.cli import main

from conftest import sample_chain

HEAVY = ("gymnasium", "pymunk")
UNUSED_BY_IDENTIFY = ("scipy", "matplotlib", "torch")
"""Packages ``identify`` needs no more than the environments' (it fits with numpy alone)."""
OTHER_COMMANDS = ("kinexplore.cli.evaluate", "kinexplore.cli.listing", "kinexplore.cli.reproduce",
                  "kinexplore.cli.train", "kinexplore.cli.sweep",
                  "kinexplore.agents.training.train_config",
                  "kinexplore.agents.evaluation.parallel",
                  "kinexplore.baselines")
"""The other commands' code, which the command line loads only for the command that runs."""


def imported_modules(argv: list[str]) -> set[str]:
    """Every module the Python process ``argv`` imports (from ``-X importtime``'s report)."""
    proc = subprocess.run([sys.executable, "-X", "importtime", *argv], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    names = set()
    for line in proc.stderr.splitlines():
        if line.startswith("import time:") and line.count("|") == 2:
            names.add(line.rsplit("|", 1)[1].strip())
    assert "kinexplore" in names  # the report was read
    return names


def top_level(names: set[str]) -> set[str]:
    return {n.split(".")[0] for n in names}


@pytest.fixture
def rr_csv(tmp_path, rng):
    z, _ = sample_chain("RR", [0.2, 0.3, 0.2, 0.0, np.pi], 500, rng)
    path = tmp_path / "rr.csv"
    np.savetxt(path, z, delimiter=",", header="x,y,phi", comments="")
    return str(path)


def modules_after_command(args: list[str]) -> set[str]:
    """Every module in ``sys.modules`` after the command line ran ``args`` in a fresh process
    (the command modules that ``importlib`` loads by name are missing from ``-X importtime``'s
    report, so it cannot tell which commands were loaded)."""
    code = ("import json, sys\nfrom kinexplore.cli import main\ntry:\n"
            "    main(sys.argv[1:])\nfinally:\n"
            "    sys.stderr.write('\\n' + json.dumps(sorted(sys.modules)))\n")
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return set(json.loads(proc.stderr.splitlines()[-1]))


def test_identify_loads_neither_gymnasium_nor_pymunk(rr_csv):
    names = imported_modules(["-m", "kinexplore.cli", "identify", rr_csv, "--structure",
                              "RR", "--json"])
    assert not top_level(names) & {*HEAVY, *UNUSED_BY_IDENTIFY}
    assert "kinexplore.identification.online.kernels" not in names  # the online filter's C


def test_identify_loads_no_other_command(rr_csv):
    names = modules_after_command(["identify", rr_csv, "--structure", "RR", "--json"])
    assert "kinexplore.cli.identify" in names
    assert not names & set(OTHER_COMMANDS)


@pytest.mark.parametrize("args", [["--help"], ["--help", "identify"]])
def test_the_full_help_still_loads_every_command(args):
    # the check above can fail: the help that lists every command loads each one's code
    names = modules_after_command(args)
    assert set(OTHER_COMMANDS) <= names


def blas_threads_after_identify(csv: str, env: dict[str, str]) -> str | None:
    code = ("import os, sys\nfrom kinexplore.cli import main\nmain(sys.argv[1:])\n"
            "sys.stderr.write('\\n' + os.environ.get('OPENBLAS_NUM_THREADS', 'unset'))\n")
    proc = subprocess.run([sys.executable, "-c", code, "identify", csv, "--structure", "RR",
                           "--json"], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stderr.splitlines()[-1]


def test_identify_starts_numpy_with_one_blas_thread_unless_told(rr_csv):
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    assert blas_threads_after_identify(rr_csv, env) == "1"
    assert blas_threads_after_identify(rr_csv, {**env, "OPENBLAS_NUM_THREADS": "2"}) == "2"


def test_identify_leaves_a_process_with_numpy_loaded_as_it_is(rr_csv, monkeypatch, capsys):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    assert main(["identify", rr_csv, "--structure", "RR", "--json"]) == 0
    assert "OPENBLAS_NUM_THREADS" not in os.environ


def test_reproduce_loads_neither_gymnasium_nor_pymunk():
    names = imported_modules(["-m", "kinexplore.cli", "reproduce", "--json"])
    assert not top_level(names) & set(HEAVY)


def test_making_an_environment_does_load_them():
    # the checks above can fail: a process that makes an environment shows both
    names = imported_modules(["-c", "import kinexplore, gymnasium as gym; "
                              "gym.make('kinexplore/Scissors-v0').reset(seed=0)"])
    assert set(HEAVY) <= top_level(names)


@pytest.mark.parametrize("code", [
    # the README's order: kinexplore first, Gymnasium after
    "import kinexplore, sys; assert 'gymnasium' not in sys.modules; import gymnasium as gym",
    # Gymnasium first
    "import gymnasium as gym; import kinexplore",
    # a submodule of Gymnasium's first
    "import kinexplore; from gymnasium.envs.registration import registry; "
    "import gymnasium as gym",
    # Gymnasium's module:id form, nothing of ours imported before
    "import gymnasium as gym; gym.make('kinexplore:kinexplore/Glasses-v0')",
])
def test_environments_are_registered_whatever_the_import_order(code):
    check = ("; ids = ('kinexplore/Scissors-v0', 'kinexplore/Glasses-v0', "
             "'kinexplore/Linkage-v0'); assert all(i in gym.registry for i in ids); "
             "env = gym.make('kinexplore/Scissors-v0'); env.reset(seed=0); "
             "assert env.spec.max_episode_steps == 500")
    proc = subprocess.run([sys.executable, "-c", code + check], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_gymnasium_resources_still_load_through_the_hook():
    code = ("import kinexplore, importlib.resources, gymnasium; "
            "assert importlib.resources.files('gymnasium').joinpath('__init__.py').is_file(); "
            "assert gymnasium.__spec__.name == 'gymnasium'")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
