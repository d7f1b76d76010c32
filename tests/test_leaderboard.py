"""The leaderboard: a submission made from evaluate's results passes its verification by
replay, one with an episode's outcome flipped fails it naming the episode, the table ranks the
verified ones only, and the committed entries (the shipped agents and the oracle) are
verified and render the docs' page."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import pytest

from kinexplore.agents.evaluation.isolated import stop_children
from kinexplore.agents.evaluation.leaderboard import leaderboard, markdown_leaderboard
from kinexplore.agents.evaluation.submission import read_submission, read_submissions
from kinexplore.agents.records import UserError
from kinexplore.cli import main
from kinexplore.constants import TEST_SEEDS_FROM

ROOT = Path(__file__).resolve().parents[1]
AGENT = "kinexplore.baselines.random_agent:RandomAgent"
"""A shipped class named by entry point: it plays in its own process, as a user's would."""
EPISODES = 3


@pytest.fixture(scope="module")
def genuine(tmp_path_factory) -> Path:
    runs = tmp_path_factory.mktemp("runs")
    assert main(["evaluate", "--agent", AGENT, "--env", "kinexplore/Scissors-v0", "--episodes",
                 str(EPISODES), "--seed", str(TEST_SEEDS_FROM), "--out", str(runs / "ev"),
                 "--no-progress", "--json"]) == 0
    folder = runs / "submission"
    assert main(["leaderboard", "submit", str(runs / "ev" / "results.json"), "--agent", AGENT,
                 "--out", str(folder)]) == 0
    yield folder
    stop_children()


def copy_of(folder: Path, tmp_path: Path) -> Path:
    out = tmp_path / folder.name
    shutil.copytree(folder, out)
    (out / "verification.json").unlink(missing_ok=True)
    return out


def test_a_genuine_submission_passes_and_is_ranked(genuine, tmp_path, capsys):
    folder = copy_of(genuine, tmp_path)
    submission = read_submission(folder)
    assert submission.name == "RandomAgent" and len(submission.episodes) == EPISODES
    assert submission.stamp["kinexplore"] and len(submission.sha256) == 64
    capsys.readouterr()
    assert main(["leaderboard", "verify", str(folder), "--sample", str(EPISODES)]) == 0
    out = capsys.readouterr().out
    assert out.count("ok   kinexplore/Scissors-v0 seed") == EPISODES and "passed" in out
    assert main(["leaderboard", "table", str(folder), "--json"]) == 0
    board = json.loads(capsys.readouterr().out)
    (row,) = board["envs"]["kinexplore/Scissors-v0"]
    assert row["agent"] == "RandomAgent" and row["rank"] == 1 and row["n"] == EPISODES
    assert board["excluded"] == []


def test_a_flipped_outcome_fails_verification_naming_the_episode(genuine, tmp_path, capsys):
    folder = copy_of(genuine, tmp_path)
    data = json.loads((folder / "episodes.json").read_text())
    flipped = data["episodes"][1]
    flipped["success"] = not flipped["success"]
    (folder / "episodes.json").write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["leaderboard", "verify", str(folder), "--sample", str(EPISODES)]) == 1
    out = capsys.readouterr().out
    name = f"kinexplore/Scissors-v0 seed {flipped['seed']}"
    assert f"FAIL {name}: success {flipped['success']!r} recorded, " \
           f"{not flipped['success']!r} replayed" in out, out
    assert out.count("FAIL ") == 1 and "RandomAgent: FAILED" in out
    board = leaderboard([read_submission(folder)])
    assert board["envs"] == {}
    assert board["excluded"][0]["reason"] == f"failed verification ({name})"


def test_records_changed_after_verification_are_left_out(genuine, tmp_path):
    folder = copy_of(genuine, tmp_path)
    assert main(["leaderboard", "verify", str(folder), "--sample", "1"]) == 0
    assert leaderboard([read_submission(folder)])["excluded"] == []
    data = json.loads((folder / "episodes.json").read_text())
    data["episodes"][0]["steps"] += 1  # after the verification, whichever it sampled
    (folder / "episodes.json").write_text(json.dumps(data))
    board = leaderboard([read_submission(folder)])
    assert board["excluded"][0]["reason"] == "its records changed after their verification"


def test_a_submission_is_on_the_test_split(genuine, tmp_path, capsys):
    data = json.loads((genuine / "episodes.json").read_text())
    for e in data["episodes"]:
        e["seed"] -= TEST_SEEDS_FROM
    results = tmp_path / "results.json"
    results.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["leaderboard", "submit", str(results), "--agent", AGENT, "--out",
                 str(tmp_path / "dev")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "development seeds" in err


def test_bad_folders_are_one_line_errors(genuine, tmp_path, capsys):
    assert main(["leaderboard", "verify", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "cannot be read" in err
    folder = copy_of(genuine, tmp_path)
    data = json.loads((folder / "submission.json").read_text())
    data["agent"]["spec"] = "../elsewhere/model.zip"
    (folder / "submission.json").write_text(json.dumps(data))
    with pytest.raises(UserError, match="inside the submission folder"):
        read_submission(folder)


def committed() -> list:
    board = ROOT / "leaderboard"
    return read_submissions([p for p in sorted(board.iterdir()) if p.is_dir()])


def test_the_shipped_agents_and_the_oracle_are_verified_entries():
    from kinexplore.agents.pretrained import PRETRAINED
    from kinexplore.baselines.agents import SCRIPTED_AGENTS

    board = leaderboard(committed())
    assert board["excluded"] == []
    linkage = board["envs"]["kinexplore/Linkage-v0"]
    names = {r["agent"] for r in linkage}
    assert {*SCRIPTED_AGENTS, *PRETRAINED, "oracle"} <= names
    (oracle,) = [r for r in linkage if r["privileged"]]
    assert oracle["agent"] == "oracle" and oracle["rank"] is None
    ranked = [r for r in linkage if not r["privileged"]]
    assert [r["rank"] for r in ranked] == list(range(1, len(ranked) + 1))
    steps = [r["median_steps_to_success"] for r in ranked]
    assert steps == sorted(steps)
    assert all(r["gap"] is None or r["gap"] >= 1.0 for r in ranked)  # the limit is a limit


def test_the_docs_hook_renders_the_committed_entries():
    pytest.importorskip("mkdocs")
    spec = importlib.util.spec_from_file_location(
        "docs_hook_leaderboard", ROOT / "docs" / "_hooks" / "leaderboard.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    page = hook.on_page_markdown("# Leaderboard\n\n<!-- leaderboard -->\n", None, None, None)
    assert "### kinexplore/Linkage-v0" in page and "| - | oracle * |" in page
    assert page.count("### kinexplore/") == 7
    assert markdown_leaderboard(leaderboard(committed())) in page


AGENT_MODULE = '''
from kinexplore.baselines.random_agent import RandomAgent


class Mine(RandomAgent):
    """Random exploration under another name, in a module no installed package holds."""
'''


def test_an_entry_point_brought_by_its_submission_is_found_there(tmp_path, monkeypatch,
                                                                 capsys):
    source = tmp_path / "src"
    source.mkdir()
    (source / "lb_test_agent.py").write_text(AGENT_MODULE)
    with monkeypatch.context() as patch:  # evaluate finds it on the search path it was given
        patch.syspath_prepend(str(source))
        assert main(["evaluate", "--agent", "lb_test_agent:Mine", "--env",
                     "kinexplore/Scissors-v0", "--episodes", "2", "--seed",
                     str(TEST_SEEDS_FROM), "--out", str(tmp_path / "ev"), "--json"]) == 0
        assert main(["leaderboard", "submit", str(tmp_path / "ev" / "results.json"),
                     "--agent", "lb_test_agent:Mine", "--path", str(source), "--out",
                     str(tmp_path / "sub")]) == 0
        stop_children()  # the replay's process starts afresh, without it on its path
    submission = read_submission(tmp_path / "sub")
    assert submission.path == "agent" and (tmp_path / "sub" / "agent" / "lb_test_agent.py"
                                           ).is_file()
    capsys.readouterr()
    assert main(["leaderboard", "verify", str(tmp_path / "sub")]) == 0, capsys.readouterr()
    assert "Mine: passed, 2 of 2 episodes replayed" in capsys.readouterr().out


def test_an_id_this_installation_cannot_make_is_a_one_line_error(genuine, tmp_path, capsys):
    folder = copy_of(genuine, tmp_path)
    data = json.loads((folder / "episodes.json").read_text())
    for e in data["episodes"]:
        e["env"] = "kinexplore/Scissors-v9"
    (folder / "episodes.json").write_text(json.dumps(data))
    meta = json.loads((folder / "submission.json").read_text())
    meta["envs"] = ["kinexplore/Scissors-v9"]
    (folder / "submission.json").write_text(json.dumps(meta))
    capsys.readouterr()
    assert main(["leaderboard", "verify", str(folder)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Scissors-v9 cannot be replayed here" in err


@pytest.mark.slow
def test_a_model_submission_carries_its_model_and_passes(tmp_path, capsys):
    pytest.importorskip("stable_baselines3", reason="a learned agent needs the train extra")
    from kinexplore.agents.pretrained import pretrained_path

    shipped = pretrained_path("ppo-linkage").parent
    model = tmp_path / "mine" / "model.zip"
    model.parent.mkdir()
    for name in ("model.zip", "config.json"):
        shutil.copy2(shipped / name, model.parent / name)
    assert main(["evaluate", "--agent", str(model), "--env", "kinexplore/Scissors-v0",
                 "--episodes", "1", "--seed", str(TEST_SEEDS_FROM), "--out",
                 str(tmp_path / "ev"), "--json"]) == 0
    assert main(["leaderboard", "submit", str(tmp_path / "ev" / "results.json"), "--agent",
                 str(model), "--out", str(tmp_path / "sub")]) == 0
    shutil.rmtree(model.parent)  # the submission holds its own copy
    submission = read_submission(tmp_path / "sub")
    assert submission.name == "mine" and submission.spec == "model.zip"
    capsys.readouterr()
    assert main(["leaderboard", "verify", str(tmp_path / "sub")]) == 0
    assert "mine: passed, 1 of 1 episodes replayed" in capsys.readouterr().out
    stop_children()


def test_two_submissions_of_one_name_are_refused(genuine, tmp_path, capsys):
    other = tmp_path / "other"
    shutil.copytree(genuine, other)
    assert main(["leaderboard", "table", str(genuine), str(other)]) == 2
    err = capsys.readouterr().err
    assert "two submissions name their agent 'RandomAgent'" in err
