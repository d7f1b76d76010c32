"""A leaderboard submission: an agent and its records on the test split, stamped.

A submission is a folder holding ``submission.json``::

    {"format": 1,
     "agent": {"name": "RandomAgent", "spec": "kinexplore.baselines.random_agent:RandomAgent",
               "path": null, "sha256": "..."},
     "envs": ["kinexplore/Scissors-v0"],
     "records": ["episodes.json"],
     "stamp": {"kinexplore": "0.1.0", "gymnasium": "1.4.0", "pymunk": "7.4.0", ...}}

* ``agent.spec`` is what plays it again: an entry point ``module:callable`` (with ``path``, a
  folder of the submission put first on the agent process's search path), a model ``.zip``
  inside the folder, or a shipped agent's name; ``name`` is the name its records are scored
  under; ``sha256`` the hash of the agent (:func:`agent_hash`).
* ``records`` are JSON files, relative to the folder, each ``{"episodes": [...]}`` as
  ``kinexplore evaluate --out`` writes them in ``results.json``; the submission's episodes are
  those of its agent, every one on the test split (seeds from
  :data:`~kinexplore.constants.TEST_SEEDS_FROM`) of its ``envs``.
* ``stamp``: the versions of the package, of Gymnasium and pymunk the records were played
  with (an id's own version is in its name), and when.

``kinexplore leaderboard submit`` writes one from ``evaluate``'s results
(:func:`make_submission`); :mod:`.verify` replays a sample of it; :mod:`.leaderboard` ranks it.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import shutil
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from ...constants import TEST_SEEDS_FROM
from ..records import UserError, dump_json
from .episode import Episode
from .privileged import ORACLE_NAME

FORMAT = 1
"""The version of the submission format this module reads and writes."""
SUBMISSION_FILE = "submission.json"
EPISODES_FILE = "episodes.json"
STAMPED = ("gymnasium", "pymunk")
"""Distributions whose versions a submission's stamp holds beside the package's."""


@dataclass
class Submission:
    """A submission read from its folder (:func:`read_submission`)."""

    folder: Path
    name: str  # the agent's name in its records
    spec: str  # what plays it again (an entry point, a model path, a shipped name)
    path: str | None  # an entry point's folder within the submission, if any
    sha256: str
    envs: list[str]
    stamp: dict[str, Any]
    episodes: list[Episode] = field(default_factory=list)

    @property
    def privileged(self) -> bool:
        """Whether its agent read the hidden object (the oracle)."""
        return any(e.privileged for e in self.episodes)

    def model_path(self) -> Path | None:
        """The model file a model submission plays (inside its folder), else None."""
        return self.folder / self.spec if self.spec.endswith(".zip") else None


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def module_file(module: str, search: list[str] | None = None) -> Path:
    """The source file of ``module`` found on ``search`` (default: this process's path)
    without importing it or any of its packages (importing would run their code).  UserError
    if it is not found."""
    spec = None
    locations = search
    for k, part in enumerate(module.split(".")):
        if k == 0 and search is None:  # every finder of this process (an editable install's)
            spec = importlib.util.find_spec(part)
        else:
            spec = importlib.machinery.PathFinder.find_spec(part, locations)
        if spec is None:
            raise UserError(f"module {module!r} not found")
        locations = list(spec.submodule_search_locations or [])
    if spec is None or not spec.origin or not Path(spec.origin).is_file():
        raise UserError(f"module {module!r} has no source file")
    return Path(spec.origin)


def agent_hash(spec: str, folder: Path | None = None, path: str | None = None) -> str:
    """The sha256 of what plays the agent ``spec``: a model file's bytes, an entry point's
    module source (found on ``folder / path`` first), a shipped scripted agent's or the
    oracle's module source, a shipped policy's model file."""
    from ..names import SHIELD_SUFFIX, is_entry_point

    base = spec.removesuffix(SHIELD_SUFFIX)
    if is_entry_point(base):
        search = None if folder is None or path is None else [str(folder / path)]
        try:
            return _sha256(module_file(base.partition(":")[0], search))
        except UserError:
            if search is None:
                raise
            return _sha256(module_file(base.partition(":")[0]))
    if base.endswith(".zip"):
        return _sha256(Path(folder or ".") / base)
    import inspect

    from ...baselines.agents import SCRIPTED_AGENTS
    from ..pretrained import PRETRAINED, pretrained_path

    if base in PRETRAINED:
        return _sha256(pretrained_path(base))
    if base == ORACLE_NAME:
        from .. import oracle

        target: object = oracle
    elif base in SCRIPTED_AGENTS:
        target = SCRIPTED_AGENTS[base]
    else:
        raise UserError(f"unknown agent {spec!r}")
    source = inspect.getsourcefile(target)  # type: ignore[arg-type]
    if source is None:
        raise UserError(f"agent {spec!r} has no source file")
    return _sha256(Path(source))


def current_stamp() -> dict[str, Any]:
    """The versions a submission made now is stamped with, and the UTC date."""
    from ... import __version__

    versions: dict[str, Any] = {"kinexplore": __version__}
    for name in STAMPED:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    versions["date_utc"] = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return versions


def _load_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text())
    except OSError as err:
        raise UserError(f"{what} {path} cannot be read: {err.strerror or err}") from err
    except json.JSONDecodeError as err:
        raise UserError(f"{what} {path} is not valid JSON: {err}") from err


def _episodes(path: Path, agent: str, read: dict[Path, Any] | None = None) -> list[Episode]:
    """The episodes of ``agent`` in the record ``path`` (``read``: records already parsed, by
    resolved path, shared by the submissions read together)."""
    key = path.resolve()
    if read is not None and key in read:
        data = read[key]
    else:
        data = _load_json(path, "record")
        if read is not None:
            read[key] = data
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        raise UserError(f"record {path} holds no list of episodes")
    names = set(Episode.__dataclass_fields__)
    out = []
    for k, d in enumerate(data["episodes"]):
        if not isinstance(d, dict) or not {"env", "agent", "seed"} <= set(d):
            raise UserError(f"record {path}: episode {k} is not an episode record")
        if d["agent"] != agent:
            continue
        try:
            out.append(Episode(**{key: v for key, v in d.items() if key in names}))
        except TypeError as err:
            raise UserError(f"record {path}: episode {k}: {err}") from err
    return out


def check_test_split(episodes: list[Episode], where: str) -> None:
    """UserError unless every episode is on the test split, once per id and seed."""
    early = sorted({e.seed for e in episodes if e.seed < TEST_SEEDS_FROM})
    if early:
        raise UserError(f"{where}: seeds {early[0]}.. are development seeds; a submission's "
                        f"records are on the test split (seeds from {TEST_SEEDS_FROM})")
    keys = [(e.env, e.seed) for e in episodes]
    if len(set(keys)) != len(keys):
        raise UserError(f"{where}: an id and seed recorded twice")


def read_submissions(folders: list[str | Path]) -> list[Submission]:
    """The submissions in ``folders``, each record file parsed once (the shipped agents'
    entries share the final records, several MB each)."""
    read: dict[Path, Any] = {}
    return [read_submission(folder, read) for folder in folders]


def read_submission(folder: str | Path, read: dict[Path, Any] | None = None) -> Submission:
    """The submission in ``folder``; UserError for anything that does not fit the format.
    ``read``: record files already parsed (:func:`read_submissions`)."""
    root = Path(folder)
    data = _load_json(root / SUBMISSION_FILE, "submission")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise UserError(f"{root / SUBMISSION_FILE}: not a submission of format {FORMAT}")
    try:
        agent, envs, records, stamp = (data["agent"], data["envs"], data["records"],
                                       data["stamp"])
        name, spec, sha256 = agent["name"], agent["spec"], agent["sha256"]
    except (KeyError, TypeError) as err:
        raise UserError(f"{root / SUBMISSION_FILE}: missing {err}") from err
    path = agent.get("path")
    if spec.endswith(".zip") or path is not None:
        inside = root / (spec if path is None else path)
        if Path(spec if path is None else path).is_absolute() or not inside.resolve(
                ).is_relative_to(root.resolve()):
            raise UserError(f"{root}: the agent's files must be inside the submission folder")
    episodes = [e for record in records for e in _episodes(root / record, name, read)]
    if not episodes:
        raise UserError(f"{root}: no episode of agent {name!r} in its records")
    check_test_split(episodes, str(root))
    extra = sorted({e.env for e in episodes} - set(envs))
    if extra:
        raise UserError(f"{root}: episodes on {', '.join(extra)}, not among its envs")
    return Submission(root, name, spec, path, sha256, list(envs), dict(stamp), episodes)


def make_submission(results: list[str | Path], spec: str, out: str | Path, *,
                    name: str | None = None, path: str | None = None) -> Submission:
    """Write a submission to ``out`` from ``kinexplore evaluate``'s ``results.json`` files
    (or any record ``{"episodes": [...]}``): the episodes of the agent ``spec`` (scored under
    ``name``, by default the name ``evaluate`` gave it), a model file copied in beside them,
    and the stamp.  ``path``: an entry point's folder to copy in (its module files)."""
    from ..names import agent_factory, is_entry_point

    folder = Path(out)
    if (folder / SUBMISSION_FILE).exists():
        raise UserError(f"{folder} already holds a submission")
    is_model = spec.removesuffix("+shield").endswith(".zip")
    if name is None:
        if is_entry_point(spec) or is_model:
            name, _ = agent_factory(spec)  # reads a model's config, imports nothing
        else:
            name = spec
    episodes = [e for r in results for e in _episodes(Path(r), name)]
    if not episodes:
        raise UserError(f"no episode of agent {name!r} in {', '.join(map(str, results))}")
    check_test_split(episodes, ", ".join(map(str, results)))
    folder.mkdir(parents=True, exist_ok=True)
    played = spec
    if is_model:
        model = Path(spec.removesuffix("+shield"))
        shutil.copy2(model, folder / "model.zip")
        config = model.parent / "config.json"
        if config.is_file():
            shutil.copy2(config, folder / "config.json")
        played = "model.zip" + ("+shield" if spec.endswith("+shield") else "")
    if path is not None:
        shutil.copytree(path, folder / "agent", dirs_exist_ok=True)
        path = "agent"
    sha256 = agent_hash(played, folder, path)
    (folder / EPISODES_FILE).write_text(dump_json({"episodes": [e.public() for e in episodes]})
                                        + "\n")
    envs = sorted({e.env for e in episodes})
    payload = {"format": FORMAT, "agent": {"name": name, "spec": played, "path": path,
                                           "sha256": sha256},
               "envs": envs, "records": [EPISODES_FILE], "stamp": current_stamp()}
    (folder / SUBMISSION_FILE).write_text(dump_json(payload) + "\n")
    return read_submission(folder)
