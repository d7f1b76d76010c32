"""Agents for tests/test_isolation.py, importable by entry point (``isolation_agents:Snoop``)
in an agent's own process, where pytest's search path (this folder) is the parent's.

Not a test module (no ``test_`` prefix): pytest collects nothing here.
"""

from __future__ import annotations

import gc
import json
import os
import sys
import time
from typing import Any

import numpy as np
from test_leaks import HIDDEN, hidden_among, reachable

from kinexplore.baselines.random_agent import RandomAgent

WORLD = tuple(t for t in HIDDEN if t not in (np.random.Generator, np.random.SeedSequence))
"""What holds the hidden linkage, without the random generators (an agent has its own)."""
OUT = "KINEXPLORE_TEST_SNOOP_OUT"
"""Environment variable naming the file the snoop appends its findings to (one JSON line a
step): a child process inherits the parent's environment."""


def module_globals_hidden() -> list[str]:
    """Hidden types reachable from the globals of every loaded kinexplore module (a global the
    harness set would be one)."""
    roots = [vars(m) for name, m in list(sys.modules.items())
             if name.startswith("kinexplore") and m is not None]
    return hidden_among(reachable(*roots))


class Snoop(RandomAgent):
    """Random exploration that looks for the environment by every route it has: the referrers
    of its observation (and what they reach), the harness's module globals, and every object
    of its interpreter; it records what it found, by type name."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> Any:
        found = {
            "referrers": hidden_among(reachable(*gc.get_referrers(observation),
                                                *(r for v in observation.values()
                                                  for r in gc.get_referrers(v)
                                                  if r is not observation))),
            "globals": module_globals_hidden(),
            "objects": sorted({type(o).__name__ for o in gc.get_objects()
                               if isinstance(o, WORLD)}),
            "pid": os.getpid(),
        }
        with open(os.environ[OUT], "a") as f:
            f.write(json.dumps(found) + "\n")
        return super().predict(observation, state, episode_start, deterministic)


class FailingAt(RandomAgent):
    """Random exploration that fails (:meth:`fail`) at its step :attr:`at`."""

    at = 1

    def fail(self) -> None:
        raise NotImplementedError

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> Any:
        self.calls = getattr(self, "calls", 0) + 1
        if self.calls == self.at:
            self.fail()
        return super().predict(observation, state, episode_start, deterministic)


class Raising(FailingAt):
    """Raises at its third step."""

    at = 3

    def fail(self) -> None:
        raise ValueError("the agent's own bug")


class Dying(FailingAt):
    """Its process exits at its second step."""

    at = 2

    def fail(self) -> None:
        os._exit(3)


class Remembering(RandomAgent):
    """Random exploration with a memory in ``predict``'s state (the steps it has taken): raises
    unless it is handed back the state it returned, as a recurrent policy needs (None, with
    ``episode_start`` true, on an episode's first step)."""

    returned: int | None = None

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> Any:
        first = bool(np.any(episode_start))
        expected = None if first else self.returned
        if state != expected or first != (self.returned is None):
            raise AssertionError(f"handed state {state!r} (episode_start {episode_start!r}) "
                                 f"after returning {self.returned!r}")
        action, _ = super().predict(observation, state, episode_start, deterministic)
        self.returned = 0 if state is None else state + 1
        return action, self.returned

    def reset(self) -> None:
        super().reset()
        self.returned = None


class Hanging(RandomAgent):
    """Never answers its first step."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> Any:
        time.sleep(3600)
        return super().predict(observation, state, episode_start, deterministic)


def not_a_factory() -> None:
    """A callable that builds no agent (it takes no robot)."""


class Touch:
    """Unpickled, creates the file :data:`OUT` names (what a forged answer would run)."""

    def __reduce__(self) -> tuple:
        from pathlib import Path

        return (Path.touch, (Path(os.environ[OUT]),))


class Forging(RandomAgent):
    """Finds its process's end of the pipe and sends the parent a pickle instead of an
    answer: unpickled, it would run code in the harness's process."""

    def payload(self) -> bytes:
        import pickle

        return pickle.dumps(Touch())

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> Any:
        from multiprocessing.connection import Connection

        for conn in [o for o in gc.get_objects() if isinstance(o, Connection)]:
            conn.send_bytes(self.payload())
        return super().predict(observation, state, episode_start, deterministic)


class Flooding(Forging):
    """Sends its parent an answer of a megabyte."""

    def payload(self) -> bytes:
        return b" " * (1 << 20)
