"""The project's own promises: the README's commands, the CI script, the layout."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```bash\n(.+?)\n```", text)


def test_readme_opens_with_the_two_setup_commands():
    main_job, tests = readme_commands()[:2]
    assert "kinexplore evaluate" in main_job and main_job.startswith("python3 -m venv")
    assert "pytest" in tests and "torch==2.13.0" in tests
    # every extra's tests run, at the pinned versions
    extras = re.search(r'pip install -c constraints\.txt -e "\.\[(.+?)\]"', tests).group(1)
    assert {"render", "train", "distributed", "test"} <= set(extras.split(","))


def test_ci_runs_the_readme_test_command_verbatim():
    tests = readme_commands()[1]
    proc = subprocess.run(["bash", str(ROOT / ".ci" / "run"), "--print-command"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.rstrip("\n") == tests
    ci = (ROOT / ".ci" / "run").read_text()
    assert "status" in ci and "-eq 5" in ci


def test_core_imports_without_torch_or_pygame():
    code = ("import sys, kinexplore, kinexplore.identification, kinexplore.envs, "
            "kinexplore.baselines.agents, kinexplore.cli; "
            "import gymnasium as gym; gym.make('kinexplore/Scissors-v0').reset(seed=0); "
            "bad = [m for m in ('torch', 'pygame', 'stable_baselines3') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_identification_imports_nothing_of_ours_upstream():
    for path in (ROOT / "identification").glob("*.py"):
        text = path.read_text()
        for upper in ("envs", "baselines", "agents"):
            assert f"from ..{upper}" not in text and f"kinexplore.{upper}" not in text, path


def test_the_shared_constants_import_nothing_of_ours():
    text = (ROOT / "constants.py").read_text()
    assert "from ." not in text and "import kinexplore" not in text


def test_generic_names_are_not_top_level_packages():
    text = (ROOT / "pyproject.toml").read_text()
    packages = re.search(r"packages = \[(.*?)\]", text, re.S).group(1)
    names = re.findall(r'"([^"]+)"', packages)
    assert names and all(n == "kinexplore" or n.startswith("kinexplore.") for n in names)
    assert not (ROOT / "tests" / "__init__.py").exists()


def test_every_subpackage_is_installed():
    # an installed (not editable) copy has only the packages listed in pyproject.toml
    text = (ROOT / "pyproject.toml").read_text()
    listed = set(re.findall(r'"([^"]+)"', re.search(r"packages = \[(.*?)\]", text, re.S)[1]))
    found = {".".join(("kinexplore", *p.parent.relative_to(ROOT).parts))
             for p in ROOT.rglob("__init__.py")
             if not {"tests", "build", ".venv", "site"} & set(p.relative_to(ROOT).parts)}
    assert found == listed


def test_ruff_is_clean():
    import shutil

    import pytest

    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        pytest.skip("ruff is not installed (the test extra brings it)")
    proc = subprocess.run([ruff, "check", str(ROOT)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout


def test_root_init_imports_without_a_parent_package():
    # pytest imports the checkout's root __init__.py on its own when the checkout's folder is
    # not a valid module name (say kinexplore-main); that must not fail
    import importlib.util

    spec = importlib.util.spec_from_file_location("__init__", ROOT / "__init__.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.__version__
