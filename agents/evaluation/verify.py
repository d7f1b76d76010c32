"""Verifying a submission by replay: a random sample of its episodes played again, each
outcome checked against its record.

An ordinary agent is replayed in the isolated runner (:mod:`.isolated`): its process resolves
the submission's spec -- an entry point (with the submission's own folder first on its search
path when it brings one), its model file, a shipped agent's name -- and plays the recorded
seed.  A privileged agent (the oracle, which reads the environment by design) is replayed in
the harness's process.  An episode passes when its replay has the record's :data:`CHECKED`
fields; an agent that raises or dies fails the episode it was replaying.  The verdict is
written beside the submission (:data:`VERIFICATION_FILE`) with a digest of the records it
judged, so that a record changed afterwards is no longer verified (:func:`is_verified`).
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from typing import Any

import numpy as np

from ...baselines.contract import AgentFactory
from ..records import UserError, dump_json
from .episode import Episode
from .submission import Submission, agent_hash

VERIFICATION_FILE = "verification.json"
CHECKED = ("steps", "identified_step", "success", "false_identification", "damaged",
           "true_structure", "found_structure", "physics_failure", "shielded", "privileged")
"""What an episode's outcome is, field by field: its length, its verdict, its structures, and
what kind of agent played it."""
TRACES = ("error_trace", "force_trace")
"""An episode's traces: not in its record (:meth:`~.episode.Episode.public`)."""
DEFAULT_SAMPLE = 10
"""Episodes a verification replays by default: a submission of many episodes with one in ten
changed escapes a sample of 10 with probability 0.9^10 = 35 %, one with a third changed with
2 %; ``--sample`` takes more."""


@dataclass(frozen=True)
class Check:
    """One replayed episode: where it was, whether it matched, and how not."""

    env: str
    seed: int
    ok: bool
    detail: str  # empty when it matched


def digest(episodes: list[Episode]) -> str:
    """The sha256 of the episode records a verification judged (canonical JSON)."""
    records = [{k: v for k, v in vars(e).items() if k not in TRACES}  # as public(), quicker
               for e in sorted(episodes, key=lambda e: (e.env, e.seed))]
    text = json.dumps(records, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()


def resolve_in_folder(spec: str) -> AgentFactory:
    """The resolver of a submission's agent process: ``spec`` is JSON ``{"name": ..., "path":
    ...}``; ``path`` (a folder, or null) goes first on this process's search path before the
    name is resolved (:func:`~kinexplore.agents.names.factory_in_process`)."""
    from ..names import factory_in_process

    data = json.loads(spec)
    if data["path"] is not None and data["path"] not in sys.path:
        sys.path.insert(0, data["path"])
    return factory_in_process(data["name"])


def replay_factory(submission: Submission, timeout: float | None = None) -> Any:
    """The factory that plays ``submission``'s agent again: isolated unless privileged."""
    from ..names import SHIELD_SUFFIX, agent_factory
    from .isolated import CALL_TIMEOUT_S, isolated_factory

    if submission.privileged:
        return agent_factory(submission.spec)[1]
    spec = submission.spec
    if spec.removesuffix(SHIELD_SUFFIX).endswith(".zip"):
        spec = str((submission.folder / spec).resolve())
    path = None if submission.path is None else str((submission.folder
                                                     / submission.path).resolve())
    shielded = spec.endswith(SHIELD_SUFFIX) or (  # a model trained behind the shield keeps it
        spec.endswith(".zip") and bool(getattr(agent_factory(spec)[1], "shielded", False)))
    return isolated_factory(json.dumps({"name": spec, "path": path}), resolve_in_folder,
                            label=submission.name, shielded=shielded,
                            timeout=CALL_TIMEOUT_S if timeout is None else timeout)


def check_envs(env_ids: list[str]) -> None:
    """UserError naming the first of ``env_ids`` this installation cannot make (an id of
    another version, say) with Gymnasium's reason."""
    import gymnasium as gym

    for env_id in env_ids:
        try:
            gym.make(env_id).close()
        except gym.error.Error as err:
            raise UserError(f"{env_id} cannot be replayed here: {err}") from err


def _compare(record: Episode, replay: Episode) -> str:
    differ = [f"{k} {getattr(record, k)!r} recorded, {getattr(replay, k)!r} replayed"
              for k in CHECKED if getattr(record, k) != getattr(replay, k)]
    return "; ".join(differ)


def sample_of(submission: Submission, sample: int, seed: int) -> list[Episode]:
    """``sample`` of the submission's episodes drawn without replacement by ``seed`` (all of
    them if it has fewer), in record order."""
    episodes = submission.episodes
    if sample >= len(episodes):
        return list(episodes)
    picks = np.random.default_rng(seed).choice(len(episodes), size=sample, replace=False)
    return [episodes[k] for k in sorted(int(p) for p in picks)]


def verify(submission: Submission, sample: int = DEFAULT_SAMPLE, seed: int = 0,
           timeout: float | None = None) -> dict[str, Any]:
    """Replay a sample of ``submission``'s episodes (:func:`sample_of`) and check each; write
    the verdict to its folder's :data:`VERIFICATION_FILE` and return it."""
    from ... import __version__
    from .harness import run_episode
    from .isolated import IsolatedAgentError

    if sample < 1:
        raise UserError(f"the sample must be at least 1 episode, got {sample}")
    check_envs(submission.envs)
    factory = replay_factory(submission, timeout)
    checks = []
    for record in sample_of(submission, sample, seed):
        try:
            replay = run_episode(factory, submission.name, record.env, record.seed,
                                 max_steps=record.budget)
            detail = _compare(record, replay)
        except IsolatedAgentError as err:
            detail = f"the replay failed: {err}"
        checks.append(Check(record.env, record.seed, not detail, detail))
    current = agent_hash(submission.spec, submission.folder, submission.path)
    verdict = {
        "passed": all(c.ok for c in checks), "sample": len(checks), "seed": seed,
        "of": len(submission.episodes), "checks": [asdict(c) for c in checks],
        "episodes_sha256": digest(submission.episodes), "agent_sha256": current,
        "agent_changed": current != submission.sha256, "kinexplore": __version__,
        "date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    (submission.folder / VERIFICATION_FILE).write_text(dump_json(verdict) + "\n")
    return verdict


def verification_of(submission: Submission) -> dict[str, Any] | None:
    """The verdict written beside ``submission``, if any."""
    path = submission.folder / VERIFICATION_FILE
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    return data if isinstance(data, dict) else None


def is_verified(submission: Submission) -> tuple[bool, str]:
    """Whether ``submission`` passed a verification of the records it holds now, and if not
    why not."""
    verdict = verification_of(submission)
    if verdict is None:
        return False, "not verified"
    if verdict.get("episodes_sha256") != digest(submission.episodes):
        return False, "its records changed after their verification"
    if not verdict.get("passed"):
        failed = [c for c in verdict["checks"] if not c["ok"]]
        return False, f"failed verification ({failed[0]['env']} seed {failed[0]['seed']})"
    return True, ""
