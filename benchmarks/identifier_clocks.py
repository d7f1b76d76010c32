"""Clocks of the online identifier's two kinds of work, for the speed benchmarks.

*Per sample*: what every kept sample costs (the filter update, the solve, the posterior) --
the part a batched or compiled filter pass would take over.  *Rare events*: the first fit of
every candidate, the restarts of stuck candidates, the check of every rival before a claim and
the relinearizations (each a pass over every sample so far).  :func:`rare_event_clock` sums
the time of the outermost rare-event calls (a relinearization inside a restart counts once);
the per-sample part is the identifier's total (``OnlineIdentifier.add``) less that.
"""

from __future__ import annotations

import functools
import importlib
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from common import CallTimer

RARE_EVENTS = (
    ("kinexplore.identification.online.identifier", "OnlineIdentifier", "_start"),
    ("kinexplore.identification.online.restarts", "Restarts", "restart_stuck"),
    ("kinexplore.identification.online.identifier", None, "check_rivals"),
    ("kinexplore.identification.online.bank", "FilterBank", "relinearize"),
    ("kinexplore.identification.online", "OnlineIdentifier", "_restart_stuck"),
    ("kinexplore.identification.online", "OnlineIdentifier", "_relinearize"),
)
"""(module, class or None for a module function, name) of every rare event of the identifier,
in the package identification/online and in the single module it was split from; a name the
code does not have is skipped."""


@contextmanager
def rare_event_clock(clock: Callable[[], float] = time.process_time) -> Iterator[CallTimer]:
    """Inside the block, the ``clock`` time of the outermost rare-event calls is summed in the
    timer yielded; the patched functions are restored on leaving."""
    timer = CallTimer()
    depth = [0]
    undo: list[tuple[Any, str, Any]] = []

    def wrap(inner: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(inner)
        def timed(*args: Any, **kwargs: Any) -> Any:
            depth[0] += 1
            start = clock() if depth[0] == 1 else 0.0
            try:
                return inner(*args, **kwargs)
            finally:
                if depth[0] == 1:
                    timer.seconds += clock() - start
                depth[0] -= 1
        return timed

    for module_name, owner_name, name in RARE_EVENTS:
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        owner = getattr(module, owner_name) if owner_name else module
        if owner is None or not hasattr(owner, name):
            continue
        undo.append((owner, name, getattr(owner, name)))
        setattr(owner, name, wrap(getattr(owner, name)))
    if not undo:
        raise RuntimeError("none of the identifier's rare events was found: update RARE_EVENTS")
    try:
        yield timer
    finally:
        for owner, name, inner in reversed(undo):
            setattr(owner, name, inner)
