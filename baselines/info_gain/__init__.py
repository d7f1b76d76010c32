"""The model-predictive information-gain explorer (``info-gain``).

At each decision the agent predicts, for every candidate action, the relative poses the action
would produce and scores it by the information those poses would bring about the constants
still least known; it runs the best action for ``HORIZON`` steps while watching the efforts,
and plans again as the belief changes.  It reads the observation and the public robot model
only (``env.unwrapped.robot``: kinematics, actuation, timing), never the hidden linkage.

**Candidate actions.**  An action is a partition (the primary joints, PAS) and a move pattern
(a sign per primary joint, at the top speed times the risk governor's speed scale).  For a
structure with p joints the closed chain has mobility m = p + 1 (eq. 3); with exactly m primary
joints it is neither loose nor over-constrained (section 3.2), so its motion follows from the
kinematics alone: step the primary joints by their commanded rates and solve the closure
z_arms(q_arms) = z_chain(x, q_object) for the secondary arm joints and the object's joint
variables (three equations, three unknowns, Newton's method; :class:`ClosurePredictor`).  The
candidates are every m-joint partition with every sign pattern: 8, 24 or 32 actions.  An action
is ruled out where the closure cannot be solved, an arm comes near its stretched (singular)
elbow, or it would carry an object joint further towards a stop learned earlier; its speed is
scaled down where a secondary joint would swing faster than the brake allows
(:func:`~kinexplore.baselines.motion.govern`), and where an object joint would leave the range
it has been seen to travel faster than ``OBJECT_RATE`` (unknown stops lie beyond that range).

**Prediction under the belief.**  The prediction runs under the belief's leading structure with
the estimate the observation publishes; the observation's probabilities weight the two parts of
the score.  Before the identifier's first fit (no belief yet) the agent probes: one primary
joint (never over-constrained) until the relative pose moves -- a rigid object never makes it
move -- then both elbows (``EARLY_PAS``), which constrain a one-joint chain exactly.

**Score: expected information gain per step.**  J, the reduced Fisher information of the
agent's own pose samples about the leading structure's constants (the joint variables
eliminated as in Method II, each pose whitened by its encoder noise carried through the arms'
kinematics), plus J', that of the predicted poses, gives a predicted covariance (J + J')^-1.
The score is the drop it predicts in log(worst std / tolerance) -- the quantity the confident
identification waits for, a minimum-eigenvalue criterion in tolerance units -- plus
``D_WEIGHT`` times the D-optimal gain (log det per constant), per step.  While the leading
structure is below the identification probability, a structure term adds the predicted travel
of its joints weighted by 1 - P(top): motion is what separates a structure from its rivals
(a rival with fewer joints cannot follow it; one with more joints drifts or strains).

**Risk bound.**  The risk governor (:class:`RiskGovernor`) predicts the primary joints' effort
one step ahead from its level and smoothed trend and compares it with a margin learned online
from the object's response: the running effort of free motion plus a headroom that starts at
the robot's strain effort (a property of the actuators, not of the object) and shrinks at each
stall.  When the prediction crosses the margin while the primary joints still follow their
commands, the cause is the chain's own inertia at a hand-over and the agent only slows down;
when they fall behind (a stop, stiction, a closure the belief got wrong) it is a stall: the
agent learns a stop for each object joint that was moving into it (or bars that partition and
direction), relaxes the strain with the most strained joint alone moving away from its effort,
and plans again.  The speed scale and the headroom recover while motion stays free.  The
object's own damage threshold is never known; only the prior's least one is used (below).

**Hidden dynamics** (:class:`~.hidden.HiddenModel`), inferred from the public prior and the
agent's own observations, never from the draw:

- *Stops.*  The prior bounds how near a joint can start to a stop (its least half-travel less
  the start's jitter, :meth:`~kinexplore.envs.prior.PublicPrior.stop_clearance`).  Within that
  clearance of the start, and within the range the joint has been seen at (cut short of its
  ends), the joints move as fast as the rest allows; beyond it an action may carry an object
  joint no faster than a creep (``CREEP_RATE``), so that a stop is met slowly, the servos'
  error building over steps where the risk governor sees it.  The start and the seen range are
  read under the current belief, from every pose kept.  A joint that runs out of the known
  range faster than a creep has strayed from its prediction: the agent slows and plans again.
  A stop learned the other way within twice the clearance of a new one is forgotten, so no
  joint is boxed in; where no action keeps clear, a loose move at the relaxing speed.
- *Breakaway.*  Where the prior has friction, a joint that never broke loose looks absent,
  and the identifier's judge does not claim it absent until the chain has held loads that
  would have broken it loose.  So once the belief's constants are known to the test's std and
  its structure is not claimed, the agent comes to rest and presses the locked chain
  (:class:`~kinexplore.baselines.motion.Presses`) every ``PRESS_INTERVAL`` steps, its joints
  inside the zone (no press may carry one into a stop); and it presses where nothing has moved
  at all after the identifier's first fit, when every structure is alike (a rigid object or a
  stuck chain).
- *Strength.*  A press turns back at the robot's strain effort, or sooner where the prior's
  least damage torque over ``PRESS_TORQUE_GAIN`` (N m on the object per N m of arm effort,
  measured) is less.
- *The closure's speed-up.*  The speed factor of an action is set by its fastest predicted
  step over the whole horizon, not its first, so no step of a plan outruns the brake's or the
  creep's rate (the slowing is settled in a few rollouts, ``SLOWING_ROUNDS``).

The agent is :class:`~kinexplore.baselines.info_gain.agent.InfoGainAgent`; its prediction is
in :mod:`~kinexplore.baselines.info_gain.prediction`, its risk bound in
:mod:`~kinexplore.baselines.info_gain.risk` and its model of the hidden dynamics in
:mod:`~kinexplore.baselines.info_gain.hidden`.
"""

from .agent import InfoGainAgent
from .hidden import HiddenModel
from .prediction import ClosurePredictor, PlanarChain, whitened_blocks, worst_ratio_and_logdet
from .risk import RiskGovernor

__all__ = ["ClosurePredictor", "HiddenModel", "InfoGainAgent", "PlanarChain", "RiskGovernor",
           "whitened_blocks", "worst_ratio_and_logdet"]
