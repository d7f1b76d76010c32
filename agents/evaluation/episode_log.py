"""An evaluation's episodes on disk as they finish, so that an interrupted run keeps them and
the same run started again plays only the rest.

The log is a JSON-lines file: its first line is the run's header (what every episode depends on
besides its agent, environment and seed: the package version, the environment's keyword
arguments and the step budget), each further line one finished episode, every field of
:class:`~kinexplore.agents.evaluation.episode.Episode` with its traces, so that an episode read
back is the one that was played.  Lines are appended and flushed one by one; a last line cut
short by a killed process is dropped when the log is read (that episode is played again).
Python's JSON writes non-finite numbers as ``NaN`` and ``Infinity`` and reads them back, which
keeps an episode exact.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import IO, Any

from ..records import UserError
from .episode import Episode

EPISODES_LOG = "episodes.jsonl"
"""The log's file name in an evaluation's output folder."""
HEADER_KEY = "kinexplore_evaluation"
"""The key of the header line (its value: the run's header)."""


def run_header(env_kwargs: dict[str, Any] | None, max_steps: int | None) -> dict[str, Any]:
    """What the episodes of a run depend on besides agent, environment and seed."""
    from ... import __version__

    return {"version": __version__, "env_kwargs": env_kwargs or {}, "max_steps": max_steps}


class EpisodeLog:
    """The log of ``folder`` (:data:`EPISODES_LOG`): the episodes an earlier run of the same
    header finished (:attr:`finished`), and :meth:`append` for each new one.

    :class:`UserError` if the log there was written by a run of another header (its episodes
    would not be this run's) or cannot be read.
    """

    def __init__(self, folder: str | Path, header: dict[str, Any]) -> None:
        header = json.loads(json.dumps(header))  # as a log read back holds it
        self.path = Path(folder) / EPISODES_LOG
        self.finished: list[Episode] = []
        if self.path.is_file() and self.path.stat().st_size:
            self.finished = read_log(self.path, header)
        self._file: IO[str] | None = None
        self._header = header

    def append(self, episode: Episode) -> None:
        """Write ``episode`` as the log's next line, flushed to the operating system at once
        (the header first, in a new log)."""
        if self._file is None:
            new = not (self.path.is_file() and self.path.stat().st_size)
            self._file = open(self.path, "a")  # noqa: SIM115 - held open for the run
            if new:
                self._write({HEADER_KEY: self._header})
            elif not self.path.read_text().endswith("\n"):
                self._file.write("\n")  # after a line cut short, which reading drops
        self._write(asdict(episode))

    def _write(self, record: dict[str, Any]) -> None:
        assert self._file is not None
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def read_log(path: Path, header: dict[str, Any]) -> list[Episode]:
    """The episodes of the log at ``path`` (the last of a repeated agent, environment and
    seed); :class:`UserError` if its header is not ``header`` or a line other than the last is
    unreadable."""
    lines = path.read_text().splitlines()
    records: list[dict[str, Any]] = []
    for k, line in enumerate(lines):
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError as err:
            if k == len(lines) - 1:
                break  # the last line, cut short when the process was killed
            raise UserError(f"{path}: line {k + 1} is not JSON ({err}); remove the file to "
                            "play every episode again") from err
    if not records or not isinstance(records[0], dict) or HEADER_KEY not in records[0]:
        raise UserError(f"{path} is not an evaluation's episode log; remove it or choose "
                        "another --out")
    if records[0][HEADER_KEY] != header:
        raise UserError(f"{path} holds the episodes of another run ({records[0][HEADER_KEY]}, "
                        f"this one is {header}); choose another --out or remove the file")
    try:
        episodes = {(e.agent, e.env, e.seed): e for e in (Episode(**r) for r in records[1:])}
    except TypeError as err:
        raise UserError(f"{path}: an episode record does not fit this version ({err})") from err
    return list(episodes.values())
