"""Files a user expects (licence, citation, changelog, project URLs, --version) and a
``kinexplore evaluate`` that rejects bad inputs with one line before any episode runs."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import kinexplore
from kinexplore.agents.evaluation import harness
from kinexplore.cli import evaluate as cmd_evaluate
from kinexplore.cli import main

from conftest import one_line_error

ROOT = Path(__file__).resolve().parents[1]
REPOSITORY = "https://github.com/kinexplore/kinexplore"


def pyproject() -> dict:
    tomllib = pytest.importorskip("tomllib")
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_licence_is_mit_and_matches_the_metadata():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert re.search(r"Copyright \(c\) \d{4} the kinexplore developers", text)
    assert pyproject()["project"]["license"] == {"text": "MIT"}
    assert "License :: OSI Approved :: MIT License" in pyproject()["project"]["classifiers"]


def test_citation_names_the_package_and_the_1989_report():
    text = (ROOT / "CITATION.cff").read_text()
    assert re.search(r"^cff-version: 1\.2\.0$", text, re.M)
    assert re.search(rf"^version: {re.escape(kinexplore.__version__)}$", text, re.M)
    assert f'repository-code: "{REPOSITORY}"' in text
    for needed in ("Exploration of Unknown Mechanical Assemblies Through Manipulation",
                   "MS-CIS-89-74", "University of Pennsylvania", "year: 1989",
                   "family-names: Kumar", "family-names: Yun", "family-names: Bajcsy"):
        assert needed in text, needed
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load(text)
    (paper,) = cff["references"]
    assert paper["type"] == "report" and paper["number"] == "MS-CIS-89-74"
    assert [a["family-names"] for a in paper["authors"]] == ["Kumar", "Yun", "Bajcsy"]


def test_changelog_has_an_unreleased_section():
    text = (ROOT / "CHANGELOG.md").read_text()
    assert text.startswith("# Changelog")
    assert "\n## Unreleased\n" in text


def test_project_urls_point_at_the_repository():
    project = pyproject()["project"]
    urls = project["urls"]
    assert set(urls) == {"Homepage", "Documentation", "Source", "Issues", "Changelog"}
    assert all(url.startswith(REPOSITORY) for url in urls.values())
    assert urls["Documentation"].endswith("/docs")
    assert urls["Changelog"].endswith("/CHANGELOG.md")
    assert any(c.startswith("Programming Language :: Python :: 3.") for c in project["classifiers"])


def test_version_has_one_source():
    data = pyproject()
    assert "version" not in data["project"] and "version" in data["project"]["dynamic"]
    assert data["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "kinexplore.__version__"}


def test_version_flag_prints_the_package_version():
    proc = subprocess.run([sys.executable, "-m", "kinexplore.cli", "--version"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"kinexplore {kinexplore.__version__}"


@pytest.fixture
def no_episodes(monkeypatch):
    """Fail the test if any episode is played."""

    def refuse(*args, **kwargs):
        raise AssertionError("an episode ran before the input was checked")

    monkeypatch.setattr(harness, "run_episode", refuse)
    monkeypatch.setattr(harness, "evaluate", refuse)


def one_line_exit_2(capsys, argv: list[str]) -> str:
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.out == ""
    return one_line_error(captured)


def test_unwritable_out_fails_before_any_episode(tmp_path, capsys, no_episodes):
    blocker = tmp_path / "afile"
    blocker.write_text("a file where a folder would have to be")
    line = one_line_exit_2(capsys, ["evaluate", "--episodes", "1", "--out",
                                    str(blocker / "out")])
    assert "--out" in line and "cannot be written" in line
    line = one_line_exit_2(capsys, ["evaluate", "--episodes", "1", "--out", str(blocker)])
    assert "cannot be written" in line


def test_writable_out_is_created_and_left_clean(tmp_path):
    out = tmp_path / "new" / "deep"
    from kinexplore.agents.records import writable_folder

    assert writable_folder(out) == out
    assert out.is_dir() and list(out.iterdir()) == []  # the probe is gone


def write_zip(path: Path, members: dict[str, str]) -> str:
    with zipfile.ZipFile(path, "w") as archive:
        for name, text in members.items():
            archive.writestr(name, text)
    return str(path)


def bad_model(tmp_path: Path, kind: str) -> str:
    folder = tmp_path / kind
    folder.mkdir()
    if kind == "missing":
        return str(folder / "model.zip")
    if kind == "corrupt":
        path = folder / "model.zip"
        path.write_bytes(b"PK\x03\x04 this is not a whole zip file")
        return str(path)
    if kind == "foreign_zip":  # a zip, but not one stable-baselines3 wrote
        return write_zip(folder / "model.zip", {"readme.txt": "hello"})
    if kind == "no_config":  # an SB3-shaped zip with no config.json beside it (rl-zoo3's)
        return write_zip(folder / "model.zip", {"data": "{}"})
    if kind == "bad_config":
        (folder / "config.json").write_text("{not json")
        return write_zip(folder / "model.zip", {"data": "{}"})
    if kind == "unloadable":  # config and zip present, but the zip holds no model
        (folder / "config.json").write_text(json.dumps(
            {"algo": "ppo", "observation": {"n_candidates": 6, "max_effort": 1.0}}))
        return write_zip(folder / "model.zip", {"data": "{}"})
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["missing", "corrupt", "foreign_zip", "no_config",
                                  "bad_config", "unloadable"])
def test_every_bad_model_file_is_one_line_and_exit_2(tmp_path, capsys, no_episodes, kind):
    pytest.importorskip("stable_baselines3")
    path = bad_model(tmp_path, kind)
    line = one_line_exit_2(capsys, ["evaluate", "--agent", path, "--episodes", "1"])
    assert path in line


def test_bad_model_files_raise_value_errors_in_the_library(tmp_path):
    pytest.importorskip("stable_baselines3")
    from kinexplore.agents.policies import ModelFileError, learned_agent_factory

    assert issubclass(ModelFileError, ValueError)
    for kind in ("missing", "corrupt", "no_config", "unloadable"):
        with pytest.raises(ValueError):
            learned_agent_factory(bad_model(tmp_path, kind))


def test_evaluate_help_lists_the_scripted_agents_and_environments(capsys):
    from kinexplore.baselines.agents import SCRIPTED_AGENTS
    from kinexplore.envs.registration import ENV_IDS, TIER_IDS

    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    for name in (*SCRIPTED_AGENTS, *ENV_IDS, *TIER_IDS):
        assert name in text.replace("- ", "-"), name
    assert cmd_evaluate.resolve_envs(None) == list(ENV_IDS)  # the tiers on request only
    assert cmd_evaluate.resolve_envs(list(TIER_IDS)) == list(TIER_IDS)


@pytest.mark.parametrize("text, needle", [("{nope", "not valid JSON"),
                                          ("[1, 2]", "must be a JSON object"),
                                          ('"damage_force"', "must be a JSON object"),
                                          ('{"no_such_option": 1}', "no_such_option"),
                                          ('{"flat": true}', "Dict spaces")])
def test_bad_env_kwargs_are_one_line_and_exit_2(capsys, no_episodes, text, needle):
    line = one_line_exit_2(capsys, ["evaluate", "--env", "kinexplore/Scissors-v0",
                                    "--env-kwargs", text])
    assert "--env-kwargs" in line and needle in line


def test_env_kwargs_reach_every_episode(capsys):
    kwargs = {"damage_force": 120.0, "max_episode_steps": 5}
    assert cmd_evaluate.parse_env_kwargs(json.dumps(kwargs), ["kinexplore/Scissors-v0"]) \
        == kwargs
    code = main(["evaluate", "--agent", "random", "--env", "kinexplore/Scissors-v0",
                 "--episodes", "2", "--env-kwargs", json.dumps(kwargs), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    steps = [e["steps"] for e in json.loads(captured.out)["episodes"]]
    assert len(steps) == 2 and all(0 < s <= 5 for s in steps)  # the time limit was applied


def test_results_are_printed_before_a_failing_write(tmp_path, monkeypatch, capsys):
    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cmd_evaluate, "write_outputs", disk_full)
    code = main(["evaluate", "--agent", "random", "--env", "kinexplore/Scissors-v0",
                 "--episodes", "1", "--env-kwargs", '{"max_episode_steps": 5}', "--json",
                 "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert code == 2
    assert len(json.loads(captured.out)["episodes"]) == 1  # the run is not lost
    assert "No space left on device" in one_line_error(captured)
