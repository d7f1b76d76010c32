"""Model files are data: weights-only loading refuses crafted files before anything runs, loads
the shipped and trained models without unpickling, and unpickles only on request, warning."""

from __future__ import annotations

import base64
import importlib
import io
import json
import os
import pickle
import shlex
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from kinexplore.agents import policies, weights  # noqa: E402
from kinexplore.agents.pretrained import pretrained_agent_factory, pretrained_path  # noqa: E402
from kinexplore.agents.training.train_env import make_training_env  # noqa: E402
from kinexplore.agents.weights import (  # noqa: E402
    ALLOW_PICKLE_OPTION,
    SERIALIZED,
    UnsafeModelError,
    UnsafePickleWarning,
    WeightsOnlyModel,
    pickle_globals,
)
from kinexplore.cli import main  # noqa: E402
from kinexplore.envs.wrappers import BOX_ACTION  # noqa: E402

SCISSORS = "kinexplore/Scissors-v0"
SHIPPED = "ppo-linkage"
SHORT = {"max_episode_steps": 5}


class CreatesFile:
    """Unpickled, it runs a shell command that creates ``target`` (the attack of issue 33)."""

    def __init__(self, target: Path) -> None:
        self.target = target

    def __reduce__(self):
        return os.system, (f"touch {shlex.quote(str(self.target))}",)


def shipped_copy(folder: Path) -> Path:
    """The shipped model and its training record, copied into ``folder``."""
    folder.mkdir(parents=True)
    source = pretrained_path(SHIPPED)
    shutil.copy(source.parent / "config.json", folder / "config.json")
    return Path(shutil.copy(source, folder / "model.zip"))


def rewrite(model: Path, member: str, content: bytes) -> None:
    with zipfile.ZipFile(model) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members[member] = content
    with zipfile.ZipFile(model, "w") as archive:
        for name, blob in members.items():
            archive.writestr(name, blob)


def crafted(tmp_path: Path, part: str) -> tuple[Path, Path]:
    """A copy of the shipped model whose ``part`` (a serialized entry of its ``data`` member,
    or ``policy.pth``) creates a file when unpickled; the model's path and that file's."""
    target = tmp_path / f"created-by-{part}"
    model = shipped_copy(tmp_path / f"evil-{part}")
    if part == weights.POLICY_MEMBER:
        with zipfile.ZipFile(model) as archive:
            import torch

            state = torch.load(io.BytesIO(archive.read(part)), weights_only=True)
        buffer = io.BytesIO()
        torch.save({**state, "extra": CreatesFile(target)}, buffer)
        rewrite(model, part, buffer.getvalue())
    else:
        with zipfile.ZipFile(model) as archive:
            data = json.loads(archive.read(weights.SB3_ZIP_MEMBER))
        assert SERIALIZED in data[part]  # a real serialized entry, now replaced
        data[part][SERIALIZED] = base64.b64encode(pickle.dumps(CreatesFile(target))).decode()
        rewrite(model, weights.SB3_ZIP_MEMBER, json.dumps(data).encode())
    return model, target


PARTS = ("lr_schedule", "policy_class", "observation_space", weights.POLICY_MEMBER)


@pytest.fixture(autouse=True)
def fresh_models():
    """Every test loads its files anew (the process keeps loaded models by path and mtime)."""
    policies._load_version.cache_clear()
    yield
    policies._load_version.cache_clear()


@pytest.mark.parametrize("part", PARTS)
def test_a_crafted_model_is_refused_in_one_line_before_it_runs(tmp_path, capsys, part):
    model, target = crafted(tmp_path, part)
    assert main(["evaluate", "--agent", str(model), "--env", SCISSORS, "--episodes", "1"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(model) in line and "refused" in line and ALLOW_PICKLE_OPTION in line
    assert not target.exists()
    with pytest.raises(UnsafeModelError):
        policies.learned_agent_factory(model)
    assert not target.exists()


def test_the_console_script_refuses_a_crafted_model_with_exit_2(tmp_path):
    model, target = crafted(tmp_path, "lr_schedule")
    script = Path(sys.executable).parent / "kinexplore"
    command = [str(script)] if script.is_file() else [sys.executable, "-m", "kinexplore.cli"]
    proc = subprocess.run([*command, "evaluate", "--agent", str(model), "--env", SCISSORS,
                           "--episodes", "1"], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "'lr_schedule'" in line and "posix.system" in line
    assert not target.exists()


@pytest.mark.parametrize("part", PARTS)
def test_the_crafted_parts_are_real_attacks(tmp_path, part):
    """The control of the refusals: each crafted part, unpickled, creates its file."""
    model, target = crafted(tmp_path, part)
    with zipfile.ZipFile(model) as archive:
        if part == weights.POLICY_MEMBER:
            import torch

            torch.load(io.BytesIO(archive.read(part)), weights_only=False)
        else:
            entry = json.loads(archive.read(weights.SB3_ZIP_MEMBER))[part]
            pickle.loads(base64.b64decode(entry[SERIALIZED]))
    assert target.exists()


@pytest.mark.parametrize("part", PARTS[:-1])  # SB3 itself reads policy.pth weights-only
def test_unpickling_is_an_opt_in_that_warns_and_runs_the_file(tmp_path, part):
    model, target = crafted(tmp_path, part)
    with pytest.warns(UnsafePickleWarning, match="only for a file you trust"):
        try:
            policies.learned_agent_factory(model, allow_pickle=True)
        except policies.ModelFileError:
            pass  # an entry replaced by the payload's result may leave no loadable model
    assert target.exists()


def test_the_opt_in_on_the_command_line_plays_and_says_so_in_one_line(tmp_path, capsys):
    model, target = crafted(tmp_path, "lr_schedule")  # SB3 rebuilds the schedule it replaced
    code = main(["evaluate", "--agent", str(model), ALLOW_PICKLE_OPTION, "--env", SCISSORS,
                 "--episodes", "1", "--env-kwargs", json.dumps(SHORT), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    (line,) = [x for x in captured.err.splitlines() if x.startswith("warning:")]
    assert str(model) in line and ALLOW_PICKLE_OPTION in line
    assert target.exists()
    assert json.loads(captured.out)["episodes"][0]["steps"] == SHORT["max_episode_steps"]


@pytest.mark.slow
def test_the_shipped_policy_replays_its_recorded_episodes_with_nothing_unpickled(
        no_unpickling):
    """test_pretrained's replay of the recorded episodes, run again with every route to
    unpickling closed."""
    with (pytest.warns(UnsafePickleWarning),  # the control: the guard catches SB3's own load
          pytest.raises(policies.ModelFileError, match=no_unpickling.MESSAGE)):
        policies.learned_agent_factory(pretrained_path(SHIPPED), allow_pickle=True)
    assert isinstance(pretrained_agent_factory(SHIPPED).model(), WeightsOnlyModel)
    importlib.import_module("test_pretrained").\
        test_the_shipped_policy_reproduces_its_recorded_episodes()


@pytest.mark.parametrize("algo", ["PPO", "SAC"])
def test_a_model_sb3_saved_acts_the_same_read_weights_only(tmp_path, algo, no_unpickling):
    """A PPO or SAC model as SB3's ``save`` writes it: the weights-only policy's actions equal
    those of the model SB3 itself loads (unpickled, outside the guard)."""
    import stable_baselines3 as sb3

    env = make_training_env(SCISSORS)
    model = getattr(sb3, algo)("MlpPolicy", env, seed=0, device="cpu")
    path = tmp_path / "model.zip"
    model.save(path)
    loaded = weights.load_weights_only(path, env.observation_space, BOX_ACTION)
    assert loaded.algo == algo.lower()
    observations = np.random.default_rng(1).uniform(
        -1, 1, (16, *env.observation_space.shape)).astype(np.float32)
    ours, _ = loaded.predict(observations, deterministic=True)
    theirs, _ = model.predict(observations, deterministic=True)
    np.testing.assert_array_equal(ours, theirs)
    with pytest.raises(policies.ModelFileError, match="record says"):
        weights.load_weights_only(path, env.observation_space, BOX_ACTION,
                                  "sac" if algo == "PPO" else "ppo")


def test_a_model_for_another_observation_is_refused_by_its_shape(tmp_path):
    model = shipped_copy(tmp_path / "other")
    config = json.loads((model.parent / "config.json").read_text())
    config["observation"]["n_candidates"] = 2  # a shorter belief summary
    (model.parent / "config.json").write_text(json.dumps(config))
    with pytest.raises(policies.ModelFileError, match="expects observations of shape"):
        policies.learned_agent_factory(model)


@pytest.mark.parametrize("protocol", range(pickle.HIGHEST_PROTOCOL + 1))
def test_the_globals_of_a_pickle_are_read_without_running_it(protocol):
    blob = pickle.dumps([CreatesFile(Path("never")), np.dtype("float32"), {"a": 1}],
                        protocol=protocol)
    assert {"posix.system", "numpy.dtype"} <= pickle_globals(blob)
    assert pickle_globals(pickle.dumps({"a": [1, 2.0, "x"]}, protocol=protocol)) == set()


def test_a_name_the_pickle_computes_is_refused():
    """STACK_GLOBAL on names that are not literal strings: unreadable, so refused."""
    blob = (b"\x80\x04" + b"\x8c\x02os" + b"\x8c\x06system" + b"\x86"  # a tuple (os, system)
            + b"\x94" + b"0" + b"h\x00" + b"\x93" + b".")  # memoize, pop, get it, STACK_GLOBAL
    with pytest.raises(UnsafeModelError, match="computes"):
        pickle_globals(blob)
    with pytest.raises(UnsafeModelError, match="not a readable pickle"):
        pickle_globals(b"\x80\x04not a pickle")


def test_a_policy_that_is_not_tensors_is_reported_not_refused(tmp_path):
    model = shipped_copy(tmp_path / "broken")
    rewrite(model, weights.POLICY_MEMBER, b"not a torch file")
    with pytest.raises(policies.ModelFileError, match="not readable tensors") as err:
        policies.learned_agent_factory(model)
    assert not isinstance(err.value, UnsafeModelError)


def test_the_opt_in_warns_where_the_factory_is_made_not_in_each_worker(tmp_path):
    import warnings

    model = shipped_copy(tmp_path / "trusted")
    with pytest.warns(UnsafePickleWarning):
        factory = policies.learned_agent_factory(model, allow_pickle=True)
    copy = pickle.loads(pickle.dumps(factory))  # as a worker process receives it
    policies._load_version.cache_clear()  # the worker loads the file anew
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert not isinstance(copy.model(), WeightsOnlyModel)  # unpickled, as asked
    assert not [w for w in caught if issubclass(w.category, UnsafePickleWarning)]


def test_resuming_training_from_a_crafted_checkpoint_is_refused_before_it_runs(tmp_path,
                                                                              capsys):
    model, target = crafted(tmp_path, "lr_schedule")
    code = main(["train", "--config", str(model.parent / "config.json"), "--resume",
                 str(model), "--timesteps", "400000", "--out", str(tmp_path / "run"),
                 "--no-progress"])
    assert code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(model) in line and "'lr_schedule'" in line
    assert not target.exists()
