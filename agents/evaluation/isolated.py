"""The isolated runner: an agent the package does not ship plays from its own process.

The harness's process keeps the environment, the hidden truth and the harness itself.  A child
process, started with the ``spawn`` method (a fresh interpreter: nothing of the parent's memory
is inherited), receives only

* the agent's *spec* -- a string it resolves by itself with the ``resolver`` it is given (an
  entry point ``module:callable``, a model path, a shipped agent's name), never a live object;
* the factory's public arguments (:func:`~.harness.public_factory_arguments`: the robot model
  and the candidate structures, pickled) and the agent's own seed;
* each step's observation (a pickled copy),

and returns each step's action (:mod:`.wire`: the parent never unpickles what a child sends).
The state an agent's ``predict`` returns (a recurrent policy's memory) stays in the child, which
hands it back to the next ``predict`` of the episode as the harness does in-process.
So whatever an agent computes in its process -- the referrers
of its observation, every object of its interpreter, the globals of the harness's modules --
holds nothing of the environment.  This is a process boundary, not a sandbox: the child runs as
the same user, with the same files and network (docs/agents.md, "Isolation").

A child hosts one agent at a time and is kept, idle, between episodes
(:class:`IsolatedAgent.close` returns it), so an episode pays the start-up of a process (its
imports, about a second) once per run and per spec, not once per episode.  An agent that raises,
dies or does not answer within :data:`CALL_TIMEOUT_S` fails its episode with
:class:`IsolatedAgentError` naming the agent, the call and the cause; the parent never waits
longer than the timeout.
"""

from __future__ import annotations

import atexit
import multiprocessing
import signal
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any, NoReturn

import numpy as np

from ...baselines.contract import Action, Agent, AgentFactory, Observation
from ...identification.kinematics import DualArmRobot
from ..records import UserError
from .parallel import START_METHOD, single_threaded_children
from .wire import decode_answer, encode_answer, pack, unpack

START_TIMEOUT_S = 300.0
"""Seconds a child may take to start and build its first agent: a fresh interpreter importing
numpy, Gymnasium and, for a learned agent, torch (about 5 s alone, several times that on a
loaded 2-core machine)."""
CALL_TIMEOUT_S = 120.0
"""Seconds a child may take to answer one call (``predict``, ``reset``, ...): the slowest
shipped agent, info-gain, plans one step in well under a second; two minutes is a hang."""
JOIN_TIMEOUT_S = 5.0
"""Seconds a child asked to stop may take before it is killed."""

Resolver = Callable[[str], AgentFactory]
"""Turns a spec into a factory, in the child (a top-level function: it is pickled by name)."""


class IsolatedAgentError(UserError):
    """An agent in its own process raised, died or did not answer: its episode fails (a user
    error: the agent is the user's; the command line reports it as one line)."""


MAX_REPLY_BYTES = 1 << 16
"""Longest answer a child may send, in bytes: an action's JSON is about 150, an error's line a
few hundred; more is refused unread."""
def _describe(err: BaseException) -> str:
    """The exception's type and message, with the agent's own frame where it was raised."""
    frames = traceback.extract_tb(err.__traceback__)
    where = f" ({frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    return f"{type(err).__name__}: {err}{where}"


def _mobility(agent: Agent) -> int | None:
    mobility = agent.found_mobility()
    return None if mobility is None else int(mobility)


def serve(conn: Connection, resolver: Resolver) -> None:
    """The child's loop: build agents from specs and answer the parent's calls until told to
    stop or the parent's end of the pipe closes."""
    # an interrupt (Ctrl-C reaches the whole process group) is the parent's to handle: it stops
    # its children; here it would only print a traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    factories: dict[str, AgentFactory] = {}
    agent: Agent | None = None
    state: Any = None  # the agent's recurrent state: threaded here, never sent to the parent
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        op = message[0]
        if op == "close":
            return
        try:
            action = None
            if op == "build":
                agent = None
                _, spec, public, seed = message
                if spec not in factories:
                    factories[spec] = resolver(spec)
                arguments = dict(public)
                robot = arguments.pop("robot")
                agent = factories[spec](robot, seed=seed, **arguments)
                state = None
                value: Any = None
            elif agent is None:
                raise RuntimeError(f"{op} before any agent was built")
            elif op == "predict":  # the action, and the mobility found so far with it
                proposed, state = agent.predict(unpack(message[1], message[2]), state=state,
                                                episode_start=message[3], deterministic=True)
                action = {k: np.asarray(v) for k, v in proposed.items()}
                value = _mobility(agent)
            elif op == "reset":
                agent.reset()
                state = value = None
            elif op == "found_mobility":
                value = _mobility(agent)
            else:
                raise RuntimeError(f"unknown call {op!r}")
            reply = encode_answer(True, value, action)
        except BaseException as err:  # the agent's error goes to the parent, not to stderr
            reply = encode_answer(False, _describe(err))
        try:
            conn.send_bytes(reply)
        except OSError:  # the parent is gone
            return


class _Child:
    """One child process and the parent's end of its pipe."""

    def __init__(self, resolver: Resolver) -> None:
        context: Any = multiprocessing.get_context(START_METHOD)  # a SpawnContext
        self.conn, child_end = context.Pipe(duplex=True)
        self.process = context.Process(target=serve, args=(child_end, resolver), daemon=True,
                                       name="kinexplore-agent")
        with single_threaded_children():  # as every worker process: see parallel.py
            self.process.start()
        child_end.close()  # the child's end lives in the child: its death closes the pipe
        self.fresh = True
        self.heads: dict[bytes, Any] = {}  # the answers' heads parsed (see decode_answer)
        self.pending: list[tuple[str, float]] = []  # the answers not yet read: for what, when

    def post(self, what: str, message: tuple, timeout: float) -> None:
        """Send ``message`` without waiting: its answer is read (and its error raised, named
        ``what``), within ``timeout`` s, before the next call's."""
        self._send(what, message)
        self.pending.append((what, timeout))

    def call(self, what: str, message: tuple, timeout: float
             ) -> tuple[Any, dict[str, np.ndarray] | None]:
        """Send ``message`` and wait at most ``timeout`` s for the answer (its value and its
        action, if any); IsolatedAgentError (and the child stopped) if it raises, dies or does
        not answer."""
        self._send(what, message)
        while self.pending:
            self._receive(*self.pending.pop(0))
        return self._receive(what, timeout)

    def _send(self, what: str, message: tuple) -> None:
        try:
            self.conn.send(message)
        except OSError:
            self._died(what)

    def _receive(self, what: str, timeout: float
                 ) -> tuple[Any, dict[str, np.ndarray] | None]:
        try:
            if not self.conn.poll(timeout):
                self.stop(kill=True)
                raise IsolatedAgentError(f"{what}: no answer in {timeout:g} s (stopped)")
            data = self.conn.recv_bytes(MAX_REPLY_BYTES)
        except EOFError:
            self._died(what)
        except OSError:
            if self.process.is_alive():  # the answer was too long to be read
                self.stop(kill=True)
                raise IsolatedAgentError(f"{what}: an answer longer than {MAX_REPLY_BYTES} "
                                         "bytes (stopped)") from None
            self._died(what)
        try:
            ok, value, action = decode_answer(data, self.heads)
        except (ValueError, KeyError, TypeError) as err:
            self.stop(kill=True)
            raise IsolatedAgentError(f"{what}: an answer that is not one ({err}; "
                                     "stopped)") from None
        if not ok:
            raise IsolatedAgentError(f"{what} raised {value}")
        return value, action

    def _died(self, what: str) -> NoReturn:
        self.process.join(JOIN_TIMEOUT_S)
        code = self.process.exitcode
        self.stop()
        raise IsolatedAgentError(f"{what}: its process died (exit code {code})") from None

    def alive(self) -> bool:
        return self.process.is_alive() and not self.conn.closed

    def stop(self, kill: bool = False) -> None:
        """Ask the child to stop; kill it if it does not within :data:`JOIN_TIMEOUT_S` (at
        once with ``kill``: it is not answering)."""
        if kill and self.process.is_alive():
            self.process.kill()
        if not self.conn.closed:
            try:
                self.conn.send(("close",))
            except (OSError, ValueError):
                pass
            self.conn.close()
        self.process.join(JOIN_TIMEOUT_S)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(JOIN_TIMEOUT_S)


_IDLE: dict[tuple[str, str], list[_Child]] = {}
"""Idle children of this process by (resolver, spec): the parent's own bookkeeping."""


def _checkout(resolver: Resolver, spec: str) -> _Child:
    idle = _IDLE.setdefault((f"{resolver.__module__}.{resolver.__qualname__}", spec), [])
    while idle:
        child = idle.pop()
        if child.alive():
            return child
    return _Child(resolver)


def _checkin(resolver: Resolver, spec: str, child: _Child) -> None:
    if child.alive():
        _IDLE.setdefault((f"{resolver.__module__}.{resolver.__qualname__}", spec),
                         []).append(child)


def idle_children() -> list[int]:
    """The process ids of this process's idle agent processes (for diagnostics and
    benchmarks)."""
    return [child.process.pid for children in _IDLE.values() for child in children
            if child.process.pid is not None]


@atexit.register
def stop_children() -> None:
    """Stop every idle child of this process (at exit, and for tests)."""
    for children in _IDLE.values():
        for child in children:
            child.stop()
    _IDLE.clear()


class IsolatedAgent:
    """The parent's side of an agent playing in its own process (the :class:`Agent`
    protocol).  ``close`` hands the process back for the next episode; the harness calls it
    when the episode ends."""

    def __init__(self, spec: str, resolver: Resolver, public: dict[str, Any], seed: int | None,
                 *, label: str, shielded: bool = False,
                 timeout: float = CALL_TIMEOUT_S) -> None:
        self.spec, self.label, self.shielded = spec, label, shielded
        self._resolver, self._timeout = resolver, timeout
        self._child: _Child | None = None
        self._child = _checkout(resolver, spec)
        self._step = 0
        self._mobility: int | None = None  # found with the last action (None before one)
        start = START_TIMEOUT_S if self._child.fresh else timeout
        self._child.fresh = False
        # read with the first call's answer, as a reset's: an episode waits for the child once
        # per step and no more
        self._call("building it", ("build", spec, public, seed), start, wait=False)

    def _call(self, what: str, message: tuple, timeout: float | None = None,
              wait: bool = True) -> tuple[Any, dict[str, np.ndarray] | None]:
        """The child's answer to ``message``: its value and its action, if any (with ``wait``
        False: sent only, the answer read with the next call's)."""
        child = self._child
        if child is None:
            raise IsolatedAgentError(f"agent {self.label!r} is closed")
        what = f"agent {self.label!r} {what}"
        timeout = self._timeout if timeout is None else timeout
        try:
            if not wait:
                child.post(what, message, timeout)
                return None, None
            return child.call(what, message, timeout)
        except IsolatedAgentError:
            child.stop()  # a failed child is never reused
            self._child = None
            raise

    def predict(self, observation: Observation, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Action, Any]:
        """The child's action; the agent's own state stays in the child (:func:`serve`), so
        ``state`` comes back as given."""
        self._step += 1
        mobility, action = self._call(f"at step {self._step}",
                                      ("predict", *pack(observation), episode_start))
        if action is None:
            raise IsolatedAgentError(f"agent {self.label!r} at step {self._step}: no action")
        self._mobility = mobility
        return action, state

    def reset(self) -> None:
        """Reset the agent; its answer (and its error) is read with the next call's, which
        spares the episode one wait for the child."""
        self._step = 0
        self._call("in reset", ("reset",), wait=False)

    def found_mobility(self) -> int | None:
        """The mobility the agent reported with its last action (nothing has changed it since:
        no call reached it); asked of the child before any action."""
        if self._step:
            return self._mobility
        value, _ = self._call("in found_mobility", ("found_mobility",))
        return None if value is None else int(value)

    def close(self) -> None:
        """Hand the process back to this process's idle children (idempotent)."""
        if self._child is not None:
            _checkin(self._resolver, self.spec, self._child)
            self._child = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001  (at interpreter exit the pool may be gone)
            pass


class isolated_factory:  # noqa: N801  (used like a function, like shielded_factory)
    """An agent factory whose agents play in their own process: picklable (a spec and a
    resolver named by its module), so parallel runs take it like any factory.

    ``spec`` is resolved in the child by ``resolver``; ``label`` names the agent in errors;
    ``shielded`` says whether the resolved agent wears the shield (the records say so);
    ``assumed``, what a model scored without its training record is assumed to be (the
    command line says it before the run)."""

    isolated = True

    def __init__(self, spec: str, resolver: Resolver, *, label: str | None = None,
                 shielded: bool = False, timeout: float = CALL_TIMEOUT_S,
                 assumed: str | None = None) -> None:
        self.spec, self.resolver = spec, resolver
        self.label = label or spec
        self.shielded, self.timeout, self.assumed = shielded, timeout, assumed

    def __call__(self, robot: DualArmRobot, *, seed: int | None = None,
                 **public: Any) -> IsolatedAgent:
        return IsolatedAgent(self.spec, self.resolver, {"robot": robot, **public}, seed,
                             label=self.label, shielded=self.shielded, timeout=self.timeout)

    def __repr__(self) -> str:
        return f"isolated_factory({self.spec!r})"
