"""The oracle: the one privileged agent, and the measured limit of the benchmark.

Every other agent is built from the public robot model and sees only observations.  The
oracle is handed the environment itself (:class:`OracleFactory` is a
:class:`PrivilegedAgentFactory`, which only the evaluation harness calls) and reads the hidden
linkage, its joints' travel stops and its damage thresholds (:func:`object_limits`, the one
place they are read); :mod:`kinexplore.agents.evaluation.privileged` says what a privileged
agent is and where it is refused.  It is a reference, never a baseline: every record of its
episodes says ``privileged: true``, and it is run only when asked for by name.  See
:class:`Oracle` for the algorithm and what limits it.
"""

from .closure import Closure, ObjectLimits, object_limits
from .planner import ORACLE, Oracle, OracleFactory

__all__ = ["ORACLE", "Closure", "ObjectLimits", "Oracle", "OracleFactory", "object_limits"]
